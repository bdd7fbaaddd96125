"""Running the spatial MuJoCo model: assembly at any orientation, forces per leg, stops.

Trajectories are stepped on the C side by ``mujoco.rollout`` in chunks; between chunks
Python checks the stop conditions of :mod:`.stops`. Every quantity is read by sensor and
joint name, through :func:`platform_sim.simulation.sensor_slices`.
"""

from __future__ import annotations

import math
import weakref
from typing import NamedTuple, Sequence

import mujoco
import numpy as np
from mujoco import rollout

from .. import simulation as planar_sim
from ..kinematics import LoopClosureError
from ..simulation import ASSEMBLY_TOL, DIVERGENCE_GAP, FULL, SimulationError
from . import kinematics as kin
from . import rotations as rot
from . import stops
from .forces import Forces, controls
from .mjcf import set_legs
from .params import SPATIAL, SpatialParams

class Run(NamedTuple):
    """One MuJoCo trajectory, sampled at every step t_i = i·dt.

    Attributes:
        t: times [s], shape (n,).
        quat: the platform's orientation (w, x, y, z), shape (n, 4).
        omega: its body-frame angular velocity [rad/s], shape (n, 3).
        S, pan, tilt: the legs' strokes [m] and universal-joint angles [rad], (n, 3).
        loop_gap: |shaft tip − platform pin| per leg [m], shape (n, 3).
        energy: kinetic + potential energy [J], shape (n,).
        force: the motor forces applied from t_i to t_{i+1} [N], shape (n, 3).
        stop: why the run ended (a :data:`stops.REASONS` entry), or None at its end time.
    """

    t: np.ndarray
    quat: np.ndarray
    omega: np.ndarray
    S: np.ndarray
    pan: np.ndarray
    tilt: np.ndarray
    loop_gap: np.ndarray
    energy: np.ndarray
    force: np.ndarray
    stop: str | None = None

    @property
    def R(self) -> np.ndarray:
        return rot.quat_to_matrix(self.quat)



def _close(model: mujoco.MjModel, data: mujoco.MjData, R, sp: SpatialParams) -> None:
    """Resets ``data`` to rest at orientation R with every loop closed (see :func:`assemble`)."""
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise LoopClosureError(f"the orientation must be a finite 3x3 rotation, got shape {R.shape}")
    mujoco.mj_resetData(model, data)
    set_legs(model, data, R, sp)
    mujoco.mj_forward(model, data)
    gap = max(float(np.linalg.norm(data.sensor(f"loop_gap_{i}").data)) for i in range(kin.N_LEGS))
    if not gap <= ASSEMBLY_TOL:
        raise LoopClosureError(f"the MuJoCo loops do not close (gap {gap:.3g} m > {ASSEMBLY_TOL:g} m): "
                               "the MJCF and the parameters disagree")


def assemble(model: mujoco.MjModel, R, sp: SpatialParams = SPATIAL) -> mujoco.MjData:
    """New data at rest at orientation R with every loop closed by the inverse kinematics.

    Raises:
        LoopClosureError: a leg cannot close at R, or a MuJoCo loop is open by more than
            ``ASSEMBLY_TOL`` (the MJCF and the parameters disagree).
    """
    data = mujoco.MjData(model)
    _close(model, data, R, sp)
    return data


_SCRATCH: "weakref.WeakKeyDictionary[mujoco.MjModel, mujoco.MjData]" = weakref.WeakKeyDictionary()


def _scratch(model: mujoco.MjModel) -> mujoco.MjData:
    """One reusable MjData per model for the runner: making one costs about as much as 15
    steps of this model (its Python wrapper), resetting it almost nothing."""
    data = _SCRATCH.get(model)
    if data is None:
        data = _SCRATCH[model] = mujoco.MjData(model)
    return data


def initial_state(model: mujoco.MjModel, R, sp: SpatialParams = SPATIAL) -> np.ndarray:
    """The full physics state at rest at orientation R with every loop closed, shape (nstate,).

    Raises:
        LoopClosureError: as :func:`assemble`.
    """
    data = _scratch(model)
    _close(model, data, R, sp)
    state = np.empty(mujoco.mj_stateSize(model, FULL))
    mujoco.mj_getState(model, data, state, FULL)
    return state


def _run(sl: dict[str, slice], t: np.ndarray, sensors: np.ndarray, gaps: np.ndarray, ctrl: np.ndarray,
         stop: str | None) -> Run:
    """Rollout sensor rows (n, nsensordata) at the times t (n,), with the loop gaps (n, 3)
    and the controls (n, 3), as a :class:`Run` (``sl``: :func:`platform_sim.simulation.sensor_slices`)."""
    def legs(prefix):
        return np.stack([sensors[:, sl[f"{prefix}{i}"].start] for i in range(kin.N_LEGS)], -1)

    return Run(
        t=t, quat=sensors[:, sl["orientation"]], omega=sensors[:, sl["angular_velocity"]], S=legs("S"),
        pan=legs("pan_"), tilt=legs("tilt_"), loop_gap=gaps,
        energy=sensors[:, sl["potential_energy"].start] + sensors[:, sl["kinetic_energy"].start], force=ctrl,
        stop=stop,
    )


