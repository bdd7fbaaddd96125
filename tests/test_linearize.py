"""The linearized model (platform_sim.linearize) and ``platform-sim linearize``.

A and B are checked two ways: against central finite differences of the nonlinear
analytic model (analytic.rhs), and against the MuJoCo model's small-step response about
θ*, which shares no equations with the linearization.
"""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

from platform_sim import PAPER, analytic, effects, kinematics, mjcf, simulation
from platform_sim.analytic import Payload
from platform_sim.diagnose.rollouts import start_state
from platform_sim.errors import InputError
from platform_sim.linearize import THETA_RANGE, linearize

THETAS_DEG = (-13.0, 0.0, 13.0)
FD_STEP = 1e-6
"""Central-difference step in θ [rad], θ̇ [rad/s] and F [N]. Truncation error is
~h² f'''/6 ≈ 1e-12 relative, rounding ~1e-16/h ≈ 1e-10 relative."""
FD_RTOL = 1e-7
"""A, B against finite differences: far above the rounding error of FD_STEP (~1e-10)."""

DELTA = math.radians(0.01)
"""The MuJoCo perturbation: 0.01° [rad] (and wn·DELTA in θ̇, M wn² DELTA / S' in F)."""
T_RESP = 0.02
"""Length of the MuJoCo response [s] (200 steps of 0.1 ms)."""
RESP_TOL = 3e-4
"""MuJoCo against the linear response, as max over t of |Δθ|/DELTA and |Δθ̇|/(wn DELTA).
The linear model drops terms of second order in the perturbation: O(DELTA) ≈ 2e-4
relative to the response, times O(1) coefficients (the largest is θ̇ after a θ
perturbation). MuJoCo's own disagreement with the analytic model is far smaller."""


def _model(friction: bool, **kw) -> analytic.Model:
    return analytic.Model(params=PAPER if friction else PAPER.without_friction(), **kw)


@pytest.fixture(scope="module")
def mj_models():
    return {True: mjcf.build_model(PAPER), False: mjcf.build_model(PAPER.without_friction())}


FD_MODELS = {
    "three_body": analytic.Model(),
    "no_friction": _model(False),
    "paper_c2": analytic.Model(c2="paper"),
    "one_body": analytic.Model(bodies=1),
    "payload_tilt": analytic.Model(payloads=(Payload(0.015, 0.012, 0.005),), base_tilt=0.05),
    "gain_offset_viscous": analytic.Model(actuator_gain=0.8, actuator_offset=0.01,
                                          viscous=(("column_pivot", 2e-4), ("shaft_slide", 1e-3))),
}


@pytest.mark.parametrize("theta_deg", (-25.0,) + THETAS_DEG + (25.0,))
@pytest.mark.parametrize("name", FD_MODELS)
def test_A_B_match_finite_differences(name, theta_deg):
    """A = ∂f/∂x and B = ∂f/∂F of analytic.rhs at (θ*, 0, F*), to 1e-7 relative."""
    model = FD_MODELS[name]
    ss = linearize(math.radians(theta_deg), model)
    y0 = np.array([ss.theta_star, 0.0])

    def f(y, F):
        return analytic.rhs(0.0, y, model, F)

    A_fd = np.column_stack([(f(y0 + FD_STEP * e, ss.F_star) - f(y0 - FD_STEP * e, ss.F_star)) / (2 * FD_STEP)
                            for e in np.eye(2)])
    B_fd = ((f(y0, ss.F_star + FD_STEP) - f(y0, ss.F_star - FD_STEP)) / (2 * FD_STEP))[:, None]
    np.testing.assert_allclose(ss.A, A_fd, rtol=FD_RTOL, atol=FD_RTOL * np.abs(ss.A).max())
    np.testing.assert_allclose(ss.B, B_fd, rtol=FD_RTOL, atol=FD_RTOL * np.abs(ss.B).max())


@pytest.mark.parametrize("theta_deg", THETAS_DEG)
@pytest.mark.parametrize("name", FD_MODELS)
def test_holding_force_is_an_equilibrium(name, theta_deg):
    """θ̈(θ*, 0, F*) = 0 to 1e-12 of the gravity acceleration ∂U/∂θ / M it cancels."""
    model = FD_MODELS[name]
    ss = linearize(math.radians(theta_deg), model)
    T = analytic.terms(ss.theta_star, model)
    scale = max(abs(float(T.dU)), 1e-300) / float(T.M)
    assert abs(analytic.rhs(0.0, [ss.theta_star, 0.0], model, ss.F_star)[1]) <= 1e-12 * scale


