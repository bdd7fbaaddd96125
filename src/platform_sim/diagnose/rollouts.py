"""Model → rollouts: the measured runs simulated on MuJoCo models with any set of
effects, batched, through :mod:`platform_sim.simulation`'s rollout machinery (its one
post-processing and its one divergence check)."""

from __future__ import annotations

import math
import os
import threading
from concurrent import futures
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache
from typing import NamedTuple, Sequence

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from .. import effects as fx
from .. import kinematics, mjcf, simulation, stepper_process, stepping
from ..params import PAPER, Params
from .candidates import dynamic, effect_key
from .runs import Series


def build_spec(p: Params, effects: Sequence[fx.Effect], dt: float | None = None) -> mujoco.MjSpec:
    """The mechanism's spec with ``effects``, on timestep dt [s] (None: the MJCF's):
    :func:`platform_sim.mjcf.load_spec`."""
    return mjcf.load_spec(p, effects=effects, timestep=dt)


@lru_cache(maxsize=1)
def fine_timestep() -> float:
    """The MJCF's own timestep [s]: the full-accuracy model (read from the spec; nothing
    is compiled)."""
    return float(mjcf.load_spec(PAPER).option.timestep)


CHUNK_WORK = 12000
"""Trajectory-steps of one ``mujoco.rollout`` call at most (a batch of B trajectories is
stepped CHUNK_WORK // B steps a call): about 0.2 s of CPU at 15 µs a step, after which
Python regains control (a signal handler runs; :func:`simulation.rollout_runs`)."""


STEPPED_COST = 2.5
"""A Python-stepped trajectory-step (:mod:`platform_sim.stepping`) against one in C, for
sharing the work among the threads (:func:`schedule`; it moves no result)."""


def schedule(costs: Sequence[float], stepped: Sequence[bool], nthread: int, second: bool = False) -> list[list[int]]:
    """Which thread steps which piece, the costliest first, each in the thread with the
    least work so far (longest processing time first). A piece stepped in Python goes
    to thread 0 (Python holds the GIL: two cannot run side by side in one process) or,
    with ``second``, to thread 1, which hands it to the second process
    (:class:`platform_sim.stepper_process.Stepper`); any other piece to any thread.

    Args:
        costs: each piece's work [steps, weighted], shape (npiece,).
        stepped: whether each piece is stepped in Python.
        nthread: threads (≥ 1).
        second: thread 1 has a second process for the stepped pieces.

    Returns:
        One list of piece indices per thread, in the order they run.
    """
    plan: list[list[int]] = [[] for _ in range(max(1, nthread))]
    load = [0.0] * len(plan)
    for i in sorted(range(len(costs)), key=lambda i: -costs[i]):
        allowed = range(len(plan)) if not stepped[i] else range(2 if second and len(plan) > 1 else 1)
        w = min(allowed, key=lambda w: load[w])
        plan[w].append(i)
        load[w] += costs[i]
    return plan


class SampleGrid:
    """Where one series' samples fall on the simulation step grid.

    Attributes:
        nstep: steps (= sensor rows) that cover the series.
        lo, hi, w: each sample lies between rows lo and hi, at weight w from lo
            (linear interpolation; w = 0 on a step).
        ctrl: the motor command at each step [N], shape (nstep,): the zero-order hold of
            the sample that is at or before the step.
    """

    def __init__(self, s: Series, dt: float):
        pos = s.t / dt
        self.nstep = int(math.ceil(pos[-1] - 1e-6)) + 1
        lo = np.clip(np.floor(pos + 1e-6).astype(int), 0, self.nstep - 1)
        self.lo = lo
        self.hi = np.minimum(lo + 1, self.nstep - 1)
        self.w = np.clip(pos - lo, 0.0, 1.0)
        self.w[self.w < 1e-6] = 0.0
        t_steps = dt * np.arange(self.nstep)
        idx = np.searchsorted(s.t, t_steps + 1e-9 * dt, side="right") - 1
        self.ctrl = s.force[np.clip(idx, 0, s.n - 1)]

    def sample(self, rows: np.ndarray) -> np.ndarray:
        """A per-step quantity, shape (≥ nstep,), at the sample times, shape (n,)."""
        return (1 - self.w) * rows[self.lo] + self.w * rows[self.hi]


