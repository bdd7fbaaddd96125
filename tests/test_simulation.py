"""The MuJoCo runner: assembly, force profiles, batches, divergence, determinism."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from platform_sim import kinematics, simulation


@pytest.mark.parametrize("theta_deg", [-25.0, -13.0, 0.0, 7.5, 13.0, 25.0])
def test_assembly_closes_the_loop(mj_model, theta_deg):
    d = simulation.assemble(mj_model, math.radians(theta_deg))
    assert np.linalg.norm(d.sensor("loop_gap").data) < 1e-9
    assert d.joint("column_pivot").qpos[0] == pytest.approx(math.radians(theta_deg), abs=0)


def test_nonfinite_theta0_is_rejected(mj_model):
    with pytest.raises(kinematics.LoopClosureError, match="theta0 must be a finite angle"):
        simulation.assemble(mj_model, float("nan"))


def test_batch_equals_single_runs(mj_model):
    thetas = np.radians([-13.0, 0.0, 13.0])
    forces = [0.2, lambda t: 0.1 * np.sin(50 * t), np.zeros(300)]
    states = np.stack([simulation.initial_state(mj_model, th) for th in thetas])
    batch = simulation.rollout_batch(mj_model, states, forces, 300)
    for th, f, run in zip(thetas, forces, batch):
        single = simulation.rollout_batch(mj_model, simulation.initial_state(mj_model, th)[None], [f], 300, nthread=1)[0]
        np.testing.assert_array_equal(run.theta, single.theta)


def test_force_profile_is_applied_zero_order_hold(mj_model):
    profile = lambda t: np.where(t < 0.01, 0.0, 0.2)  # noqa: E731
    run = simulation.simulate(mj_model, 0.0, profile, t_end=0.02)
    assert run.force[run.t < 0.0099].max() == 0.0
    assert run.force[run.t > 0.0101].min() == 0.2
    assert len(run.t) == 201 and run.t[-1] == pytest.approx(0.02)


def test_chunked_run_equals_one_rollout(mj_model):
    chunked = simulation.simulate(mj_model, math.radians(-13), 0.2, chunk=0.013)
    whole = simulation.simulate(mj_model, math.radians(-13), 0.2, t_end=chunked.t[-1])
    assert len(chunked.t) == len(whole.t)
    # Equal up to the solver's warm start, which each rollout call begins afresh.
    np.testing.assert_allclose(chunked.theta, whole.theta, rtol=0, atol=1e-13)


def test_a_stopped_batch_is_abandoned_between_two_calls(mj_model):
    """Another thread's stop (diagnose's rollout threads on an error or an interrupt):
    the batch raises before its next call, never returns part of a run."""
    import threading

    states0 = simulation.initial_state(mj_model, math.radians(-13))[None]
    ctrl = np.zeros((1, 50, mj_model.nu))
    stop = threading.Event()
    data = mujoco.MjData(mj_model)
    runs, _ = simulation.rollout_runs(mj_model, states0, ctrl, data, chunk=10, stop=stop)
    assert len(runs[0].t) == 50
    stop.set()
    with pytest.raises(simulation.Abandoned):
        simulation.rollout_runs(mj_model, states0, ctrl, data, chunk=10, stop=stop)


def test_same_run_twice_is_identical(mj_model):
    a = simulation.simulate(mj_model, math.radians(-13), 0.2)
    b = simulation.simulate(mj_model, math.radians(-13), 0.2)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def test_divergence_is_an_error_not_a_silent_reset(mj_model):
    with pytest.raises(simulation.SimulationError, match=r"MuJoCo diverged at t = "):
        simulation.simulate(mj_model, math.radians(-13), 1e5)


@pytest.mark.parametrize("force, what", [(-1e9, "QACC"), (1e11, "CTRL")])
def test_any_mujoco_warning_fails_the_run(mj_model, force, what):
    """Issue 18: MuJoCo zeroes a huge control (CTRL) or resets the data (QACC) and warns;
    the run would go on as a fall under no force, so the warning itself fails it."""
    with pytest.raises(simulation.SimulationError, match=rf"^MuJoCo warned: Nan, Inf or huge value in {what}"):
        simulation.simulate(mj_model, math.radians(-13), force, t_end=0.05)


def test_run_that_never_reaches_25_deg_stops_at_t_max(mj_model):
    # From rest at 0 deg the fall takes ~0.2 s to reach 25 deg; t_max ends it first,
    # in the middle of a chunk.
    run = simulation.simulate(mj_model, 0.0, 0.0, t_max=0.0537, chunk=0.02)
    assert len(run.t) == 538 and run.t[-1] == pytest.approx(0.0537, abs=1e-9)
    assert abs(run.theta[-1]) < math.radians(25)


@pytest.mark.parametrize("t_max", [0.0537, 0.1])
def test_mujoco_and_analytic_runs_without_t_end_end_at_the_same_time(t_max):
    # Gravity off, no force: the platform stays at 13°, neither run reaches 25° and both
    # end at t_max. The MuJoCo run includes its sample at t_max, as the analytic one does.
    from platform_sim import PAPER, analytic, mjcf

    p = PAPER.without_gravity()
    mj = simulation.simulate(mjcf.build_model(p), math.radians(13), 0.0, p=p, t_max=t_max)
    an = analytic.simulate(analytic.Model(p), math.radians(13), 0.0, t_max=t_max)
    assert mj.t[-1] == pytest.approx(t_max, abs=1e-12) and an.t[-1] == pytest.approx(t_max, abs=1e-12)
    assert len(mj.t) == round(t_max / 1e-4) + 1
