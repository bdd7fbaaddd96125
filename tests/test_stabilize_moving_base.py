"""The platform on a moving base: MuJoCo against the analytic model, the analytic model
against its symbolic derivation, and the closed-form limits (CONVENTIONS §9)."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from platform_sim import PAPER, analytic
from platform_sim.analytic import Payload
from platform_sim.stabilize import base_model, moving_base
from platform_sim.stabilize.disturbances import BaseState, BounceSine, PitchSine

ROOT = Path(__file__).resolve().parents[1]
DEG = math.pi / 180
T_END = 0.5
TOL_DEG = 1e-4
"""MuJoCo against analytic, as for the fixed base (CONVENTIONS §8 validate)."""

DISTURBANCES = {
    "pitch_1deg_2hz": PitchSine(1 * DEG, 2.0),
    "pitch_1deg_7hz": PitchSine(1 * DEG, 7.0),
    "bounce_2mm_5hz": BounceSine(2e-3, 5.0),
    "pitch_7hz_and_bounce": PitchSine(1 * DEG, 7.0) + BounceSine(2e-3, 5.0),
}


@pytest.fixture(scope="module")
def mj_base_model():
    return base_model.build_model(PAPER)


@pytest.mark.parametrize("theta_ref_deg", [0.0, -10.0])
@pytest.mark.parametrize("name", list(DISTURBANCES))
def test_mujoco_matches_analytic_on_a_moving_base(mj_base_model, name, theta_ref_deg):
    motion = DISTURBANCES[name]
    model = analytic.Model()
    theta0 = theta_ref_deg * DEG
    F = moving_base.holding_force(theta0, model)
    run = base_model.simulate_open_loop(mj_base_model, motion, theta0, F, T_END)
    ref = moving_base.simulate(model, motion, theta0, F, run.t)
    dev = np.degrees(np.abs(run.theta - ref.theta)).max()
    assert dev <= TOL_DEG, f"theta deviates by {dev:.3g} deg"
    assert dev <= 1e-6  # docs/stabilize.md §2 quotes "below 1e-6°"
    # The disturbance moves the platform by much more than the tolerance.
    assert np.degrees(np.ptp(ref.theta)) > 100 * TOL_DEG
    # The base follows its prescribed motion, and the loop stays closed.
    st = motion.state(run.t)
    assert np.degrees(np.abs(run.psi - st.psi)).max() <= 1e-5
    assert np.abs(run.z - st.z).max() <= 1e-8
    assert run.loop_gap.max() <= 1e-9


def test_gait_impacts_match_the_analytic_impulses(mj_base_model):
    """The gait's footfalls jump ψ̇ by 1.37 rad/s. The analytic model jumps θ̇ by
    −N Δψ̇ / M at once; MuJoCo's drive realizes the jump over two physics steps. The
    finite duration leaves a θ error of about 3e-4° (measured over 0.6 s, two impacts),
    within the 1e-3° of §9's independent check."""
    from platform_sim.stabilize.disturbances import parse

    motion = parse("gait", 0.6)
    F = moving_base.holding_force(0.0, analytic.Model())
    run = base_model.simulate_open_loop(mj_base_model, motion, 0.0, F, 0.6)
    ref = moving_base.simulate(analytic.Model(), motion, 0.0, F, run.t)
    assert np.degrees(np.abs(run.theta - ref.theta)).max() <= 1e-3
    assert np.degrees(np.ptp(ref.theta)) > 5.0


@pytest.mark.parametrize("ratio, low, high", [(1e2, 1e-3, 1e-2), (1e4, 1e-5, 1e-4), (1e6, 1e-7, 1e-6)])
def test_drive_error_falls_with_the_base_inertia(ratio, low, high):
    """The base drive's θ error scales as 1 / (base armature) down to its floor
    (docs/stabilize.md §2 quotes these decades, pitch 7 Hz + bounce, 20 Hz tracking)."""
    motion = DISTURBANCES["pitch_7hz_and_bounce"]
    F = moving_base.holding_force(0.0, analytic.Model())
    run = base_model.simulate_open_loop(base_model.build_model(PAPER, inertia_ratio=ratio), motion, 0.0, F, T_END)
    ref = moving_base.simulate(analytic.Model(), motion, 0.0, F, run.t)
    assert low < np.degrees(np.abs(run.theta - ref.theta)).max() < high