class Job(NamedTuple):
    """One trajectory to simulate: a set of effects on one run from one initial state."""

    effects: Sequence[fx.Effect]
    run: int
    theta0: float
    theta_dot0: float | None = None
    """[rad/s]; None: the run's estimate if it starts moving, else 0 (from rest)."""


class _Pending(NamedTuple):
    job: int
    key: tuple
    model: mujoco.MjModel
    run: int
    theta0: float
    theta_dot0: float
    params: Params


class _Piece(NamedTuple):
    """Trajectories of one group (one structure and run length) stepped by one thread."""

    group: int
    sig: tuple
    batch: list[_Pending]
    grids: list[SampleGrid]
    states0: np.ndarray
    stepped: bool
    cost: float
    request: bytes | None = None
    """The batch for the second process (:func:`platform_sim.stepper_process.request`)."""


def start_state(model: mujoco.MjModel, theta0: float, theta_dot0: float, p: Params,
                data: mujoco.MjData | None = None) -> np.ndarray:
    """The full physics state at θ0 [rad] moving at θ̇0 [rad/s], shape (nstate,): the
    loop assembled at θ0 (:func:`simulation.assemble`, reusing ``data`` if given) with
    every loop joint at the rate the closed-form kinematics give (α̇ = α'(θ) θ̇,
    Ṡ = S'(θ) θ̇), so that the loop's velocity constraint holds too. θ̇0 = 0 is
    :func:`simulation.initial_state` exactly."""
    if theta_dot0 == 0.0:
        return simulation.initial_state(model, theta0, p, data)
    data = simulation.assemble(model, theta0, p, data)
    kin = kinematics.evaluate(theta0, p)
    data.joint("column_pivot").qvel = theta_dot0
    data.joint("motor_pivot").qvel = float(kin.dalpha) * theta_dot0
    data.joint("shaft_slide").qvel = float(kin.dS) * theta_dot0
    mujoco.mj_forward(model, data)
    state = np.empty(mujoco.mj_stateSize(model, simulation.FULL))
    mujoco.mj_getState(model, data, state, simulation.FULL)
    return state


