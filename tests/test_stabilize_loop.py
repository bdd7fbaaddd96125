"""The closed loop: MuJoCo against the analytic model with feedback, the discrete-time
design with its delay against the measured response, saturation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platform_sim import PAPER, analytic
from platform_sim.errors import InputError
from platform_sim.linearize import linearize
from platform_sim.stabilize import base_model, controllers, loop
from platform_sim.stabilize.disturbances import Sum, parse_all

DEG = math.pi / 180
RATE = 1000.0


@pytest.fixture(scope="module")
def plant():
    return base_model.build_model(PAPER)


CROSS = [("hold", ["pitch_sine:amp_deg=1,freq_hz=7", "bounce_sine:amp_mm=2,freq_hz=5"]),
         ("lqr", ["pitch_sine:amp_deg=1,freq_hz=2"]),
         ("lqr", ["bounce_sine:amp_mm=2,freq_hz=5"]),
         ("pid", ["pitch_sine:amp_deg=1,freq_hz=7", "bounce_sine:amp_mm=2,freq_hz=5"])]
DEFAULT_CROSS = {("lqr", "default", 1), ("pid", "ideal", 3)}
"""The cases of the default suite (both laws, both sensors, pitch and bounce); the rest are slow."""


@pytest.mark.parametrize("name, specs, sensor", [
    pytest.param(name, specs, sensor, marks=() if (name, sensor, i) in DEFAULT_CROSS else pytest.mark.slow)
    for sensor in ("ideal", "default") for i, (name, specs) in enumerate(CROSS)])
def test_closed_loop_mujoco_matches_analytic(plant, name, specs, sensor):
    """With feedback (and unsaturated), MuJoCo and the analytic model agree to 1e-4° in θ
    and φ over 0.5 s, sample by sample, with the same discrete controller (and, with the
    default gyro, the same noise sequence)."""
    from platform_sim.stabilize import sensors

    motion = parse_all(specs, 0.5)
    run = loop.run_mujoco(plant, motion, controllers.make(name, 0.0, RATE), t_end=0.5, force_limit=2.0,
                          sensor=sensors.make(sensor))
    ref = loop.run_analytic(analytic.Model(), motion, controllers.make(name, 0.0, RATE), t_end=0.5, force_limit=2.0,
                            sensor=sensors.make(sensor))
    assert not run.saturated.any()
    assert np.degrees(np.abs(run.theta - ref.theta)).max() <= 1e-4
    assert np.degrees(np.abs(run.phi - ref.phi)).max() <= 1e-4
    np.testing.assert_allclose(run.force, ref.force, rtol=0, atol=1e-5)


@pytest.mark.parametrize("step, tol_deg", [pytest.param(1e-4, 1e-4, marks=pytest.mark.slow), (1e-3, 1e-3)])
def test_closed_loop_with_footfalls_matches_analytic(step, tol_deg):
    """The gait's footfalls jump ψ̇: MuJoCo applies each as an impulse to the state
    (base_model.impulse_state), the analytic model as M Δθ̇ = −N Δψ̇, and in both a sample
    at a footfall reads the state before its jump. With the LQR (saturating at the
    footfalls under a 1 N limit) the camera's φ agrees over 0.6 s to 1e-4° on the mechanism's 0.1 ms step and
    to 1e-3° on the bench's default 1 ms step (the step's cost, docs/stabilize.md §3); θ to
    3e-3° there, where the base's ψ, tracked at 2 Hz, is off its prescribed motion by as
    much and θ takes the difference."""
    motion = parse_all(["gait"], 0.6)
    run = loop.run_mujoco(base_model.build_model(PAPER, timestep=step), motion, controllers.make("lqr", 0.0, RATE),
                          t_end=0.6, force_limit=1.0)
    ref = loop.run_analytic(analytic.Model(), motion, controllers.make("lqr", 0.0, RATE), t_end=0.6, force_limit=1.0)
    assert run.saturated.any() and run.failure == (None,)
    assert np.degrees(np.abs(run.phi - ref.phi)).max() <= tol_deg
    assert np.degrees(np.abs(run.theta - ref.theta)).max() <= 3 * tol_deg


def test_physics_step_and_jumps():
    """1 ms steps at 1 kHz (one a period), 0.2 ms at 5 kHz; the gait's footfalls at k/4 s
    fall on samples, and a gait at 2.3 Hz has footfalls between samples, which the drive
    realizes over two steps: the period then gets two."""
    assert loop.physics_step(1000.0) == pytest.approx(1e-3)
    assert loop.physics_step(5000.0) == pytest.approx(2e-4)
    assert loop.physics_step(500.0) == pytest.approx(1e-3)
    on, off = loop.jumps(parse_all(["gait"], 1.0), RATE, 1.0), loop.jumps(parse_all(["gait:freq_hz=2.3"], 1.0), RATE, 1.0)
    assert sorted(on[0]) == [250, 500, 750] and not on[1]
    assert off[1] and loop.physics_step(RATE, two_step_jumps=True) == pytest.approx(5e-4)


@pytest.mark.parametrize("name", ["lqr", "pid"])
def test_response_matches_the_discrete_design_with_its_delay(plant, name):
    """Started 0.05° off θ_ref on a still base, the sampled MuJoCo loop follows the
    discrete-time linear closed loop ξ_{k+1} = (Φ − Γ K) ξ_k of the design (ZOH at 1 kHz,
    integral action, one period of delay) to 1 % of the initial error."""
    theta_ref = 0.05 * DEG
    ctrl = controllers.make(name, theta_ref, RATE)
    run = loop.run_mujoco(plant, Sum(()), ctrl, t_end=0.3, force_limit=2.0, theta0=0.0)
    ss = linearize(theta_ref)
    Phi, Gam = controllers.loop_matrices(ss, RATE)
    Acl = Phi - Gam @ controllers.feedback_row(ctrl)[None, :]
    xi = np.array([-theta_ref, 0.0, 0.0, 0.0])
    pred = []
    for _ in range(run.t.size):
        pred.append(xi[0])
        xi = Acl @ xi
    err = run.phi[0] - theta_ref
    assert np.abs(err - np.array(pred)).max() <= 0.01 * theta_ref
    assert abs(err[-1]) <= 0.01 * theta_ref  # the integral removes the offset
    assert np.all(np.abs(np.linalg.eigvals(Acl)) < 1)


def test_one_period_delay(plant):
    """The force applied in period k + 1 is the law evaluated on the sample at t_k."""
    motion = parse_all(["pitch_sine:amp_deg=1,freq_hz=2"], 0.1)
    run = loop.run_mujoco(plant, motion, controllers.make("pid", 0.0, RATE), t_end=0.1, force_limit=2.0)
    replay = controllers.make("pid", 0.0, RATE)
    replay.start(1)
    for k in range(run.t.size - 1):
        F = replay.command(controllers.Sample(run.phi[:, k], run.phi_dot[:, k]))
        replay.command_applied(F)
        assert F[0] == pytest.approx(run.force[0, k + 1], rel=1e-12, abs=1e-15)
    assert run.force[0, 0] == pytest.approx(replay.F_star)  # nothing sampled before t = 0


def test_saturation_is_honoured(plant):
    motion = parse_all(["pitch_sine:amp_deg=1,freq_hz=7"], 0.3)
    run = loop.run_mujoco(plant, motion, controllers.make("lqr", 0.0, RATE), t_end=0.3, force_limit=0.1)
    assert np.abs(run.force).max() <= 0.1
    assert 0 < run.saturated.mean() < 1
    assert np.all(np.abs(run.force[run.saturated]) == pytest.approx(0.1))


@pytest.mark.parametrize("step", [1e-4, 5e-4, 1e-3])
def test_batched_plants_match_single_runs(step):
    """A batch of plants in one rollout per period gives each plant's own run, through a
    footfall: at ten steps a period a single plant runs in rollout too, at one or two
    steps by mj_step (loop.DIRECT_MAX_STEPS), which must give rollout's result."""
    motion = parse_all(["gait"], 0.3)
    heavy = PAPER.replace(m_p=PAPER.m_p * 1.2)
    params = [PAPER, heavy]
    models = [base_model.build_model(p, timestep=step) for p in params]
    batch = loop.run_mujoco(models, motion, controllers.make("lqr", 0.0, RATE), t_end=0.3, force_limit=2.0,
                            params=params, nthread=2)
    for i, (m, p) in enumerate(zip(models, params)):
        one = loop.run_mujoco(m, motion, controllers.make("lqr", 0.0, RATE), t_end=0.3, force_limit=2.0, params=p)
        np.testing.assert_array_equal(batch.phi[i], one.phi[0])
        np.testing.assert_array_equal(batch.force[i], one.force[0])
    assert np.abs(batch.phi[0] - batch.phi[1]).max() > 0


