"""The closed loop: a discrete-time controller on plants that ride the moving base.

Each control period is one ``mujoco.rollout`` call over its physics steps for the whole
batch of plants; a single plant with few steps a period is stepped by ``mj_step`` on one
``MjData`` instead, with the same result (:data:`DIRECT_MAX_STEPS`). The plants are
MuJoCo models, one per plant (for example a Monte Carlo over parameters), or one shared.
Only the controller runs in Python, once per period.
The motor's ctrl is the command issued at the previous sample (one period of
computation delay). The base drives' ctrl comes from :func:`.base_model.base_controls`.
The rollout's sensor row 0 is the state at the period's start t_k (rollout's sensordata
row i belongs to the state before step i). The controller reads that sample, and its
command acts from t_{k+1}. During the first period the plant gets the controller's
initial command (F*; nothing has been sampled yet).

What makes it fast (docs/stabilize.md §5): the physics step is the control period
divided into :func:`physics_step` steps (1 ms at 1 kHz, not the mechanism's 0.1 ms), and
a footfall's jump of the base's rate is applied to the state at its sample (:func:`jumps`);
the rollout runs into preallocated arrays without its Python-side checks (a single
plant skips the per-period rollout call, above); and a single
plant runs the sensor and control laws on numpy scalars rather than arrays of one,
which costs a tenth per operation (the laws are written once, for both: a single
plant's values are Python floats).

A plant fails, and the run reports it rather than its numbers, when MuJoCo warns (it
then resets the plant: the simulation is unstable), when θ leaves the mechanism's range
(:data:`THETA_RANGE`; the stroke S, monotone in θ, then leaves its range too), when a
value is not finite, or when the loop opens. A single plant's run stops there; in a
batch the failed plant is dropped from the rollouts and the others go on.

:func:`run_analytic` closes the same loop on the analytic moving-base model, integrated
period by period under the held force, so that the two can be compared with feedback.
"""

from __future__ import annotations

import math
import os
from typing import Callable, NamedTuple, Sequence

import mujoco
import numpy as np
from mujoco import rollout

from .. import analytic, simulation, stepping
from ..errors import InputError
from ..linearize import THETA_RANGE
from ..params import PAPER, Params
from . import base_model, moving_base, sensors
from .controllers import Controller
from .disturbances import Disturbance

MAX_PHYSICS_STEP = 1e-3
"""Largest physics step [s]. Against the mechanism's 0.1 ms step, 1 ms moves the goal
figures by less than 0.1 % (docs/stabilize.md §5; the base's tracking slows with the
step, :func:`.base_model.tracking_hz`, and footfalls are exact jumps of the state)."""
MIN_PERIODS = 10
"""Fewest control periods of a run (metrics of fewer samples mean nothing)."""

DIRECT_MAX_STEPS = 4
"""Most physics steps per period for which a single plant is stepped by ``mj_step`` from
Python rather than by one ``mujoco.rollout`` call per period. A rollout call costs about
3 µs beyond its steps (it sets the full state, zeroes the warmstart, reads the state
back); a step from Python about 0.5 µs more than one inside rollout. Measured on the gait
with LQR and the default sensors, 1 kHz (CPU time, the least of 20 runs): at one 1 ms
step 8.2 instead of 11.6 µs a period beyond a bare rollout's steps; at ten 0.1 ms steps
19.4 instead of 17.8 (of 8 runs)."""

Progress = Callable[[float], None]
"""Called with the fraction of the run done (0 < x ≤ 1), at every tenth of a long run."""
PROGRESS_MIN_STEPS = 200_000
"""Plant-physics-steps above which a run reports its progress (a few seconds of work)."""


