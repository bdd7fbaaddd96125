"""A model run read through the sensor: the synthetic measurements of ``simulate``.

The data flow is experiment → model run (MuJoCo or analytic, :func:`run_model`) → the
sensor (:mod:`sensor`) → a :class:`~platform_sim.data.Measurement`
(:func:`make_measurement`). ``platform-sim simulate`` writes it as a CSV; the tests and the
diagnose benchmark build their data with it.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from . import analytic, effects as fx, experiments, kinematics, simulation
from .data import Measurement, format_payloads
from .errors import InputError
from .experiments import Experiment
from .params import PAPER, Params
from .reference import THETA_REACH, THETA_STOP
from .sensor import Sensor
from .trace import Trace

MODELS = ("mujoco", "analytic", "analytic-1body")
T_END_MAX = 60.0
"""Longest run accepted [s]."""
T_MAX = 5.0
"""Where a run without t_end ends if |θ| never reaches 25° [s] (both models)."""


def run_model(model: str, exp: Experiment, base: Params = PAPER, effects: Sequence[fx.Effect] = ()) -> Trace:
    """Runs one experiment on one model, with the effects (sensor effects aside).

    Returns:
        θ on the model's own grid (MuJoCo: every step), with ``sol`` giving θ and θ̇ at
        any times within the run (exact for the analytic models, linear between
        MuJoCo's steps).

    Args:
        model: one of MODELS.
        exp: the experiment (start angle, force, gravity, friction, t_end).
        base: parameters before gravity and friction are switched.
        effects: catalogue effects.

    Raises:
        InputError: the run cannot be integrated (diverged MuJoCo run, analytic overflow).
    """
    if model == "mujoco":
        mj = experiments.build_mujoco(exp, base, effects)
        check_hold(exp.force, mj.opt.timestep)
        run = simulation.simulate(mj, exp.theta0, exp.force, p=exp.params(base), t_end=exp.t_end, t_max=T_MAX)
        return Trace(run.t, run.theta, run.dtheta,
                     sol=lambda ts: np.vstack([np.interp(ts, run.t, run.theta), np.interp(ts, run.t, run.dtheta)]))
    am = experiments.analytic_model(exp, base, bodies=1 if model == "analytic-1body" else 3, effects=effects)
    try:
        with np.errstate(over="raise", invalid="raise", divide="raise"):
            tr = analytic.simulate(am, exp.theta0, exp.force, t_end=exp.t_end, t_max=T_MAX)
    except (OverflowError, FloatingPointError, RuntimeError) as exc:
        # An overflow, or analytic.simulate's RuntimeError for a failed integration: as
        # with simulation.SimulationError, the inputs ask for what the model cannot run.
        raise InputError(f"the {model} model cannot integrate this run ({type(exc).__name__}: "
                         f"{str(exc).splitlines()[0]}; the force may be too large)") from None
    return tr


def check_hold(force, dt: float) -> None:
    """Raises InputError unless a profile's control sample is a whole number of MuJoCo
    steps dt [s]: otherwise MuJoCo, which samples the command at each step's start, would
    switch later than the analytic model (see :mod:`force_profiles`)."""
    hold = getattr(force, "hold", None)
    if hold is not None and abs(hold / dt - round(hold / dt)) > 1e-6 * hold / dt:
        raise InputError(f"the force profile's control sample {hold:g} s (the sample period) "
                         f"is not a whole number of MuJoCo steps ({dt:g} s): choose another --rate")


def make_measurement(model: str, theta0: float, force: float | Callable = 0.0, *, t_end: float | None = None,
                     gravity: bool = True, friction: bool = True, effects: Sequence[fx.Effect] = (),
                     sensor: Sensor = Sensor(), name: str = "measurement", notes: str | None = None,
                     base: Params = PAPER, payloads: Sequence[fx.Effect] = ()) -> Measurement:
    """Simulates an experiment and reads it with the sensor: the Measurement ``simulate`` writes.

    ``payloads`` are known loads (``payload`` effects): applied to the model like
    ``effects``, and stated in the measurement's ``payload`` metadata (docs/conventions.md
    §6), where ``effects`` stay unstated.

    ``force`` is a constant [N] or a profile of :mod:`force_profiles` (any function of t
    that is constant over each MuJoCo step); the force column is the command at the
    sample times, so that its zero-order hold is the applied command when the profile's
    control sample is the sample period.

    Raises:
        InputError: bad arguments (see :func:`check_arguments`).
    """
    effects = [*payloads, *effects]
    check_arguments(model, theta0, force, t_end, effects)
    exp = Experiment(name, theta0, force, gravity=gravity, friction=friction, t_end=t_end)
    p = exp.params(base)
    run = run_model(model, exp, base, effects)
    t_last = min(float(run.t[-1]), T_MAX if t_end is None else float(t_end))
    check_reach(run, t_last)
    t_s = sensor.times(t_last)
    theta = sensor.read(np.atleast_2d(run.sol(t_s))[0], effects)
    meta = {"name": name, "gravity": repr(float(p.g))}
    if payloads:
        meta["payload"] = format_payloads(payloads)
    if notes is not None:
        meta["notes"] = notes
    f_s = np.broadcast_to(force(t_s) if callable(force) else float(force), t_s.shape).astype(float)
    return Measurement(t_s, theta, f_s, metadata=meta)


def check_reach(run: Trace, t_last: float) -> None:
    """Raises InputError if the run's true θ goes beyond the mechanism's reach
    (``reference.THETA_REACH``, past vertical) up to ``t_last`` [s]: such a pose is none
    of the mechanism's, so no such run is written as a measurement (``diagnose`` would
    refuse it)."""
    t, theta = np.asarray(run.t), np.asarray(run.theta)
    over = (t <= t_last) & ~(np.abs(theta) <= THETA_REACH)
    if np.any(over):
        i = int(np.argmax(over))
        raise InputError(f"the run leaves the mechanism's reach |theta| <= {math.degrees(THETA_REACH):g} deg at "
                         f"t = {t[i]:.4g} s (theta = {math.degrees(theta[i]):.4g} deg, past vertical): end it "
                         f"earlier with --t-end, or leave --t-end out to stop at {math.degrees(THETA_STOP):g} deg")


def check_arguments(model: str, theta0: float, force: float | Callable, t_end: float | None, effects: Sequence) -> None:
    """Raises InputError for arguments no run can honour."""
    if model not in MODELS:
        raise InputError(f"unknown model {model!r} (one of {', '.join(MODELS)})")
    if not math.isfinite(theta0):
        raise InputError(f"--theta0-deg must be a finite angle, got {math.degrees(theta0)!r}")
    if abs(theta0) > THETA_REACH:
        raise InputError(f"--theta0-deg {math.degrees(theta0):g}: no pose of the mechanism "
                         f"(|theta| <= {math.degrees(THETA_REACH):g} deg: the platform would lie past vertical)")
    kinematics.check_closes(theta0, PAPER)
    if t_end is None and abs(theta0) >= THETA_STOP:
        raise InputError(
            f"--theta0-deg {math.degrees(theta0):g}: the run ends at |theta| = 25 deg; start inside it or give --t-end"
        )
    if not callable(force) and not math.isfinite(force):
        raise InputError(f"--force must be a finite number [N], got {force!r}")
    if t_end is not None and not (math.isfinite(t_end) and 0 < t_end <= T_END_MAX):
        raise InputError(f"--t-end must be > 0 and <= {T_END_MAX:g} s, got {t_end!r}")
    for e in effects:
        why = e.kind.start_problem(e.values, theta0) if e.kind.start_problem else None
        if why:
            raise InputError(f"effect {e}: {why}")