class Simulator:
    """Runs the measured experiments on MuJoCo models with any set of effects, batched.

    Models are built once per (effects, parameters, timestep) and kept; runs are kept by
    (effects, timestep, run, θ0, θ̇0), so that the finite-difference columns that change
    one run's θ0 only re-run that run. Every call rolls the runs it needs out in one
    ``mujoco.rollout`` call per model structure and run length (effects that add bodies
    or actuator states change the structure; short runs are not padded to long ones).

    Args:
        series: the measured runs.
        nthread: rollout threads (default: the CPU count); with two or more, the batches
            stepped in Python are shared with a second process
            (:mod:`platform_sim.stepper_process`), the same trajectories to the bit.
    """

    def __init__(self, series: Sequence[Series], nthread: int | None = None):
        self.series = list(series)
        self.nthread = max(1, nthread or os.cpu_count() or 1)
        self._models: dict = {}
        self._states: dict = {}
        self._runs: dict = {}
        self._datas: dict = {}
        self._grids: dict = {}
        self._scratch: dict = {}
        self._pool = mj_rollout.Rollout(nthread=self.nthread if self.nthread > 1 else 0)
        self._executor: ThreadPoolExecutor | None = None
        self._thread_data: dict = {}  # thread → {data signature: MjData}
        self._thread_pools: dict = {}
        # A second process for the Python-stepped batches, where there is a second core.
        self._stepper = stepper_process.shared() if self.nthread > 1 else None
        self.n_rollouts = 0
        self.n_steps = 0

    def close(self) -> None:
        self._pool.close()
        if self._executor is not None:
            self._executor.shutdown()
        for pool in self._thread_pools.values():
            pool.close()

    def model(self, effects: Sequence[fx.Effect], p: Params, dt: float) -> mujoco.MjModel:
        """The compiled model with the (non-sensor) effects, on timestep dt [s]."""
        dyn = dynamic(effects)
        key = (tuple(effect_key(e) for e in dyn), p, dt)
        m = self._models.get(key)
        if m is None:
            m = build_spec(p, dyn, dt).compile()
            # Diagnose reads θ and the loop's gap only: the energy sensors, a third of
            # each step's cost, are left uncomputed (the dynamics are the same, bit for
            # bit). The solver starts each step cold: then a rollout split in chunks
            # (CHUNK_WORK) is the same to the bit as one call (θ moves by < 1e-11 rad
            # from the warm-started one, at the same cost).
            m.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_ENERGY)
            m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)
            if len(self._models) > 4000:
                self._models.clear()
            self._models[key] = m
        return m

    def grid(self, k: int, dt: float) -> SampleGrid:
        g = self._grids.get((k, dt))
        if g is None:
            g = self._grids[(k, dt)] = SampleGrid(self.series[k], dt)
        return g

    def _state(self, model, sig, p, theta0, theta_dot0):
        key = (sig, p, theta0, theta_dot0)
        s = self._states.get(key)
        if s is None:
            scratch = self._scratch.get(sig)
            if scratch is None:
                scratch = self._scratch[sig] = mujoco.MjData(model)
            s = start_state(model, theta0, theta_dot0, p, scratch)
            if len(self._states) > 20000:
                self._states.clear()
            self._states[key] = s
        return s

    def true_theta(self, jobs: Sequence[Job], dt: float) -> list[np.ndarray]:
        """θ of the mechanism (before any sensor effect) at each run's sample times.

        Args:
            jobs: the trajectories.
            dt: timestep [s].

        Returns:
            One array of shape (n_k,) per job [rad]; NaN from where the run diverged.
        """
        out: list = [None] * len(jobs)
        todo: dict[tuple, list[_Pending]] = {}
        for j, (effs, k, th0, dot0) in enumerate(jobs):
            s = self.series[k]
            if dot0 is None:
                dot0 = 0.0 if s.theta_dot0_guess is None else s.theta_dot0_guess
            p = s.params
            # The run's known loads (Series.known) under the effects common to all runs.
            model = self.model((*s.known, *effs), p, dt)
            key = (tuple(effect_key(e) for e in dynamic(effs)), dt, k, float(th0), float(dot0))
            hit = self._runs.get(key)
            if hit is not None:
                out[j] = hit
                continue
            # One rollout call per structure and run length: no steps are wasted padding
            # short runs to the longest.
            sig = simulation.data_signature(model)
            todo.setdefault((sig, self.grid(k, model.opt.timestep).nstep), []).append(
                _Pending(j, key, model, k, float(th0), float(dot0), p))
        groups = []
        for (sig, _), items in todo.items():
            # Identical runs asked twice in one call are simulated once.
            uniq: dict[tuple, _Pending] = {}
            for it in items:
                uniq.setdefault(it.key, it)
            groups.append((sig, list(uniq.values())))
        for (sig, batch), thetas in zip(groups, self._rollouts(groups)):
            for it, theta in zip(batch, thetas):
                if len(self._runs) > 50000:
                    self._runs.clear()
                self._runs[it.key] = theta
        for items in todo.values():
            for it in items:
                out[it.job] = self._runs[it.key]
        return out

    def _rollouts(self, groups: Sequence[tuple[tuple, list[_Pending]]]) -> list[list[np.ndarray]]:
        """θ of every trajectory of every group (one structure and run length each),
        the groups spread over the threads (:func:`schedule`): each piece is stepped in one
        thread on its own MjData, so that the trajectories are the same to the bit on any
        number of threads."""
        pieces = []
        for g, (sig, batch) in enumerate(groups):
            dt = batch[0].model.opt.timestep
            grids = [self.grid(b.run, dt) for b in batch]
            states0 = np.stack([self._state(b.model, sig, b.params, b.theta0, b.theta_dot0) for b in batch])
            stepped = any(stepping.needs_stepping(b.model) for b in batch)
            nstep = max(gr.nstep for gr in grids)
            parts = min(len(batch), self.nthread if not stepped else 2 if self._stepper else 1)
            for idx in np.array_split(np.arange(len(batch)), parts):
                pieces.append(_Piece(g, sig, [batch[i] for i in idx], [grids[i] for i in idx], states0[idx], stepped,
                                     len(idx) * nstep * (STEPPED_COST if stepped else 1.0)))
            self.n_rollouts += len(batch)
            self.n_steps += len(batch) * nstep
        plan = schedule([p.cost for p in pieces], [p.stepped for p in pieces], self.nthread, self._stepper is not None)
        for w in range(1, len(plan)):
            for i in plan[w]:
                if pieces[i].stepped:  # pickled before thread 0 steps (and so alters) any model
                    p = pieces[i]
                    pieces[i] = p._replace(request=stepper_process.request(
                        [b.model for b in p.batch], p.states0, controls(p.grids, p.batch[0].model.nu)))
        results: list = [None] * len(pieces)
        stop = threading.Event()

        def work(w: int) -> None:
            for i in plan[w]:
                if stop.is_set():
                    return
                results[i] = self._piece(pieces[i], w, stop)

        # Trial parameters the optimizer will reject can make a run unstable; such runs
        # are caught by the divergence check (sampled), so MuJoCo's warnings are only
        # kept. One handler for all threads (it is process-wide).
        with simulation.collect_warnings():
            helpers = [self._helpers().submit(work, w) for w in range(1, len(plan)) if plan[w]]
            try:
                work(0)
                for h in helpers:
                    h.result()
            except BaseException:
                # An error or an interrupt: the helpers stop at their next chunk (waited
                # for, so that no thread still steps on this simulator's data when it is
                # used again), the second process at once.
                stop.set()
                if self._stepper is not None:
                    self._stepper.kill()
                futures.wait(helpers)
                raise
        out: list[list[np.ndarray]] = [[] for _ in groups]
        for p, thetas in zip(pieces, results):
            out[p.group].extend(thetas)
        return out

    def _helpers(self) -> ThreadPoolExecutor:
        if self._executor is None:
            self._executor = ThreadPoolExecutor(max_workers=self.nthread - 1, thread_name_prefix="diagnose-rollout")
        return self._executor

    def _own(self, w: int, sig: tuple, model: mujoco.MjModel) -> tuple[mujoco.MjData, mj_rollout.Rollout]:
        """Thread ``w``'s own MjData for models of signature ``sig``, and its rollout of no
        threads (it steps in the calling thread)."""
        datas = self._thread_data.setdefault(w, {})
        if sig not in datas:
            datas[sig] = mujoco.MjData(model)
        if w not in self._thread_pools:
            self._thread_pools[w] = mj_rollout.Rollout(nthread=0)
        return datas[sig], self._thread_pools[w]

    def _piece(self, piece: _Piece, w: int, stop: threading.Event) -> list[np.ndarray]:
        """θ of one piece, stepped by thread ``w``: a batch stepped in Python by this
        thread (``w`` 0, its stretches in C on the pool's threads) or by the second process
        (any other); any other batch in thread ``w``, on its own MjData."""
        model0 = piece.batch[0].model
        if w > 0 and piece.stepped:
            try:
                runs = self._stepper.rollout_runs(piece.request)
            except stepper_process.StepperFailed:
                if stop.is_set():
                    raise
                # No second process (it could not start, or died): stepped here, on
                # copies of the models (thread 0 may be stepping them), the same
                # trajectories, only slower (the two threads share the GIL).
                _, pool = self._own(w, piece.sig, model0)
                runs = stepper_process.step(piece.request, self._thread_data[w], pool)
            return [sampled(run, g) for run, g in zip(runs, piece.grids)]
        if piece.stepped:
            datas = self._datas.get(piece.sig)
            if datas is None:
                datas = self._datas[piece.sig] = [mujoco.MjData(model0) for _ in range(self.nthread)]
            data, pool = (datas if self.nthread > 1 else datas[0]), self._pool
        else:
            data, pool = self._own(w, piece.sig, model0)
        runs, _ = simulation.rollout_runs([b.model for b in piece.batch], piece.states0,
                                          controls(piece.grids, model0.nu), data, pool,
                                          chunk=max(1, CHUNK_WORK // len(piece.batch)), stop=stop)
        return [sampled(run, g) for run, g in zip(runs, piece.grids)]


def sampled(run: simulation.Run, grid: SampleGrid) -> np.ndarray:
    """θ [rad] of a rollout's run at its series' sample times, shape (n,), NaN from where
    it diverged (:func:`simulation.first_divergence`): the one post-processing of
    diagnose's rollouts."""
    run = run.until(grid.nstep)
    theta = grid.sample(run.theta)
    first = simulation.first_divergence(run)
    if first is not None:
        theta = theta.copy()
        theta[grid.hi >= first] = np.nan
    return theta


def controls(grids: Sequence[SampleGrid], nu: int) -> np.ndarray:
    """The rollout controls of a batch of runs, shape (nbatch, nstep, nu): the motor's
    zero-order hold (actuator 0) on each grid, its last value held past a short run's
    end, every other actuator at 0."""
    nstep = max(g.nstep for g in grids)
    ctrl = np.zeros((len(grids), nstep, nu))
    for b, g in enumerate(grids):
        ctrl[b, : g.nstep, 0] = g.ctrl
        ctrl[b, g.nstep :, 0] = g.ctrl[-1]
    return ctrl


def measured(theta: np.ndarray, series: Series, effects: Sequence[fx.Effect]) -> np.ndarray:
    """The measured θ [rad] of a run given its true θ [rad] at its first samples (all, or
    only the first few, shape (m,)), its Series (or any run with sample times ``t``) and
    the effects: the sensor chain (:func:`effects.measure`) with the run's sample times,
    which ``sensor_delay`` needs. The one place diagnose applies the sensor effects."""
    theta = np.asarray(theta, dtype=float)
    return fx.measure(theta, effects, series.t[: theta.shape[-1]])


def true_start(series: Series, effects: Sequence[fx.Effect]) -> float:
    """The run's first measured sample with the sensor effects among ``effects`` undone:
    the true θ(0) [rad] they imply (:func:`platform_sim.effects.sensor_affine`)."""
    a, b, _ = fx.sensor_affine(effects)
    return (float(series.theta[0]) - b) / a


def predict(sim: Simulator, effects: Sequence[fx.Effect], theta0: Sequence[float], dt: float,
            theta_dot0: Sequence[float] | None = None) -> list[np.ndarray]:
    """The measured θ [rad] of every run of ``sim`` with ``effects`` from ``theta0`` [rad]
    and ``theta_dot0`` [rad/s] (None: see :class:`Job`) on timestep dt [s]: the
    mechanism's θ through the sensor effects (:func:`effects.measure`)."""
    dot0 = [None] * len(sim.series) if theta_dot0 is None else theta_dot0
    th = sim.true_theta([Job(effects, k, theta0[k], dot0[k]) for k in range(len(sim.series))], dt)
    return [measured(x, s, effects) for x, s in zip(th, sim.series)]