class LoopRun(NamedTuple):
    """A closed-loop run, one row per control period (arrays of shape (nbatch, n)).

    Attributes:
        t: sample times t_k [s], shape (n,).
        psi, theta, phi: base pitch, relative platform angle, camera angle φ = θ + ψ [rad].
        psi_dot, phi_dot: the base's and the camera's inertial rates [rad/s].
        force: motor command applied from t_k to t_{k+1} [N].
        saturated: the controller's command was clipped at the force limit (bool).
        failure: per plant, None, or why and when it failed (:func:`run_mujoco`); its
            rows from that sample on are NaN (saturated False).
    """

    t: np.ndarray
    psi: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    psi_dot: np.ndarray
    phi_dot: np.ndarray
    force: np.ndarray
    saturated: np.ndarray
    failure: tuple = ()

    def valid(self, i: int = 0) -> int:
        """How many samples of plant i precede its failure (all of them if none)."""
        bad = np.flatnonzero(~np.isfinite(self.phi[i]))
        return int(bad[0]) if bad.size else self.t.size


def jumps(motion: Disturbance, rate: float, t_end: float) -> tuple[dict[int, float], bool]:
    """The base's rate jumps the loop applies to the state (:func:`.base_model.impulse_state`):
    {period index: Δψ̇ [rad/s]} of those at a sample time t_k (0 < t_k < t_end), and
    whether others remain, which the drive realizes over two steps instead."""
    out: dict[int, float] = {}
    rest = False
    for imp in motion.impulses:
        k = round(imp.t * rate)
        if not 0 < imp.t < t_end:
            continue
        if imp.dz == 0 and abs(imp.t * rate - k) < 1e-9 * max(1.0, k):
            out[k] = out.get(k, 0.0) + imp.dpsi
        else:
            rest = True
    return out, rest


def physics_step(rate: float, step: float | None = None, two_step_jumps: bool = False) -> float:
    """The physics step [s] for a control rate [Hz]: the given ``step`` if any (the period
    must then be a whole number of it), else the period divided into the fewest whole
    steps of at most :data:`MAX_PHYSICS_STEP`, at least two if the drive must realize a
    rate jump over two steps (``two_step_jumps``, see :func:`jumps`), so that it ends
    within a period.

    Raises:
        InputError: a rate or step that is not a positive number, or a period that is
            not a whole number of the given step.
    """
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise InputError(f"control rate must be a positive number of Hz, got {rate!r}")
    period = 1.0 / rate
    if step is None:
        return period / max(2 if two_step_jumps else 1, math.ceil(period / MAX_PHYSICS_STEP - 1e-9))
    if not (isinstance(step, (int, float)) and math.isfinite(step) and 0 < step <= MAX_PHYSICS_STEP):
        raise InputError(f"physics step must be a positive number of seconds up to {MAX_PHYSICS_STEP:g}, got {step!r}")
    n = round(period / step)
    if n < 1 or abs(n * step - period) > 1e-9 * period:
        raise InputError(f"control period {period:g} s (rate {rate:g} Hz) is not a whole number of physics steps "
                         f"of {step:g} s")
    return float(step)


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


def periods(t_end: float, rate: float) -> int:
    """The run's number of control periods, round(t_end · rate).

    Raises:
        InputError: a t_end that is not a positive number, or one that holds fewer than
            :data:`MIN_PERIODS` periods.
    """
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        raise InputError(f"t_end must be a positive number of seconds, got {t_end!r}")
    n = int(round(t_end * rate))
    if n < MIN_PERIODS:
        raise InputError(f"t_end {t_end:g} s holds {t_end * rate:.3g} control periods of {1e3 / rate:g} ms; "
                         f"a run needs at least {MIN_PERIODS}")
    return n