@pytest.mark.parametrize("theta_deg", THETAS_DEG)
def test_mujoco_holds_still_under_the_holding_force(mj_models, theta_deg):
    """MuJoCo started at rest at θ* with F* stays within 1e-9 rad for 20 ms; without the
    force it would fall by ½ |∂U/∂θ| / M · t², over 1e-4 rad here."""
    ss = linearize(math.radians(theta_deg), analytic.Model())
    run = simulation.simulate(mj_models[True], ss.theta_star, ss.F_star, p=PAPER, t_end=T_RESP)
    fall = 0.5 * abs(float(analytic.terms(ss.theta_star, analytic.Model()).dU)) / ss.M * T_RESP**2
    assert fall > 1e-4
    assert np.abs(run.theta - ss.theta_star).max() <= 1e-9


def _state_with_velocity(mj: mujoco.MjModel, theta: float, dtheta: float, p) -> np.ndarray:
    """Full physics state at θ with θ̇ and the loop's consistent α̇ = α' θ̇, Ṡ = S' θ̇."""
    return start_state(mj, theta, dtheta, p)


def _mujoco_response(mj, ss, kind: str, p):
    """(t, δθ, δθ̇, dx0, dF) of MuJoCo for one perturbation kind about (θ*, 0, F*)."""
    th, wn = ss.theta_star, ss.wn
    if kind == "theta":  # released from rest at θ* + δ under F*
        dx0, dF = (DELTA, 0.0), 0.0
        run = simulation.simulate(mj, th + DELTA, ss.F_star, p=p, t_end=T_RESP)
    elif kind == "dtheta":  # kicked at θ* with θ̇ = wn δ
        dx0, dF = (0.0, wn * DELTA), 0.0
        state = _state_with_velocity(mj, th, wn * DELTA, p)
        run = simulation.rollout_batch(mj, state[None], [ss.F_star], int(round(T_RESP / mj.opt.timestep)) + 1)[0]
    else:  # a force step that would move θ by about δ
        dx0, dF = (0.0, 0.0), ss.M * wn**2 * DELTA / ss.Q_per_F
        run = simulation.simulate(mj, th, ss.F_star + dF, p=p, t_end=T_RESP)
    return run.t, run.theta - th, run.dtheta, dx0, dF


@pytest.mark.parametrize("kind", ["theta", "dtheta", "force"])
@pytest.mark.parametrize("friction", [True, False], ids=["friction", "no_friction"])
@pytest.mark.parametrize("theta_deg", THETAS_DEG)
def test_linear_response_matches_mujoco(mj_models, theta_deg, friction, kind):
    """expm(A t) δx0 (+ the response to a B δF step) follows MuJoCo over 20 ms.

    The perturbations test A21 (θ), A22 (θ̇: damping changes θ̇ by c/M · t ≈ 6 %) and B
    (force). The tolerance is RESP_TOL of the perturbation's scale; the response moves
    by over 30 times that, so a model without the dynamics would fail.
    """
    p = PAPER if friction else PAPER.without_friction()
    ss = linearize(math.radians(theta_deg), _model(friction))
    t, dth, dw, dx0, dF = _mujoco_response(mj_models[friction], ss, kind, p)
    lin = ss.response(t, dx0, dF)
    scale = np.array([DELTA, ss.wn * DELTA])
    err = np.max(np.abs(np.column_stack([dth, dw]) - lin) / scale)
    moved = np.max(np.abs(lin - lin[0]) / scale)
    assert moved > 30 * RESP_TOL
    assert err <= RESP_TOL, err


def test_natural_frequency_and_damping_match_a_mujoco_oscillation(mj_models):
    """θ* = 0: the free MuJoCo oscillation over 1 s (1.6 periods) from θ* + 0.01° is
    δ e^{−ζ wn t} (cos wd t + ζ/√(1−ζ²) sin wd t), wd = wn √(1−ζ²), to 1e-3 δ
    (measured 1.4e-4 δ); wn off by 1e-3 alone would miss by 2.4e-3 δ."""
    ss = linearize(0.0, analytic.Model())
    run = simulation.simulate(mj_models[True], DELTA, ss.F_star, p=PAPER, t_end=1.0)
    z, wn = ss.zeta, ss.wn
    wd = wn * math.sqrt(1 - z * z)
    model = DELTA * np.exp(-z * wn * run.t) * (np.cos(wd * run.t) + z / math.sqrt(1 - z * z) * np.sin(wd * run.t))
    assert np.abs(run.theta - model).max() <= 1e-3 * DELTA


