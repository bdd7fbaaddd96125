"""The closed loop: a discrete-time controller on plants that ride the moving base.

Each control period is one ``mujoco.rollout`` call over its physics steps for the whole
batch of plants. The plants are MuJoCo models, one per plant (for example a Monte Carlo
over parameters), or one shared. Only the controller runs in Python, once per period.
The motor's ctrl is the command issued at the previous sample (one period of
computation delay). The base drives' ctrl comes from :func:`.base_model.base_controls`.
The rollout's sensor row 0 is the state at the period's start t_k (rollout's sensordata
row i belongs to the state before step i). The controller reads that sample, and its
command acts from t_{k+1}. During the first period the plant gets the controller's
initial command (F*; nothing has been sampled yet).

:func:`run_analytic` closes the same loop on the analytic moving-base model, integrated
period by period under the held force, so that the two can be compared with feedback.
"""

from __future__ import annotations

import math
import os
from typing import NamedTuple, Sequence

import mujoco
import numpy as np
from mujoco import rollout

from .. import analytic, simulation
from ..errors import InputError
from ..params import PAPER, Params
from . import base_model, moving_base, sensors
from .controllers import Controller
from .disturbances import Disturbance


class LoopRun(NamedTuple):
    """A closed-loop run, one row per control period (arrays of shape (nbatch, n)).

    Attributes:
        t: sample times t_k [s], shape (n,).
        psi, theta, phi: base pitch, relative platform angle, camera angle φ = θ + ψ [rad].
        psi_dot, phi_dot: the base's and the camera's inertial rates [rad/s].
        force: motor command applied from t_k to t_{k+1} [N].
        saturated: the controller's command was clipped at the force limit (bool).
    """

    t: np.ndarray
    psi: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    psi_dot: np.ndarray
    phi_dot: np.ndarray
    force: np.ndarray
    saturated: np.ndarray


def steps_per_period(model: mujoco.MjModel, rate: float) -> int:
    """Physics steps per control period; the period must be a whole number of steps."""
    dt = model.opt.timestep
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"control rate must be a positive number of Hz, got {rate!r}")
    n = round(1.0 / (rate * dt))
    if n < 1 or abs(n * dt * rate - 1.0) > 1e-9:
        raise InputError(
            f"control rate {rate:g} Hz is not the physics rate {1 / dt:g} Hz divided by a whole number"
        )
    return n


def _periods(t_end: float, rate: float) -> int:
    if not (math.isfinite(t_end) and t_end > 0):
        raise InputError(f"t_end must be a positive number of seconds, got {t_end!r}")
    return max(1, int(round(t_end * rate)))


def _record(samples: list[tuple]) -> LoopRun:
    t = np.array([s[0] for s in samples])
    return LoopRun(t, *(np.stack([s[i] for s in samples], axis=1) for i in range(1, 8)))