def _clip(x, limit: float):
    """x clipped to ±limit: builtins on a scalar (a tenth of numpy's cost), numpy on arrays."""
    if isinstance(x, np.ndarray):
        return np.minimum(np.maximum(x, -limit), limit)
    return min(max(x, -limit), limit)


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
    progress: Progress | None = None,
) -> LoopRun:
    """Runs the closed loop on a batch of MuJoCo moving-base models.

    Args:
        models: one model (one plant), or one per plant (same sizes and timestep), from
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
        progress: called at every tenth of a run of more than
            :data:`PROGRESS_MIN_STEPS` plant-steps.

    Returns:
        The :class:`LoopRun`; a plant that failed has its ``failure`` set (a single
        plant's run then ends at the failure).

    Raises:
        InputError: a control rate that does not divide the physics rate, a bad t_end.
    """
    model_list = [models] if isinstance(models, mujoco.MjModel) else list(models)
    nbatch = len(model_list)
    plist = [params] * nbatch if isinstance(params, Params) else list(params)
    m0 = model_list[0]
    nsub = steps_per_period(m0, controller.rate)
    nper = periods(t_end, controller.rate)
    dt = m0.opt.timestep
    Ts = nsub * dt
    idx = base_model.actuator_index(m0)
    theta0 = controller.theta_ref if theta0 is None else theta0
    F0 = float(np.clip(controller.F_star, -force_limit, force_limit))
    state = np.stack([base_model.initial_state(m, motion, theta0, p, force=F0) for m, p in zip(model_list, plist)])
    scalar = nbatch == 1  # one plant: the laws run on Python floats (see the module's docstring)
    controller.start(None if scalar else nbatch)
    sensor = sensor or sensors.Ideal()
    psi0 = float(motion.state(np.array([0.0])).psi[0])
    sensor.start(None if scalar else nbatch, _full(nbatch, float(theta0 + psi0), scalar), _full(nbatch, psi0, scalar),
                 controller.rate)
    F, sat = _full(nbatch, F0, scalar), _full(nbatch, abs(controller.F_star) > force_limit, scalar)
    if nthread is None:
        nthread = 0 if scalar else min(nbatch, os.cpu_count() or 1)
    datas = [mujoco.MjData(m0) for _ in range(max(1, nthread))]
    stepped = any(map(stepping.needs_stepping, model_list))
    nu, nstate = m0.nu, state.shape[1]
    z_col, pitch_col = idx["base_z_drive"], idx["base_pitch_drive"]
    jump, _ = jumps(motion, controller.rate, nper * Ts)
    drives = base_model.base_controls(m0, motion, 0.0, nper * nsub, jumped=[k * Ts for k in jump]).reshape(nper, nsub, 2)
    # Every period's controls, the drives filled in: a period then sets the motor's only.
    ctrl_all = np.zeros((nper, nbatch, nsub, nu))
    ctrl_all[..., z_col], ctrl_all[..., pitch_col] = drives[:, None, :, 0], drives[:, None, :, 1]
    out_state = np.empty((nbatch, nsub, nstate))
    out_sens = np.empty((nbatch, nsub, m0.nsensordata))
    dz = motion.state(Ts * np.arange(nper)).dz.tolist()  # O's vertical rate at the samples (for the accelerometer)
    sl = simulation.sensor_slices(m0)
    cols = [sl[n].start for n in ("theta", "theta_dot", "psi", "psi_dot")]
    rec_sens = np.full((nper, nbatch, m0.nsensordata), np.nan)
    rec_F, rec_sat = np.full((nper, nbatch), np.nan), np.zeros((nper, nbatch), dtype=bool)
    failure: list[str | None] = [None] * nbatch
    dead = np.zeros(nbatch, dtype=bool)
    fail_at = np.full(nbatch, nper)  # the sample each plant failed at
    state0 = state.copy()
    marks = set(np.linspace(0, nper, 11).astype(int)[1:]) if progress and nbatch * nper * nsub > PROGRESS_MIN_STEPS else ()
    motor = idx["motor"]
    plants = [m0] if scalar else model_list
    pool_datas = datas if nthread else datas[:1]
    # One plant (direct): mj_step on one MjData, which keeps the state from period to
    # period (see DIRECT_MAX_STEPS). Bit for bit rollout's result: rollout starts each call
    # with the constraint solver's warmstart zeroed, and so does each period here
    # (test_batched_plants_match_single_runs compares the two).
    direct = scalar and not stepped and nsub <= DIRECT_MAX_STEPS
    work = mujoco.MjData(m0)  # impulse_state's scratch
    rows = []  # a single plant's sensor rows, as lists (cheaper than a numpy row each period)
    if direct:
        drive_list = drives.tolist()  # [period][step] -> (base_z_drive, base_pitch_drive)
        d = datas[0]
        mujoco.mj_setState(m0, d, state[0], simulation.FULL)
        d_ctrl, d_sens, d_warm = d.ctrl, d.sensordata, d.qacc_warmstart  # views, resolved once
    with rollout.Rollout(nthread=nthread) as pool, simulation.collect_warnings() as warned:
        for k in range(nper):
            t0 = k * Ts
            before = None
            if k in jump:  # a footfall at t_k: the rates jump (exactly, see base_model.impulse_state)
                before = np.empty((nbatch, m0.nsensordata))
                if direct:
                    mujoco.mj_getState(m0, d, state[0], simulation.FULL)
                for i in range(nbatch):
                    state[i], before[i] = base_model.impulse_state(model_list[i], work, state[i], jump[k])
                if direct:
                    mujoco.mj_setState(m0, d, state[0], simulation.FULL)
            if direct:  # the same controls as ctrl_all's, set one by one
                d_warm.fill(0.0)
                d_ctrl[motor] = F
                for j, (z_drive, pitch_drive) in enumerate(drive_list[k]):
                    d_ctrl[z_col], d_ctrl[pitch_col] = z_drive, pitch_drive
                    mujoco.mj_step(m0, d)
                    if j == 0:  # the sample at a footfall precedes its jump
                        vals = d_sens.tolist() if before is None else before[0].tolist()
                t_end_k = d.time
            else:
                ctrl = ctrl_all[k]
                ctrl[:, :, motor] = F if scalar else F[:, None]
                if stepped:  # MuJoCo lacks rate-dependent dry friction: simulation.rollout_runs' workaround
                    out_state[:], out_sens[:] = stepping.rollout(plants, datas[0], state, ctrl)
                else:
                    pool.rollout(plants, pool_datas, state, ctrl, skip_checks=True, nstep=nsub, state=out_state,
                                 sensordata=out_sens)
                row = out_sens[:, 0] if before is None else before
            # MuJoCo resets a plant whose acceleration blows up (and warns): its clock goes back.
            if scalar:
                if not direct:
                    vals, t_end_k = row[0].tolist(), out_state[0, -1, 0]
                theta, dtheta, psi, dpsi = vals[cols[0]], vals[cols[1]], vals[cols[2]], vals[cols[3]]
                if not (abs(theta) <= THETA_RANGE and not warned and abs(t_end_k - t0 - Ts) < 0.5 * dt):
                    failure[0], fail_at[0] = _why(theta, warned, t0), k
                    break
                rows.append(vals)
            else:
                theta, dtheta, psi, dpsi = (row[:, c] for c in cols)
                bad = ~((np.abs(theta) <= THETA_RANGE) & (np.abs(out_state[:, -1, 0] - t0 - Ts) < 0.5 * dt)) & ~dead
                if warned and not bad.any():  # a warning no plant shows: it cannot be attributed
                    bad = ~dead
                for i in np.flatnonzero(bad):
                    failure[i], fail_at[i] = _why(theta[i], warned, t0), k
                warned.clear()
                dead |= bad
                if dead.all():
                    break
                rec_sens[k] = row
            rec_F[k], rec_sat[k] = F, sat
            raw = controller.command(sensor.read(k, theta + psi, dtheta + dpsi, psi, dpsi, dz[k]))
            F = _clip(raw, force_limit)
            sat = abs(raw) > force_limit
            controller.command_applied(F)
            if not direct:
                state[:] = out_state[:, -1]
            if not scalar and dead.any():
                state[dead] = state0[dead]  # parked: benign, and its records are dropped
            if k + 1 in marks:
                progress((k + 1) / nper)
    if rows:
        rec_sens[:len(rows), 0] = rows
    return _record(m0, Ts * np.arange(nper), rec_sens, rec_F, rec_sat, failure, fail_at)