def _check(t: np.ndarray, quat: np.ndarray, gap: np.ndarray, warnings: Sequence[str]) -> None:
    """Raises SimulationError on any MuJoCo warning, or at the first sample whose
    orientation is not finite, whose loop gap exceeds DIVERGENCE_GAP or whose time does
    not follow (MuJoCo reset its data)."""
    planar_sim.check_warnings(warnings)
    bad = ~np.all(np.isfinite(quat), axis=1) | ~(gap <= DIVERGENCE_GAP)
    bad[1:] |= ~(np.diff(t) > 0)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise SimulationError(
            f"MuJoCo diverged at t = {t[i]:.4g} s: loop gap {gap[i]:.3g} m "
            "(the forces may be too large for the timestep)")


def simulate(model: mujoco.MjModel, R0, force: Forces = 0.0, *, sp: SpatialParams = SPATIAL,
             t_end: float = stops.T_END, stop: bool = True, chunk: float = stops.T_END) -> Run:
    """Runs the spatial MuJoCo model from rest at orientation R0.

    The steps are ``mujoco.rollout`` calls of ``chunk`` each (a standard run is one),
    written into arrays for the whole run; after each only the stop conditions and the
    divergence check run, and the :class:`Run` is made once at the end. What a call steps
    past a stop is discarded: a run that stops early costs up to one chunk more steps
    than it keeps, and one call per chunk is what the checks cost over a bare rollout of
    the same steps (``validation/benchmarks/bench_baseline.py``).

    Args:
        model: compiled model (:func:`platform_sim.spatial.mjcf.build_model`).
        R0: initial orientation, shape (3, 3).
        force: the motor forces (see :mod:`.forces`).
        sp: the parameters the model was built from (for the assembly and the stops).
        t_end: end time [s]; the run has the samples t = 0, dt, ..., t_end.
        stop: end early at the stop conditions of :mod:`.stops` (at the last sample
            before the first one is reached).
        chunk: length of each rollout call [s] (the stops are checked after each; a last
            piece shorter than half of it joins the call before).

    Returns:
        The :class:`Run`.

    Raises:
        SimulationError: the run diverged.
    """
    dt = model.opt.timestep
    if not (math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end must be positive, got {t_end!r}")
    state = initial_state(model, R0, sp)[None]
    ntotal = int(round(t_end / dt)) + 1
    nmax = max(1, int(round(chunk / dt)))
    ctrl = np.ascontiguousarray(controls(force, dt * np.arange(ntotal)))
    states = np.empty((1, ntotal, state.shape[1]))
    sensors = np.empty((1, ntotal, model.nsensordata))
    sl = planar_sim.sensor_slices(model)
    quat, strokes = sl["orientation"], [sl[f"S{i}"].start for i in range(kin.N_LEGS)]
    gap_cols = [sl[f"loop_gap_{i}"] for i in range(kin.N_LEGS)]
    gaps = np.empty((ntotal, kin.N_LEGS))
    data = _scratch(model)
    done, reason = 0, None
    # One rollout object (no thread pool) for every chunk, its checks skipped: the arrays
    # are made here with the shapes and type it needs.
    with rollout.Rollout(nthread=0) as ro:
        while done < ntotal:
            end = ntotal if ntotal - done < 1.5 * nmax else done + nmax
            out_s, out_d = states[:, done:end], sensors[:, done:end]
            with planar_sim.collect_warnings() as warnings:
                ro.rollout([model], [data], state, ctrl[None, done:end], skip_checks=True, nstep=end - done,
                           state=out_s, sensordata=out_d)
            sd, gap = out_d[0], gaps[done:end]
            for i, cols in enumerate(gap_cols):
                gap[:, i] = np.sqrt(np.sum(sd[:, cols] ** 2, axis=1))
            i, why = None, None
            if stop:
                # Past a stop the steps are discarded unseen, diverged or not.
                with np.errstate(invalid="ignore", divide="ignore"):
                    i, why = stops.first_stop(rot.quat_to_matrix(sd[:, quat]), sd[:, strokes], sp)
            n = end - done if i is None else i
            _check(out_s[0, :n, 0] - dt, sd[:n, quat], gap[:n].max(axis=1), warnings)
            if i is not None:
                done, reason = done + i, why
                break
            done, state = end, out_s[:, -1]
    return _run(sl, states[0, :done, 0] - dt, sensors[0, :done], gaps[:done], ctrl[:done], reason)
