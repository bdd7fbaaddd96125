"""The spatial standard experiments (docs/conventions.md §10), run on either model.

An :class:`Experiment` says what is done to the platform: its start orientation, the motor
forces (the equal holding force F* plus offsets), gravity and friction. :func:`run_mujoco`
and :func:`run_analytic` run it on the MuJoCo model and on the analytic model with the same
parameters and return a :class:`Trace` on the MuJoCo step grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping, NamedTuple

import numpy as np
from scipy.integrate import solve_ivp

from . import analytic, mjcf, simulation, stops
from .forces import controls
from . import kinematics as kin
from . import rotations as rot
from .params import SPATIAL, SpatialParams

DEG = math.pi / 180.0
COLUMNS = ("t", "roll", "pitch", "yaw", "S0", "S1", "S2")
"""The columns of a spatial run's CSV: t [s], roll, pitch, yaw [deg], S0..S2 [m]."""


@dataclass(frozen=True)
class Experiment:
    """One run of the spatial platform from rest.

    Attributes:
        name: identifier, e.g. ``hold_roll10``.
        roll, pitch, yaw: the start orientation R = Rz(yaw) Ry(pitch) Rx(roll) [rad].
        hold: add the equal holding force F* (at home, for this experiment's parameters)
            to every leg.
        offset: forces added per leg [N], shape (3,).
        profile: forces added on top, any form :mod:`.forces` accepts, or None.
        gravity, friction: gravity and the viscous friction of Table 1 on.
        t_end: end time [s] (the run may stop earlier, :mod:`.stops`).
    """

    name: str
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    hold: bool = True
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    profile: object = field(default=None, compare=False)
    gravity: bool = True
    friction: bool = True
    t_end: float = stops.T_END

    def params(self, base: SpatialParams = SPATIAL) -> SpatialParams:
        p = base if self.friction else base.without_friction()
        return p if self.gravity else p.without_gravity()

    @property
    def R0(self) -> np.ndarray:
        return rot.from_euler(self.roll, self.pitch, self.yaw)

    def forces(self, base: SpatialParams = SPATIAL):
        """The motor forces: constant, shape (3,) [N], or a function of t when a
        profile is given."""
        const = np.asarray(self.offset, dtype=float) + (holding_force(self.params(base)) if self.hold else 0.0)
        if self.profile is None:
            return const
        extra = self.profile
        return lambda t: const + controls(extra, t)

    def shifted(self, k: int = 1) -> "Experiment":
        """The same experiment with the leg index shifted by k (leg i's offset moves to leg i + k)."""
        return Experiment(f"{self.name}_shifted{k}", self.roll, self.pitch, self.yaw, self.hold,
                          tuple(np.roll(self.offset, k)), self.profile, self.gravity, self.friction, self.t_end)


def holding_force(sp: SpatialParams = SPATIAL) -> float:
    """F* [N]: the equal force on every leg that holds home (0 without gravity)."""
    return float(np.mean(analytic.holding_forces(np.eye(3), analytic.Model(sp))))


STANDARD: tuple[Experiment, ...] = (
    Experiment("hold_roll10", roll=10 * DEG),
    Experiment("hold_pitch10", pitch=10 * DEG),
    Experiment("hold_tilt7_7", roll=7 * DEG, pitch=7 * DEG),
    Experiment("push_leg0", offset=(0.2, 0.0, 0.0)),
    Experiment("push_all", offset=(0.05, 0.05, 0.05)),
    Experiment("fall_home", hold=False),
    Experiment("yaw10_hold", yaw=10 * DEG),
)
"""The standard experiments of docs/conventions.md §10, from rest, gravity and damping on."""


def standard_experiments() -> list[Experiment]:
    return list(STANDARD)


def standard(name: str) -> Experiment:
    """The standard experiment called ``name``.

    Raises:
        KeyError: no standard experiment has that name.
    """
    for exp in STANDARD:
        if exp.name == name:
            return exp
    raise KeyError(f"no spatial standard experiment {name!r} (known: {', '.join(e.name for e in STANDARD)})")