def run_mujoco(
    models: mujoco.MjModel | Sequence[mujoco.MjModel],
    motion: Disturbance,
    controller: Controller,
    *,
    t_end: float,
    force_limit: float,
    params: Params | Sequence[Params] = PAPER,
    nthread: int | None = None,
    theta0: float | None = None,
    sensor=None,
) -> LoopRun:
    """Runs the closed loop on a batch of MuJoCo moving-base models.

    Args:
        models: one model (one plant), or one per plant (same sizes), from
            :func:`.base_model.build_model`.
        motion: the base motion.
        controller: the control law (its rate sets the period).
        t_end: run length [s]; the run has round(t_end · rate) periods.
        force_limit: saturation of the motor command [N].
        params: the parameters each model was built from (for the assembly at θ_ref).
        nthread: rollout threads (default: up to the CPU count for batches, 0 for one).
        theta0: initial relative angle [rad]; default θ_ref (§9). Another value gives
            the loop's response to an initial error.
        sensor: what the controller reads (:mod:`.sensors`; default the true state).

    Returns:
        The :class:`LoopRun`.

    Raises:
        InputError: a control rate that does not divide the physics rate, a bad t_end.
        simulation.SimulationError: a plant diverged (NaN, or the loop opened).
    """
    model_list = [models] if isinstance(models, mujoco.MjModel) else list(models)
    nbatch = len(model_list)
    plist = [params] * nbatch if isinstance(params, Params) else list(params)
    m0 = model_list[0]
    nsub = steps_per_period(m0, controller.rate)
    nper = _periods(t_end, controller.rate)
    idx = base_model.actuator_index(m0)
    theta0 = controller.theta_ref if theta0 is None else theta0
    states = np.stack([base_model.initial_state(m, motion, theta0, p) for m, p in zip(model_list, plist)])
    controller.start(nbatch)
    sensor = sensor or sensors.Ideal()
    psi0 = float(motion.state(np.array([0.0])).psi[0])
    sensor.start(nbatch, np.full(nbatch, theta0 + psi0), np.full(nbatch, psi0), controller.rate)
    F = np.full(nbatch, float(np.clip(controller.F_star, -force_limit, force_limit)))
    sat = np.full(nbatch, abs(controller.F_star) > force_limit)
    ctrl = np.zeros((nbatch, nsub, m0.nu))
    Ts = nsub * m0.opt.timestep
    if nthread is None:
        nthread = 0 if nbatch == 1 else min(nbatch, os.cpu_count() or 1)
    datas = [mujoco.MjData(m0) for _ in range(max(1, nthread))]
    samples = []
    drives = base_model.base_controls(m0, motion, 0.0, nper * nsub).reshape(nper, nsub, 2)
    dz = motion.state(Ts * np.arange(nper)).dz  # O's vertical rate at the samples (for the accelerometer)
    slices = simulation.sensor_slices(m0)
    with rollout.Rollout(nthread=nthread) as pool, simulation.collect_warnings() as warnings:
        for k in range(nper):
            t0 = k * Ts
            ctrl[:, :, idx["motor"]] = F[:, None]
            ctrl[:, :, idx["base_z_drive"]] = drives[None, k, :, 0]
            ctrl[:, :, idx["base_pitch_drive"]] = drives[None, k, :, 1]
            out_states, sens = pool.rollout(model_list if nbatch > 1 else m0, datas if nthread else datas[0],
                                            states, ctrl)
            s = base_model.read(m0, sens[:, 0, :], t0, slices)
            if not (np.all(np.isfinite(s.theta)) and np.all(s.loop_gap <= simulation.DIVERGENCE_GAP)):
                raise simulation.SimulationError(
                    f"MuJoCo diverged in the closed loop at t = {t0:.4g} s"
                    + (f"; MuJoCo: {warnings[0].strip()}" if warnings else ""))
            phi, dphi = s.theta + s.psi, s.dtheta + s.dpsi
            samples.append((t0, s.psi, s.theta, phi, s.dpsi, dphi, F.copy(), sat.copy()))
            raw = controller.command(sensor.read(k, phi, dphi, s.psi, s.dpsi, np.full(nbatch, dz[k])))
            F, sat = np.clip(raw, -force_limit, force_limit), np.abs(raw) > force_limit
            controller.command_applied(F)
            states = out_states[:, -1, :]
    return _record(samples)


def run_analytic(
    model: analytic.Model,
    motion: Disturbance,
    controller: Controller,
    *,
    t_end: float,
    force_limit: float,
    sensor=None,
) -> LoopRun:
    """The same loop on the analytic moving-base model (one plant; for cross-validation)."""
    Ts = 1.0 / controller.rate
    nper = _periods(t_end, controller.rate)
    controller.start(1)
    sensor = sensor or sensors.Ideal()
    psi0 = float(motion.state(np.array([0.0])).psi[0])
    sensor.start(1, np.array([controller.theta_ref + psi0]), np.array([psi0]), controller.rate)
    F = np.array([float(np.clip(controller.F_star, -force_limit, force_limit))])
    sat = np.array([abs(controller.F_star) > force_limit])
    y = (controller.theta_ref, 0.0)
    samples = []
    for k in range(nper):
        t0 = k * Ts
        base = motion.state(np.array([t0]))
        phi, dphi = np.array([y[0]]) + base.psi, np.array([y[1]]) + base.dpsi
        samples.append((t0, base.psi, np.array([y[0]]), phi, base.dpsi, dphi, F.copy(), sat.copy()))
        tr = moving_base.simulate(model, motion, y[0], float(F[0]), np.array([t0 + Ts]), dtheta0=y[1], t0=t0)
        y = (float(tr.theta[-1]), float(tr.dtheta[-1]))
        raw = controller.command(sensor.read(k, phi, dphi, base.psi, base.dpsi, base.dz))
        F, sat = np.clip(raw, -force_limit, force_limit), np.abs(raw) > force_limit
        controller.command_applied(F)
    return _record(samples)