@pytest.mark.parametrize("rate, message", [(3000.0, "not the physics rate"), (-5.0, "positive"), (float("nan"), "positive")])
def test_bad_control_rate(plant, rate, message):
    with pytest.raises(InputError, match=message):
        loop.run_mujoco(plant, Sum(()), controllers.Hold("hold", 0.0, rate, 0.0), t_end=0.1, force_limit=2.0)


@pytest.mark.parametrize("name, kw, message", [
    ("bangbang", {}, "unknown controller"),
    ("lqr", {"kp": 1.0}, "unknown parameter 'kp'"),
    ("pid", {"kp": float("inf")}, "finite"),
    ("lqr", {"r": 0.0}, "r must be > 0"),
])
def test_bad_controller(name, kw, message):
    with pytest.raises(InputError, match=message):
        controllers.make(name, 0.0, RATE, **kw)


@pytest.mark.parametrize("name, freqs, ff", [
    ("lqr", (1.0, 2.0, 5.0, 20.0, 50.0), False),
    ("pid", (1.0, 2.0, 5.0, 20.0, 50.0), False),
    ("lqr", (2.0, 5.0, 20.0, 50.0), True),
    pytest.param("hold", (2.0, 5.0, 20.0), False, marks=pytest.mark.slow),
])
def test_sweep_matches_the_linear_closed_loop_prediction(name, freqs, ff):
    """For a small pitch (0.1°), the measured rate attenuation at each frequency matches
    the sampled-data linear prediction (ZOH, one period of delay, and the base-rate
    feedforward where used) within 5 %."""
    from platform_sim.stabilize import rejection

    sweep = rejection.measure_sweep(name, freqs_hz=freqs, feedforward=ff)
    ratio = sweep.measured / sweep.predicted
    assert np.all(np.abs(ratio - 1) <= 0.05), dict(zip(freqs, ratio))