def test_docs_quote_the_derivation_script(derivation):
    text = (ROOT / "docs" / "stabilize.md").read_text()
    assert derivation.report() in text


def test_base_pitch_is_counter_clockwise_like_theta(mj_base_model):
    """A positive ψ turns the column's top A towards −x, as a positive θ turns B."""
    import mujoco

    data = mujoco.MjData(mj_base_model)
    data.joint("base_pitch").qpos = 0.1
    mujoco.mj_forward(mj_base_model, data)
    A = data.body("platform").xpos
    assert A[0] == pytest.approx(-PAPER.a * math.sin(0.1), rel=1e-12)
    assert A[2] == pytest.approx(PAPER.a * math.cos(0.1), rel=1e-12)


def _nearly_massless_motor_and_shaft():
    """Motor body and shaft of 1 ng (MuJoCo needs moving bodies to have mass), no friction.

    The residual φ error scales with that mass (4.8e-6° at 1 µg, 5.6e-9° at 1 ng, 7 Hz)."""
    return PAPER.without_friction().replace(m_m=1e-12, J_m22=1e-15, m_sh=1e-12, J_sh22=1e-15)


@pytest.mark.parametrize("freq_hz", [2.0, 7.0])
def test_platform_pivoted_at_its_centre_of_mass_stays_still_in_inertial_space(freq_hz):
    """Motor and shaft massless, friction off, F = 0: nothing exerts a torque on the
    platform about its centre of mass, so its inertial rate φ̇ = θ̇ + ψ̇ keeps its value
    at t = 0, ψ̇(0) (the platform starts at rest relative to the base): φ(t) = ψ̇(0) t
    while the base pitches back and forth."""
    motion = PitchSine(1 * DEG, freq_hz)
    p = _nearly_massless_motor_and_shaft()
    run = base_model.simulate_open_loop(base_model.build_model(p), motion, 0.0, 0.0, T_END, p)
    free = motion.state(0.0).dpsi * run.t
    assert np.degrees(np.abs(run.theta + run.psi - free)).max() <= 1e-7
    assert np.degrees(np.ptp(run.psi)) > 1.9  # the base swings by ±1°
    ref = moving_base.simulate(analytic.Model(params=PAPER.without_friction(), bodies=1), motion, 0.0, 0.0, run.t)
    assert np.degrees(np.abs(ref.phi - free)).max() <= 1e-9


def test_pure_bounce_is_a_change_of_gravity(mj_base_model):
    """O accelerating by z̈ weighs like g → g + z̈: the holding force scaled by
    (g + z̈)/g keeps the platform at rest at θ_ref while the base bounces by 2 mm at 5 Hz
    (z̈ up to 2 m/s², a 20 % change of gravity)."""
    motion = BounceSine(2e-3, 5.0)
    theta0 = -10 * DEG
    F_star = moving_base.holding_force(theta0, analytic.Model())
    dt = mj_base_model.opt.timestep
    t_mid = dt * (np.arange(int(round(T_END / dt)) + 1) + 0.5)
    force = F_star * (1 + motion.state(t_mid).ddz / PAPER.g)
    run = base_model.simulate_open_loop(mj_base_model, motion, theta0, force, T_END)
    assert np.degrees(np.abs(run.theta - theta0)).max() <= 1e-6
    # Under the constant holding force the same bounce moves the platform visibly.
    still = base_model.simulate_open_loop(mj_base_model, motion, theta0, F_star, T_END)
    assert np.degrees(np.abs(still.theta - theta0)).max() > 0.1