class Trace(NamedTuple):
    """The platform's motion in one run.

    Attributes:
        t: times [s], shape (n,).
        quat: orientation (w, x, y, z), shape (n, 4).
        omega: body-frame angular velocity [rad/s], shape (n, 3).
        S: strokes [m], shape (n, 3).
        stop: the stop reason (:data:`stops.REASONS`) or None.
        extra: further series by name (MuJoCo: ``loop_gap`` (n, 3) [m], ``energy`` [J],
            ``force`` (n, 3) [N], ``pan``, ``tilt`` (n, 3) [rad]).
    """

    t: np.ndarray
    quat: np.ndarray
    omega: np.ndarray
    S: np.ndarray
    stop: str | None = None
    extra: Mapping[str, np.ndarray] = MappingProxyType({})

    @property
    def R(self) -> np.ndarray:
        return rot.quat_to_matrix(self.quat)

    @property
    def euler(self) -> np.ndarray:
        """(roll, pitch, yaw) [rad], shape (n, 3)."""
        return np.stack(rot.to_euler(self.R), -1)

    def rows(self, period: float = 1e-3) -> np.ndarray:
        """The CSV rows of :data:`COLUMNS` at every ``period`` [s] of the run, shape (m, 7)
        (angles in degrees); the samples must lie on a grid dividing the period."""
        dt = float(self.t[1] - self.t[0]) if len(self.t) > 1 else period
        step = int(round(period / dt))
        if abs(step * dt - period) > 1e-9 * period or step < 1:
            raise ValueError(f"the run's step {dt:g} s does not divide the period {period:g} s")
        k = np.arange(0, len(self.t), step)
        return np.column_stack([np.round(self.t[k] / period) * period, np.degrees(self.euler[k]), self.S[k]])


def build_mujoco(exp: Experiment, base: SpatialParams = SPATIAL, timestep: float | None = None):
    return mjcf.build_model(exp.params(base), timestep=timestep)


def run_mujoco(exp: Experiment, base: SpatialParams = SPATIAL, model=None, *, stop: bool = True) -> Trace:
    """Runs ``exp`` on the MuJoCo model: every step until t_end or a stop."""
    p = exp.params(base)
    model = build_mujoco(exp, base) if model is None else model
    run = simulation.simulate(model, exp.R0, exp.forces(base), sp=p, t_end=exp.t_end, stop=stop)
    extra = {k: getattr(run, k) for k in ("loop_gap", "energy", "force", "pan", "tilt")}
    return Trace(run.t, run.quat, run.omega, run.S, run.stop, extra)


def integrate(model: analytic.Model, R0, force, t_end: float, t_eval=None, *, stop: bool = True,
              rtol: float = 1e-12, atol: float = 1e-14):
    """``solve_ivp`` (DOP853) of the analytic model from rest at R0.

    Returns:
        (result of solve_ivp with dense output, stop reason or None).
    """
    sp = model.params
    y0 = np.concatenate([rot.matrix_to_quat(np.asarray(R0, dtype=float)), np.zeros(3)])
    evs = stops.events(sp, lambda q: kin.inverse(rot.quat_to_matrix(q), sp).S) if stop else None
    res = solve_ivp(analytic.rhs, (0.0, t_end), y0, method="DOP853", args=(model, force), rtol=rtol, atol=atol,
                    events=evs, dense_output=True, t_eval=t_eval)
    if res.status < 0:
        raise RuntimeError(f"analytic integration failed: {res.message}")
    reason = None
    if res.status == 1:
        reason = stops.REASONS[next(k for k, te in enumerate(res.t_events) if te.size)]
    return res, reason


def run_analytic(exp: Experiment, t: np.ndarray | None = None, base: SpatialParams = SPATIAL, *,
                 stop: bool | None = None) -> Trace:
    """Integrates ``exp`` on the analytic model, reported at the times ``t`` [s].

    With ``t`` given (a MuJoCo run's grid), the model is integrated to t[-1] without the
    stop events, so that the two runs compare sample by sample; without, it stops as
    :mod:`.stops` says and is reported at the solver's steps.
    """
    p = exp.params(base)
    model = analytic.Model(p)
    stop = (t is None) if stop is None else stop
    t_end = exp.t_end if t is None else float(t[-1])
    res, reason = integrate(model, exp.R0, exp.forces(base), t_end, stop=stop)
    tt = res.t if t is None else np.asarray(t, dtype=float)
    tt = tt[tt <= res.t[-1] + 1e-15]
    y = res.sol(tt)
    quat = y[:4].T / np.linalg.norm(y[:4].T, axis=1, keepdims=True)
    S = kin.inverse(rot.quat_to_matrix(quat), p).S
    return Trace(tt, quat, y[4:].T, S, reason)