def test_base_rate_feedforward_improves_rejection(plant):
    """With a base IMU, the feedforward that cancels the linear model's disturbance term
    cuts the camera's rate at 20 Hz to less than a third of what feedback alone leaves
    (0.1° pitch, ideal sensors; measured over the last 0.2 s of 0.5 s), each within 5 % of
    the linear closed-loop prediction (rejection.predicted_attenuation)."""
    from platform_sim.stabilize import rejection, sensors
    from platform_sim.stabilize.disturbances import PitchSine

    motion = PitchSine(0.1 * DEG, 20.0)

    def attenuation(ff):
        ctrl = controllers.make("lqr", 0.0, RATE, feedforward=ff)
        run = loop.run_mujoco(plant, motion, ctrl, t_end=0.5, force_limit=2.0, sensor=sensors.make("ideal", base_imu=ff))
        late = run.t >= 0.3
        measured = np.sqrt(np.mean(run.phi_dot[0, late] ** 2) / np.mean(run.psi_dot[0, late] ** 2))
        return measured, float(rejection.predicted_attenuation(ctrl, 20.0))

    (fb, fb_lin), (ff, ff_lin) = attenuation(False), attenuation(True)
    assert fb == pytest.approx(fb_lin, rel=0.05) and ff == pytest.approx(ff_lin, rel=0.05)
    assert ff < fb / 3


def test_feedforward_needs_a_feedback_law():
    with pytest.raises(InputError, match="hold has no feedforward"):
        controllers.make("hold", 0.0, RATE, feedforward=True)


def test_a_long_run_reports_its_progress(plant, monkeypatch):
    """A run of more than PROGRESS_MIN_STEPS plant-steps calls progress at each tenth."""
    monkeypatch.setattr(loop, "PROGRESS_MIN_STEPS", 10)
    seen = []
    loop.run_mujoco(plant, Sum(()), controllers.make("hold", 0.0, RATE), t_end=0.02, force_limit=2.0,
                    progress=seen.append)
    assert seen == pytest.approx([i / 10 for i in range(1, 11)])


def test_the_bench_leaves_out_what_it_does_not_read():
    """The bench's step computes no energies and no constraint islands
    (base_model._lighten): a closed loop on the gait is bit for bit the one with them on."""
    import mujoco

    light = base_model.build_model(PAPER, timestep=1e-3)
    full = base_model.build_model(PAPER, timestep=1e-3)
    full.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    full.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    assert not light.opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    assert "kinetic_energy" not in {light.sensor(i).name for i in range(light.nsensor)}
    motion = parse_all(["gait"], 0.6)
    a, b = (loop.run_mujoco(m, motion, controllers.make("lqr", 0.0, RATE), t_end=0.6, force_limit=2.0)
            for m in (light, full))
    assert np.array_equal(a.phi, b.phi) and np.array_equal(a.force, b.force)