@pytest.mark.parametrize("friction", [True, False])
def test_poles_are_the_oscillator_of_wn_and_zeta(friction):
    """The eigenvalues of A are −ζ wn ± i wn √(1 − ζ²); Table 1's θ* = 13° is
    asymptotically stable with friction and marginally stable without."""
    ss = linearize(math.radians(13.0), _model(friction))
    expected = np.array([-ss.zeta * ss.wn - 1j * ss.wn * math.sqrt(1 - ss.zeta**2),
                         -ss.zeta * ss.wn + 1j * ss.wn * math.sqrt(1 - ss.zeta**2)])
    np.testing.assert_allclose(ss.eigenvalues, expected, rtol=1e-12, atol=1e-12 * ss.wn)
    assert ss.stability == ("asymptotically stable" if friction else "marginally stable")
    assert ss.stable is friction


def test_inverted_payload_is_unstable_in_both_models():
    """A 50 g mass 50 mm above the pivot makes k = ∂²U/∂θ² − S'' F* < 0: a real pole
    λ = (−c + √(c² − 4 k M)) / (2M) > 0, wn and zeta undefined. MuJoCo with the same
    payload effect, released 0.01° off θ* = 0, follows the growing linear response
    (+10 % in 50 ms) to RESP_TOL."""
    payload = effects.make_effect("payload", mass=0.05, x=0.0, y=0.05)
    model = payload.modify_analytic(analytic.Model())
    ss = linearize(0.0, model)
    assert ss.stiffness < 0 and ss.stability == "unstable" and not ss.stable
    lam = (-ss.c_eff + math.sqrt(ss.c_eff**2 - 4 * ss.M * ss.stiffness)) / (2 * ss.M)
    assert max(ss.eigenvalues.real) == pytest.approx(lam, rel=1e-12)
    assert math.isnan(ss.wn) and math.isnan(ss.zeta)
    run = simulation.simulate(mjcf.build_model(PAPER, effects=[payload]), DELTA, ss.F_star, p=PAPER, t_end=0.05)
    lin = ss.response(run.t, (DELTA, 0.0))
    scale = np.array([DELTA, lam * DELTA])
    assert lin[-1, 0] > 1.05 * DELTA
    assert np.max(np.abs(np.column_stack([run.theta, run.dtheta]) - lin) / scale) <= RESP_TOL


def test_one_body_without_friction_is_a_double_integrator():
    """One body: CoM on the pivot, so F* = 0, k = 0; without friction A = [[0, 1], [0, 0]]
    and B = [[0], [S'/J_p22]] exactly: unstable (a double pole at 0)."""
    ss = linearize(0.0, analytic.Model(params=PAPER.without_friction(), bodies=1))
    assert ss.F_star == 0.0 and ss.stiffness == 0.0
    np.testing.assert_array_equal(ss.A, [[0.0, 1.0], [0.0, 0.0]])
    assert ss.B[1, 0] == pytest.approx(float(kinematics.evaluate(0.0, PAPER).dS) / PAPER.J_p22, rel=1e-15)
    assert ss.stability == "unstable"


# --- Bad input (library) ----------------------------------------------------------

@pytest.mark.parametrize("theta, message", [
    (math.radians(25.5), "theta* = 25.5 deg is outside the working range |theta*| <= 25 deg of the linearization"),
    (float("nan"), "theta* must be a finite angle, got nan"),
    ("abc", "theta* must be a number, got 'abc'"),
])
def test_library_rejects_bad_theta(theta, message):
    with pytest.raises(InputError) as exc:
        linearize(theta)
    assert str(exc.value) == message


@pytest.mark.parametrize("model, message", [
    (analytic.Model(coulomb=(("column_pivot", 1e-4),)),
     "linearize does not support dry (coulomb) friction: it has no derivative at rest"),
    (analytic.Model(actuator_tau=0.01), "linearize does not support an actuator lag (it adds a third state)"),
    (analytic.Model(actuator_gain=0.0),
     "no holding force at theta* = 0 deg: the motor has no leverage there (dS/dtheta = 0.029 m/rad, actuator gain 0)"),
])
def test_library_rejects_unsupported_models(model, message):
    with pytest.raises(InputError) as exc:
        linearize(0.0, model)
    assert str(exc.value) == message