def _why(theta: float, warned: list[str], t0: float) -> str:
    """Why a plant failed in the period from t0 [s]."""
    if warned:
        why = f"MuJoCo warned: {warned[0].strip().rstrip('.')}"
    elif not math.isfinite(theta):
        why = "the state is not finite"
    elif abs(theta) > THETA_RANGE:
        why = (f"theta = {math.degrees(theta):.4g} deg is outside the mechanism's range (|theta| <= "
               f"{math.degrees(THETA_RANGE):g} deg, and the stroke within its range)")
    else:
        why = "MuJoCo reset the simulation (unstable)"
    return f"{why} in the period from t = {t0:.4g} s"


def _full(nbatch: int, value, scalar: bool):
    return value if scalar else np.full(nbatch, value)


def _record(model, t, rec_sens, rec_F, rec_sat, failure, fail_at) -> LoopRun:
    """The LoopRun of the recorded sensor rows, each plant's rows from its failure on
    NaN; a loop gap past simulation.DIVERGENCE_GAP (checked here, over the whole run at
    once) fails the plant from that sample on."""
    s = base_model.read(model, np.swapaxes(rec_sens, 0, 1), t)
    failure = list(failure)
    for i in range(len(failure)):
        opened = np.flatnonzero(s.loop_gap[i, :fail_at[i]] > simulation.DIVERGENCE_GAP)
        if opened.size:
            fail_at[i] = k = int(opened[0])
            failure[i] = f"the loop opened (gap {s.loop_gap[i, k]:.3g} m) at t = {t[k]:.4g} s"
        rec_sens[fail_at[i]:, i], rec_F[fail_at[i]:, i], rec_sat[fail_at[i]:, i] = np.nan, np.nan, False
    s = base_model.read(model, np.swapaxes(rec_sens, 0, 1), t)
    return LoopRun(t, s.psi, s.theta, s.theta + s.psi, s.dpsi, s.dtheta + s.dpsi, rec_F.T.copy(), rec_sat.T.copy(),
                   tuple(failure))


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
    nper = periods(t_end, controller.rate)
    controller.start(1)
    sensor = sensor or sensors.Ideal()
    psi0 = float(motion.state(np.array([0.0])).psi[0])
    sensor.start(1, np.array([controller.theta_ref + psi0]), np.array([psi0]), controller.rate)
    F = np.array([float(np.clip(controller.F_star, -force_limit, force_limit))])
    sat = np.array([abs(controller.F_star) > force_limit])
    y = (controller.theta_ref, 0.0)
    rows = np.empty((nper, 8))
    for k in range(nper):
        t0 = k * Ts
        base = motion.state(np.array([t0]))
        # A sample at a footfall precedes its jump (as in run_mujoco): ψ̇ before it.
        base = base._replace(dpsi=base.dpsi - sum(i.dpsi for i in motion.impulses if abs(i.t - t0) < 1e-12))
        phi, dphi = np.array([y[0]]) + base.psi, np.array([y[1]]) + base.dpsi
        rows[k] = (t0, base.psi[0], y[0], phi[0], base.dpsi[0], dphi[0], F[0], sat[0])
        tr = moving_base.simulate(model, motion, y[0], float(F[0]), np.array([t0 + Ts]), dtheta0=y[1], t0=t0)
        y = (float(tr.theta[-1]), float(tr.dtheta[-1]))
        raw = controller.command(sensor.read(k, phi, dphi, base.psi, base.dpsi, base.dz))
        F, sat = _clip(raw, force_limit), np.abs(raw) > force_limit
        controller.command_applied(F)
    cols = rows.T
    return LoopRun(cols[0], *(c[None, :] for c in cols[1:7]), cols[7][None, :].astype(bool), (None,))
