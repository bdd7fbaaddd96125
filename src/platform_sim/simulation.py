"""Running the MuJoCo model: assembly at any θ0, force profiles, batched rollouts.

Trajectories are stepped on the C side by ``mujoco.rollout`` (in threads for batches);
Python only slices the results. Every quantity is read through names (sensors and
joints), never through raw indices.
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
from typing import Callable, Iterator, NamedTuple, Sequence, Union

import mujoco
import numpy as np
from mujoco import rollout

from . import kinematics, stepping
from .reference import THETA_STOP
from .errors import InputError
from .params import PAPER, Params

FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
ASSEMBLY_TOL = 1e-9
"""Largest loop gap accepted after assembly [m]."""
DIVERGENCE_GAP = 1e-6
"""Loop gap beyond which a run counts as diverged [m]."""

ForceProfile = Union[float, np.ndarray, Callable[[np.ndarray], np.ndarray]]


class SimulationError(InputError, RuntimeError):
    """The MuJoCo run diverged (NaN, or the loop opened): the inputs ask for what the model cannot run."""


class Abandoned(RuntimeError):
    """A batch was given up between two ``mujoco.rollout`` calls because the thread that
    asked for it stopped (an error or an interrupt there); never reaches a user."""


class Run(NamedTuple):
    """One MuJoCo trajectory, sampled at every step t_i = i·dt.

    Attributes:
        t: times [s], shape (n,).
        theta, alpha, S: platform angle [rad], motor body angle [rad], shaft length [m].
        dtheta: θ̇ [rad/s].
        loop_gap: |B_shaft − B_platform|, the loop-closure violation [m].
        energy: kinetic + potential energy [J] (MuJoCo's zero of potential).
        force: the motor command applied from t_i to t_{i+1} [N].
    """

    t: np.ndarray
    theta: np.ndarray
    alpha: np.ndarray
    S: np.ndarray
    dtheta: np.ndarray
    loop_gap: np.ndarray
    energy: np.ndarray
    force: np.ndarray

    def until(self, n: int) -> "Run":
        """The first n samples."""
        return Run(*(x[:n] for x in self))


@contextlib.contextmanager
def collect_warnings() -> Iterator[list[str]]:
    """Collects MuJoCo's warnings in a list for the duration of the block.

    MuJoCo's default handler prints them and appends them to MUJOCO_LOG.TXT in the
    working folder; here they are reported with the divergence they announce instead.
    """
    warnings: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(warnings.append)
    try:
        yield warnings
    finally:
        mujoco.set_mju_user_warning(previous)


def data_signature(model: mujoco.MjModel) -> tuple:
    """Everything that sizes mjData: models with equal signatures share data objects."""
    return (
        model.nq, model.nv, model.nu, model.na, model.nbody, model.njnt, model.ngeom,
        model.nsite, model.ntendon, model.neq, model.nsensordata, model.nbuffer, model.narena,
        mujoco.mj_stateSize(model, FULL),
    )


def sensor_slices(model: mujoco.MjModel) -> dict[str, slice]:
    """Each sensor's columns in a rollout's sensordata row, by sensor name."""
    out = {}
    for i in range(model.nsensor):
        s = model.sensor(i)
        out[s.name] = slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))
    return out


def assemble(model: mujoco.MjModel, theta0: float, p: Params = PAPER, data: mujoco.MjData | None = None
             ) -> mujoco.MjData:
    """Data at rest at θ0 with the loop closed by the closed-form kinematics.

    Args:
        model, theta0 [rad], p: the model, the angle and the parameters it was built from.
        data: an MjData of the model's size to reset and reuse (None: a new one; making
            one costs more than the assembly itself).

    Raises:
        kinematics.LoopClosureError: if the loop cannot close at θ0, or the assembled
            MuJoCo loop is open by more than ``ASSEMBLY_TOL``.
    """
    if not math.isfinite(theta0):
        raise kinematics.LoopClosureError(f"theta0 must be a finite angle, got {theta0!r}")
    kin = kinematics.evaluate(theta0, p)
    if data is None:
        data = mujoco.MjData(model)
    else:
        mujoco.mj_resetData(model, data)
    data.joint("column_pivot").qpos = theta0
    data.joint("motor_pivot").qpos = float(kin.alpha)
    data.joint("shaft_slide").qpos = float(kin.S)
    mujoco.mj_forward(model, data)
    gap = float(np.linalg.norm(data.sensor("loop_gap").data))
    if not gap <= ASSEMBLY_TOL:
        raise kinematics.LoopClosureError(
            f"the MuJoCo loop does not close at theta = {math.degrees(theta0):g} deg "
            f"(gap {gap:.3g} m > {ASSEMBLY_TOL:g} m): the MJCF and the parameters disagree"
        )
    return data


def initial_state(model: mujoco.MjModel, theta0: float, p: Params = PAPER, data: mujoco.MjData | None = None
                  ) -> np.ndarray:
    """The full physics state of :func:`assemble` (data: see there), shape (nstate,)."""
    data = assemble(model, theta0, p, data)
    state = np.empty(mujoco.mj_stateSize(model, FULL))
    mujoco.mj_getState(model, data, state, FULL)
    return state


def _controls(force: ForceProfile, t: np.ndarray) -> np.ndarray:
    if callable(force):
        u = np.asarray(force(t), dtype=float)
    else:
        u = np.asarray(force, dtype=float)
    return np.broadcast_to(u, t.shape).astype(float)


def _runs_from(model, states, sensors, ctrl) -> list[Run]:
    """Converts rollout output (nbatch, nstep, ·) into Runs: the one post-processing of
    rollouts, for the runner and for ``diagnose``'s batched fits.

    rollout's sensordata row i holds the sensors computed at the start of step i, i.e.
    at the state of time i·dt, while its state row i is the state after the step. The
    sensors therefore give the trajectory at t = 0, dt, ..., (n − 1)·dt.
    """
    sl = sensor_slices(model)
    dt = model.opt.timestep
    runs = []
    for st, sd, u in zip(states, sensors, ctrl):
        t = st[:, 0] - dt
        runs.append(
            Run(
                t=t,
                theta=sd[:, sl["theta"]][:, 0],
                alpha=sd[:, sl["alpha"]][:, 0],
                S=sd[:, sl["S"]][:, 0],
                dtheta=sd[:, sl["theta_dot"]][:, 0],
                loop_gap=np.linalg.norm(sd[:, sl["loop_gap"]], axis=1),
                energy=sd[:, sl["potential_energy"]][:, 0] + sd[:, sl["kinetic_energy"]][:, 0],
                force=u[:, 0],
            )
        )
    return runs


def first_divergence(run: Run) -> int | None:
    """The first sample of a run that diverged (θ not finite, the loop open by more than
    ``DIVERGENCE_GAP``, or the clock jumping back: MuJoCo resets the data on a bad
    acceleration), or None: the one divergence check."""
    bad = ~np.isfinite(run.theta) | ~(run.loop_gap <= DIVERGENCE_GAP)
    bad[1:] |= ~(np.diff(run.t) > 0)
    return int(np.argmax(bad)) if np.any(bad) else None


def check_warnings(warnings: Sequence[str]) -> None:
    """Raises SimulationError on any MuJoCo warning of a batch.

    MuJoCo warns where a step went wrong (a NaN or huge control, acceleration or
    position) and then resets the data or zeroes the bad value, so the run goes on as a
    plausible trajectory that is not the one asked for: none is reported. The handler is
    process-wide, so a warning names no trajectory of the batch.
    """
    if warnings:
        raise SimulationError(f"MuJoCo warned: {warnings[0].strip()} ({len(warnings)} warning"
                              f"{'s' if len(warnings) > 1 else ''}; a run MuJoCo warned about is not reported)")


def _check(run: Run, label: str) -> None:
    i = first_divergence(run)
    if i is not None:
        raise SimulationError(
            f"MuJoCo diverged{label} at t = {run.t[i]:.4g} s: "
            f"loop gap {run.loop_gap[i]:.3g} m, theta {float(run.theta[i]):.6g} rad "
            "(the force may be too large for the timestep)"
        )


def rollout_runs(models, states0: np.ndarray, ctrl: np.ndarray, datas, pool: rollout.Rollout | None = None,
                 before_step: stepping.Hook | None = None, chunk: int | None = None,
                 stop: threading.Event | None = None) -> tuple[list[Run], np.ndarray]:
    """Steps a batch through ``mujoco.rollout`` and returns its :class:`Run` s, unchecked.

    Args:
        models: one model, or one per trajectory (same sizes).
        states0: initial full-physics states, shape (nbatch, nstate).
        ctrl: the motor command at each step [N], shape (nbatch, nstep, nu).
        datas: one MjData per thread (a list), or one MjData.
        pool: a persistent ``rollout.Rollout`` (its threads are reused), or None.
        before_step: a state-dependent applied force (:data:`stepping.Hook`); with one,
            the batch is stepped in Python (:func:`stepping.rollout`).
        chunk: the most steps of one ``mujoco.rollout`` call (None: all in one), so that
            Python regains control between calls (a signal handler runs there: a long C
            call cannot be interrupted). Each call starts from the full-physics state the
            last ended on, which is the same to the bit as one call only for models
            whose solver is not warm-started (``mjDSBL_WARMSTART``: the warm start is no
            part of that state).
        stop: set by another thread to abandon the batch between two calls (with
            ``chunk``): raises :class:`Abandoned`.

    Returns:
        (runs, final states of shape (nbatch, nstate)); MuJoCo's warnings are left to the
        caller (see :func:`collect_warnings`), divergence to :func:`first_divergence`.
    """
    model0 = models if isinstance(models, mujoco.MjModel) else models[0]
    if before_step is not None or any(map(stepping.needs_stepping, [models] if models is model0 else models)):
        # MuJoCo lacks rate-dependent dry friction and per-step callbacks in rollout: the
        # one workaround (stepping.py).
        run = rollout.rollout if pool is None else pool.rollout
        states, sensors = stepping.rollout(models, datas if isinstance(datas, mujoco.MjData) else datas[0],
                                           states0, ctrl, before_step, run, datas)
    else:
        run = rollout.rollout if pool is None else pool.rollout
        nstep = ctrl.shape[1]
        if chunk is None or nstep <= chunk:
            states, sensors = run(models, datas, states0, ctrl)
        else:
            parts, start = [], states0
            for a in range(0, nstep, chunk):
                if stop is not None and stop.is_set():
                    raise Abandoned("the batch was abandoned")
                parts.append(run(models, datas, start, np.ascontiguousarray(ctrl[:, a:a + chunk])))
                start = parts[-1][0][:, -1]
            states = np.concatenate([p[0] for p in parts], axis=1)
            sensors = np.concatenate([p[1] for p in parts], axis=1)
    return _runs_from(model0, states, sensors, ctrl), states[:, -1]


def _rollout(models, states0, forces, nstep, nthread, datas=None):
    """rollout.rollout on a batch; returns (runs, final states of shape (nbatch, nstate))."""
    states0 = np.atleast_2d(states0)
    nbatch = states0.shape[0]
    model0 = models if isinstance(models, mujoco.MjModel) else models[0]
    dt = model0.opt.timestep
    ctrl = np.empty((nbatch, nstep, model0.nu))
    for k, (s0, f) in enumerate(zip(states0, forces)):
        ctrl[k, :, 0] = _controls(f, s0[0] + dt * np.arange(nstep))
    nthread = min(nbatch, os.cpu_count() or 1) if nthread is None else max(1, nthread)
    if datas is None:
        datas = [mujoco.MjData(model0) for _ in range(nthread)]
    with collect_warnings() as warnings:
        runs, final = rollout_runs(models, states0, ctrl, datas if nthread > 1 else datas[0])
    check_warnings(warnings)
    for k, run in enumerate(runs):
        _check(run, f" (trajectory {k})" if nbatch > 1 else "")
    return runs, final


def rollout_batch(
    models: mujoco.MjModel | Sequence[mujoco.MjModel],
    states0: np.ndarray,
    forces: Sequence[ForceProfile],
    nstep: int,
    *,
    nthread: int | None = None,
) -> list[Run]:
    """Runs a batch of fixed-length trajectories in C threads.

    Args:
        models: one model, or one per trajectory (same sizes).
        states0: initial full-physics states, shape (nbatch, nstate).
        forces: one force profile per trajectory: a constant [N], an array of shape
            (nstep,), or a function of the step times t_i [s] → force [N].
        nstep: steps per trajectory.
        nthread: threads (default: one per trajectory, at most the CPU count).

    Returns:
        One :class:`Run` per trajectory, of nstep samples.

    Raises:
        SimulationError: if a trajectory diverged.
    """
    return _rollout(models, states0, forces, nstep, nthread)[0]


def simulate(
    model: mujoco.MjModel,
    theta0: float,
    force: ForceProfile = 0.0,
    *,
    p: Params = PAPER,
    t_end: float | None = None,
    t_max: float = 5.0,
    chunk: float = 0.1,
) -> Run:
    """Runs the MuJoCo model from rest at θ0.

    Args:
        model: compiled model (see :func:`platform_sim.mjcf.build_model`).
        theta0: initial platform angle [rad].
        force: motor force profile (see :func:`rollout_batch`).
        p: the parameters the model was built from (for the assembly).
        t_end: end time [s]; the run has the samples t = 0, dt, ..., t_end. If None,
            it ends at the last sample with |θ| ≤ 25°, or at t_max (that sample
            included, as the analytic model's run ends at t_max).
        t_max: longest run when t_end is None [s].
        chunk: length of each rollout call when t_end is None [s].

    Returns:
        The :class:`Run`.
    """
    dt = model.opt.timestep
    state = initial_state(model, theta0, p)
    if t_end is not None:
        return rollout_batch(model, state[None], [force], int(round(t_end / dt)) + 1, nthread=1)[0]
    pieces: list[Run] = []
    datas = [mujoco.MjData(model)]
    nmax = max(1, int(round(chunk / dt)))
    # The samples t = 0 .. t_max: one more than the steps between them.
    ntotal = int(round(t_max / dt)) + 1
    nstep, done = min(nmax, ntotal), 0
    while True:
        (run,), final = _rollout(model, state[None], [force], nstep, 1, datas)
        over = np.abs(run.theta) > THETA_STOP
        if np.any(over):
            pieces.append(run.until(int(np.argmax(over))))
            break
        pieces.append(run)
        done += nstep
        if done >= ntotal:
            break
        state = final[0]
        nstep = min(nmax, _steps_to_stop(run, dt), ntotal - done)
    return Run(*(np.concatenate(x) for x in zip(*pieces)))


def _steps_to_stop(run: Run, dt: float) -> int:
    """Steps until |θ| is expected to reach 25°, with a margin, so that a chunk does not
    overshoot the stop by much (overshoot is wasted work)."""
    th, w = run.theta[-1], run.dtheta[-1]
    acc = (run.dtheta[-1] - run.dtheta[-2]) / dt if len(run.t) > 1 else 0.0
    target = math.copysign(THETA_STOP, w if w != 0 else th)
    # θ + w τ + ½ acc τ² = target: the smallest positive root (none: keep the full chunk).
    roots = np.roots([0.5 * acc, w, th - target]) if acc != 0 else ([(target - th) / w] if w else [])
    tau = [r.real for r in np.atleast_1d(roots) if abs(r.imag) < 1e-12 and r.real > 0]
    if not tau:
        return 1 << 30
    return int(1.1 * min(tau) / dt) + 20