def test_working_range_edge_is_accepted():
    """|θ*| = 25° exactly is inside the range."""
    assert linearize(THETA_RANGE).theta_star == THETA_RANGE


# --- The command --------------------------------------------------------------------

def test_cli_prints_the_state_space_model(cli):
    """The text output carries A, B, F*, wn, zeta and stability of the library result."""
    code, out, err = cli("linearize", "--theta-deg", "-13")
    ss = linearize(math.radians(-13.0))
    assert code == 0 and err == ""
    lines = dict(ln.split(" = ", 1) for ln in out.splitlines()
                 if " = " in ln and not ln.startswith(("linear", "state", "M =")))
    assert float(lines["F* (holding force)"].split()[0]) == pytest.approx(ss.F_star, rel=1e-9)
    assert lines["A"] == "[[0, 1], [%.10g, %.10g]]" % (ss.A[1, 0], ss.A[1, 1])
    assert lines["B"] == "[[0], [%.10g]]" % ss.B[1, 0]
    assert float(lines["natural frequency wn"].split()[0]) == pytest.approx(ss.wn, rel=1e-5)
    assert float(lines["damping ratio zeta"]) == pytest.approx(ss.zeta, rel=1e-5)
    assert out.splitlines()[-1] == "open-loop stable: yes (asymptotically stable: both poles in Re < 0)"


@pytest.mark.parametrize("flags, model", [
    ((), analytic.Model()),
    (("--no-friction",), _model(False)),
    (("--one-body", "--c2", "paper"), analytic.Model(bodies=1, c2="paper")),
    (("--no-gravity",), analytic.Model(params=PAPER.without_gravity())),
    (("--param", "m_sh=0.03", "--param", "c4=1e-4"), analytic.Model(params=PAPER.replace(m_sh=0.03, c4=1e-4))),
])
def test_cli_json_equals_the_library(cli, flags, model):
    code, out, err = cli("linearize", "--theta-deg", "7.5", "--json", *flags)
    assert code == 0 and err == ""
    got = json.loads(out)
    ss = linearize(math.radians(7.5), model)
    np.testing.assert_array_equal(got["A"], ss.A)
    np.testing.assert_array_equal(got["B"], ss.B)
    assert got["F_star"] == ss.F_star and got["stability"] == ss.stability
    assert got["wn"] == (None if math.isnan(ss.wn) else ss.wn)


def _loop_message(theta_deg: float, c: float) -> str:
    s2 = float(kinematics.shaft_length_squared(math.radians(theta_deg), PAPER.replace(c=c)))
    return (f"error: the loop cannot close at theta = {theta_deg:g} deg: S^2 = A - B cos(theta) + C sin(theta) "
            f"= {s2:.3g} m^2 is not positive\n")


@pytest.mark.parametrize("argv, message", [
    (["--theta-deg", "30"],
     "error: theta* = 30 deg is outside the working range |theta*| <= 25 deg of the linearization\n"),
    (["--theta-deg", "-25.01"],
     "error: theta* = -25.01 deg is outside the working range |theta*| <= 25 deg of the linearization\n"),
    (["--theta-deg", "abc"],
     "error: platform-sim linearize: argument --theta-deg: expected a number of degrees, got 'abc'\n"),
    (["--theta-deg", "nan"],
     "error: platform-sim linearize: argument --theta-deg: expected a finite number of degrees, got 'nan'\n"),
    (["--theta-deg", "inf"],
     "error: platform-sim linearize: argument --theta-deg: expected a finite number of degrees, got 'inf'\n"),
    ([], "error: platform-sim linearize: the following arguments are required: --theta-deg\n"),
    (["--theta-deg", "10", "--param", "c=0.1"], _loop_message(10.0, 0.1)),
    (["--theta-deg", "0", "--param", "c"],
     "error: platform-sim linearize: argument --param: expected NAME=VALUE, got 'c'\n"),
    (["--theta-deg", "0", "--param", "zz=1"], "error: unknown parameter(s): zz\n"),
])
def test_cli_bad_input_is_one_line_and_exit_2(cli, argv, message):
    code, out, err = cli("linearize", *argv)
    assert (code, out, err) == (2, "", message)
