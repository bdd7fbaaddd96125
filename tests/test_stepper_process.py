"""The second process for Python-stepped rollouts (platform_sim.stepper_process): the same
runs to the bit as stepping here, a restart after it was stopped, nothing written in the
working folder, and the scheduler that shares the pieces among the threads."""

from __future__ import annotations

import threading

import mujoco
import numpy as np
import pytest
from mujoco import rollout

from platform_sim import PAPER, effects, mjcf, simulation, stepper_process
from platform_sim.diagnose import rollouts


@pytest.fixture(scope="module")
def stepped_batch():
    """Two Stribeck models (different levels) from two angles, one pushed: a request."""
    models = []
    for static in (6e-4, 9e-4):
        m = mjcf.build_model(PAPER, effects=[effects.parse_effect(
            f"stribeck_friction@column_pivot:static={static},kinetic=3e-4,speed=0.01")])
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)
        models.append(m)
    states0 = np.stack([simulation.initial_state(m, th, PAPER) for m, th in zip(models, (-0.2, 0.15))])
    ctrl = np.zeros((2, 400, models[0].nu))
    ctrl[1, 100:, 0] = 0.2
    return models, states0, ctrl


@pytest.fixture
def stepper():
    s = stepper_process.Stepper()
    yield s
    s.close()


def _theta(runs):
    return [r.theta for r in runs]


def test_the_child_steps_what_this_process_steps_to_the_bit(stepped_batch, stepper):
    models, states0, ctrl = stepped_batch
    here = simulation.rollout_runs(models, states0, ctrl, mujoco.MjData(models[0]))[0]
    there = stepper.rollout_runs(stepper_process.request(models, states0, ctrl))
    assert all(np.array_equal(a, b) for a, b in zip(_theta(here), _theta(there)))
    assert all(np.array_equal(a.loop_gap, b.loop_gap) for a, b in zip(here, there))
    # it moved, and the two levels gave two trajectories
    assert not np.array_equal(there[0].theta, there[1].theta) and np.ptp(there[1].theta) > 1e-3
    # and the request's models were copies: the compiled levels are untouched
    assert all(float(m.dof_frictionloss[m.joint("column_pivot").dofadr[0]]) == pytest.approx(3e-4) for m in models)


def test_a_stopped_child_fails_its_batch_and_the_next_one_starts_anew(stepped_batch, stepper):
    models, states0, ctrl = stepped_batch
    req = stepper_process.request(models, states0, ctrl)
    first = stepper.rollout_runs(req)  # the child is up
    long = stepper_process.request(models, states0, np.zeros((2, 40000, models[0].nu)))
    timer = threading.Timer(0.2, stepper.kill)  # as an interrupt in the parent does
    timer.start()
    with pytest.raises(stepper_process.StepperFailed, match="died"):
        stepper.rollout_runs(long)
    timer.join()
    again = stepper.rollout_runs(req)  # a new child
    assert all(np.array_equal(a, b) for a, b in zip(_theta(first), _theta(again)))


def test_the_child_writes_nothing_where_it_runs(stepped_batch, stepper, tmp_path, monkeypatch):
    """A batch MuJoCo warns about (a control far too large): the child drops the warning
    (MuJoCo's default handler would append it to MUJOCO_LOG.TXT in the working folder)
    and answers; the parent's divergence check sees the run."""
    monkeypatch.chdir(tmp_path)
    models, states0, ctrl = stepped_batch
    wild = np.full_like(ctrl, 1e30)
    runs = stepper.rollout_runs(stepper_process.request(models, states0, wild))
    assert len(runs) == 2 and any(simulation.first_divergence(r) is not None for r in runs)
    assert list(tmp_path.iterdir()) == []


def test_the_fallback_steps_copies_of_the_models(stepped_batch):
    models, states0, ctrl = stepped_batch
    here = simulation.rollout_runs(models, states0, ctrl, mujoco.MjData(models[0]))[0]
    copied = stepper_process.step(stepper_process.request(models, states0, ctrl), {}, rollout.Rollout(nthread=0))
    assert all(np.array_equal(a, b) for a, b in zip(_theta(here), _theta(copied)))


@pytest.mark.parametrize("second, expected", [
    (False, [[0, 1], [2]]),  # both stepped pieces in thread 0, the other in thread 1
    (True, [[0], [1, 2]]),  # thread 1 hands the second to the second process
])
def test_schedule_shares_the_work_costliest_first(second, expected):
    assert rollouts.schedule([5.0, 4.0, 1.0], [True, True, False], 2, second) == expected
    # the costliest first, each to the thread with the least so far
    assert rollouts.schedule([5.0, 1.0, 4.0, 3.0, 2.0], [False] * 5, 2, second) == [[0, 4, 1], [2, 3]]


def test_schedule_keeps_stepped_pieces_off_threads_without_a_second_process():
    plan = rollouts.schedule([1.0, 9.0, 8.0, 2.0], [True, True, True, False], 3, second=True)
    assert sorted(plan[0] + plan[1]) == [0, 1, 2] and plan[2] == [3]
    plan = rollouts.schedule([1.0, 9.0, 8.0, 2.0], [True, True, True, False], 3, second=False)
    assert sorted(plan[0]) == [0, 1, 2]