def test_impulse_jump_conserves_the_coupled_momentum():
    """A jump Δψ̇ of the base gives M Δθ̇ = −N Δψ̇; for the one-body platform (M = N = J_p)
    the platform keeps its inertial rate: Δθ̇ = −Δψ̇."""
    one = analytic.Model(bodies=1)
    assert moving_base.impulse_jump(0.1, 0.3, one) == pytest.approx(-0.3, rel=1e-12)
    three = analytic.Model()
    N = float(moving_base.base_terms(0.1, three).N)
    M = float(analytic.terms(0.1, three).M)
    assert moving_base.impulse_jump(0.1, 0.3, three) == pytest.approx(-N * 0.3 / M, rel=1e-12)


@pytest.mark.parametrize("dpsi, dz", [(0.3, 0.0), (0.0, 0.05), (0.2, -0.04)])
def test_impulse_jump_is_the_limit_of_a_short_steep_pulse(dpsi, dz):
    """The jump equals the change of θ̇ that the moving-base equation (ddtheta) integrates
    across a 1 µs pulse of ψ̈ and z̈ with those areas (to 1e-4: the pulse's finite width),
    at a tilted, pitched base: a jump of ż jumps θ̇ too, as an impulse of gravity would."""
    from scipy.integrate import solve_ivp

    from platform_sim.stabilize.disturbances import BaseState

    model = analytic.Model(base_tilt=0.05)
    theta, psi, width = 0.1, 0.02, 1e-6

    def end(a, b):
        def rhs(t, y):
            pulse = math.pi / (2 * width) * math.sin(math.pi * t / width)  # unit area over (0, width)
            base = BaseState(psi=psi, dpsi=a * (1 - math.cos(math.pi * t / width)) / 2, ddpsi=a * pulse,
                             z=0.0, dz=0.0, ddz=b * pulse)
            return [y[1], float(moving_base.ddtheta(y[0], y[1], 0.0, base, model))]

        return solve_ivp(rhs, (0, width), [theta, 0.0], method="DOP853", rtol=1e-12, atol=1e-14).y[1, -1]

    jump = moving_base.impulse_jump(theta, dpsi, model, psi, dz)
    assert abs(jump) > 1e-3
    assert end(dpsi, dz) - end(0.0, 0.0) == pytest.approx(jump, rel=1e-4)  # less what gravity does in 1 µs


# --- the symbolic derivation --------------------------------------------------------------

sp = pytest.importorskip("sympy", reason="sympy (the 'derive' extra) is needed for the symbolic derivation")


def _load_script():
    spec = importlib.util.spec_from_file_location("derive_moving_base", ROOT / "analytic" / "derive_moving_base.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def derivation():
    return _load_script()


@pytest.fixture(scope="module")
def numeric(derivation):
    return derivation.Numeric()


@pytest.mark.parametrize(
    "model",
    [analytic.Model(), analytic.Model(bodies=1),
     analytic.Model(payloads=(Payload(0.015, 0.012, 0.005),)),
     analytic.Model(params=PAPER.without_friction().without_gravity())],
    ids=["three_body", "one_body", "payload", "no_gravity_no_friction"],
)
def test_handwritten_moving_base_matches_the_derivation(derivation, numeric, model):
    x = derivation.sample()
    pl = model.payloads[0] if model.payloads else None
    vals = derivation.derive.param_values(model.effective_params, payload=pl)
    ref = numeric.ddtheta(x["theta"], x["dtheta"], x["F"], x, vals)
    zero = np.zeros_like(x["psi"])
    base = BaseState(x["psi"], x["dpsi"], x["ddpsi"], zero, x["dz"], x["ddz"])
    got = moving_base.ddtheta(x["theta"], x["dtheta"], x["F"], base, model)
    assert np.abs(got - ref).max() <= 1e-10 * np.abs(ref).max()


def test_symbolic_limits(derivation):
    text = derivation.report()
    assert "theta_ddot + psi_ddot = 0" in text
    for line in text.splitlines()[1:]:
        assert line.endswith(": True"), line
