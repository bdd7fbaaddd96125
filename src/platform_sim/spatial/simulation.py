"""Running the spatial MuJoCo model: assembly at any orientation, forces per leg, stops.

Trajectories are stepped on the C side by ``mujoco.rollout`` in chunks; between chunks
Python checks the stop conditions of :mod:`.stops`. Every quantity is read by sensor and
joint name, through :func:`platform_sim.simulation.sensor_slices`.
"""

from __future__ import annotations

import math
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

    def until(self, n: int, stop: str | None = None) -> "Run":
        return Run(*(x[:n] for x in self[:-1]), stop=stop)


def assemble(model: mujoco.MjModel, R, sp: SpatialParams = SPATIAL) -> mujoco.MjData:
    """Data at rest at orientation R with every loop closed by the inverse kinematics.

    Raises:
        LoopClosureError: a leg cannot close at R, or a MuJoCo loop is open by more than
            ``ASSEMBLY_TOL`` (the MJCF and the parameters disagree).
    """
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise LoopClosureError(f"the orientation must be a finite 3x3 rotation, got shape {R.shape}")
    data = mujoco.MjData(model)
    set_legs(model, data, R, sp)
    mujoco.mj_forward(model, data)
    gap = max(float(np.linalg.norm(data.sensor(f"loop_gap_{i}").data)) for i in range(kin.N_LEGS))
    if not gap <= ASSEMBLY_TOL:
        raise LoopClosureError(f"the MuJoCo loops do not close (gap {gap:.3g} m > {ASSEMBLY_TOL:g} m): "
                               "the MJCF and the parameters disagree")
    return data


def initial_state(model: mujoco.MjModel, R, sp: SpatialParams = SPATIAL) -> np.ndarray:
    """The full physics state of :func:`assemble`, shape (nstate,)."""
    data = assemble(model, R, sp)
    state = np.empty(mujoco.mj_stateSize(model, FULL))
    mujoco.mj_getState(model, data, state, FULL)
    return state


def runs_from(model: mujoco.MjModel, states: np.ndarray, sensors: np.ndarray, ctrl: np.ndarray) -> list[Run]:
    """Rollout output (nbatch, nstep, ·) as :class:`Run` s: sensor row i is the state at
    t = i·dt (rollout records the sensors at the start of each step)."""
    sl = planar_sim.sensor_slices(model)
    n = kin.N_LEGS
    dt = model.opt.timestep
    out = []
    for st, sd, u in zip(states, sensors, ctrl):
        def legs(prefix):
            return np.stack([sd[:, sl[f"{prefix}{i}"]][:, 0] for i in range(n)], -1)
        gaps = np.stack([np.linalg.norm(sd[:, sl[f"loop_gap_{i}"]], axis=1) for i in range(n)], -1)
        out.append(Run(
            t=st[:, 0] - dt, quat=sd[:, sl["orientation"]], omega=sd[:, sl["angular_velocity"]],
            S=legs("S"), pan=legs("pan_"), tilt=legs("tilt_"), loop_gap=gaps,
            energy=sd[:, sl["potential_energy"]][:, 0] + sd[:, sl["kinetic_energy"]][:, 0], force=u,
        ))
    return out


def _check(run: Run, warnings: Sequence[str]) -> None:
    bad = ~np.all(np.isfinite(run.quat), axis=1) | ~np.all(run.loop_gap <= DIVERGENCE_GAP, axis=1)
    bad[1:] |= ~(np.diff(run.t) > 0)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise SimulationError(
            f"MuJoCo diverged at t = {run.t[i]:.4g} s: loop gap {np.max(run.loop_gap[i]):.3g} m "
            "(the forces may be too large for the timestep)"
            + (f"; MuJoCo: {warnings[0].strip()}" if warnings else ""))


def simulate(model: mujoco.MjModel, R0, force: Forces = 0.0, *, sp: SpatialParams = SPATIAL,
             t_end: float = stops.T_END, stop: bool = True, chunk: float = 0.05) -> Run:
    """Runs the spatial MuJoCo model from rest at orientation R0.

    Args:
        model: compiled model (:func:`platform_sim.spatial.mjcf.build_model`).
        R0: initial orientation, shape (3, 3).
        force: the motor forces (see :mod:`.forces`).
        sp: the parameters the model was built from (for the assembly and the stops).
        t_end: end time [s]; the run has the samples t = 0, dt, ..., t_end.
        stop: end early at the stop conditions of :mod:`.stops` (at the last sample
            before the first one is reached).
        chunk: length of each rollout call [s] (the stops are checked between them).

    Returns:
        The :class:`Run`.

    Raises:
        SimulationError: the run diverged.
    """
    dt = model.opt.timestep
    if not (math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end must be positive, got {t_end!r}")
    state = initial_state(model, R0, sp)
    ntotal = int(round(t_end / dt)) + 1
    nmax = max(1, int(round(chunk / dt)))
    data = mujoco.MjData(model)
    pieces: list[Run] = []
    done, reason = 0, None
    while done < ntotal:
        nstep = min(nmax, ntotal - done)
        t = dt * (done + np.arange(nstep))
        ctrl = controls(force, t)[None]
        with planar_sim.collect_warnings() as warnings:
            states, sensors = rollout.rollout(model, data, state[None], ctrl)
        run = runs_from(model, states, sensors, ctrl)[0]
        _check(run, warnings)
        if stop:
            i, why = stops.first_stop(run.R, run.S, sp)
            if i is not None:
                pieces.append(run.until(i))
                reason = why
                break
        pieces.append(run)
        done += nstep
        state = states[0, -1]
    fields = [np.concatenate([getattr(pc, f) for pc in pieces]) for f in Run._fields[:-1]]
    return Run(*fields, stop=reason)
