"""One spatial run on either model, sampled at a sensor rate (``simulate --model spatial``).

The platform starts at rest at an orientation; each leg's force is a number, a force
profile (:mod:`platform_sim.force_profiles`, held per sample) or ``hold`` (the equal
force F* that holds home). The run lasts ``t_end`` and stops early as :mod:`.stops` says.
"""

from __future__ import annotations

import math

import numpy as np

from .. import force_profiles
from ..errors import InputError
from . import experiments, stops
from .experiments import Experiment, Trace
from .params import SPATIAL, SpatialParams

MODELS = ("spatial", "spatial-analytic")
"""``simulate --model`` values: the spatial MuJoCo model and the spatial analytic model."""
T_MAX = 60.0
"""Longest run [s]."""
HOLD = "hold"


def leg_forces(specs: list[str], *, rate: float, t_end: float, sp: SpatialParams = SPATIAL):
    """The three legs' forces from their specs: (forces for :mod:`.forces`, their labels).

    Args:
        specs: none (no force), or one per leg: a number [N], ``hold`` (F*), or a force
            profile spec.
        rate: the sample rate [Hz]; profiles hold each value for one sample.
        t_end: the run's end [s] (a chirp's default sweep length).

    Raises:
        InputError: not three specs, or a spec that is not a force.
    """
    if not specs:
        return [0.0, 0.0, 0.0], ["0", "0", "0"]
    if len(specs) != 3:
        raise InputError(f"--leg-force: give it three times (legs 0, 1, 2), got {len(specs)}")
    out = []
    for i, spec in enumerate(specs):
        text = spec.strip()
        if text == HOLD:
            out.append(experiments.holding_force(sp))
            continue
        try:
            value = float(text)
        except ValueError:
            try:
                out.append(force_profiles.parse(text, hold=1.0 / rate, t_end=t_end))
            except InputError as exc:
                raise InputError(f"--leg-force for leg {i}: {exc}") from None
            continue
        if not math.isfinite(value):
            raise InputError(f"--leg-force for leg {i}: expected a finite force [N], got {spec!r}")
        out.append(value)
    return out, [s.strip() for s in specs]


def check_rate(rate: float) -> float:
    """The sample period [s].

    Raises:
        InputError: a rate that is not positive and finite.
    """
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"--rate must be a positive number of Hz, got {rate!r}")
    return 1.0 / rate


def sampled_timestep(period: float, timestep: float) -> float:
    """The MuJoCo step for samples every ``period`` [s]: the model's own ``timestep``, or
    the largest step below it that divides the period (a finer step only closes the loops
    tighter, docs/spatial.md)."""
    return period / max(1, math.ceil(period / timestep * (1 - 1e-9)))


def simulate(model_kind: str, roll: float, pitch: float, yaw: float, forces, *, t_end: float = stops.T_END,
             rate: float = 1000.0, gravity: bool = True, friction: bool = True,
             sp: SpatialParams = SPATIAL) -> tuple[Trace, float]:
    """Runs one spatial experiment from rest; (trace on the sample grid, period [s]).

    Args:
        model_kind: ``spatial`` (MuJoCo) or ``spatial-analytic``.
        roll, pitch, yaw: the start orientation [rad].
        forces: the three legs' forces (:func:`leg_forces`).
        t_end: end time [s], at most :data:`T_MAX`; the run may stop earlier.
        rate: sample rate [Hz]; MuJoCo steps at :func:`sampled_timestep`.
        gravity, friction: switches.
    """
    if model_kind not in MODELS:
        raise InputError(f"unknown spatial model {model_kind!r} (one of {', '.join(MODELS)})")
    if not (math.isfinite(t_end) and 0 < t_end <= T_MAX):
        raise InputError(f"--t-end must be in (0, {T_MAX:g}] s, got {t_end!r}")
    for name, angle in (("--roll-deg", roll), ("--pitch-deg", pitch), ("--yaw-deg", yaw)):
        if not (math.isfinite(angle) and abs(angle) <= math.radians(90)):
            raise InputError(f"{name} must be a finite angle within ±90°, got {math.degrees(angle)!r}")
    exp = Experiment("simulate", roll, pitch, yaw, hold=False, profile=forces, gravity=gravity, friction=friction,
                     t_end=t_end)
    if model_kind == "spatial":
        period = check_rate(rate)
        model = experiments.build_mujoco(exp, sp)
        dt = sampled_timestep(period, model.opt.timestep)
        if dt != model.opt.timestep:
            model = experiments.build_mujoco(exp, sp, timestep=dt)
        trace = experiments.run_mujoco(exp, sp, model)
        step = int(round(period / model.opt.timestep))
        k = np.arange(0, len(trace.t), step)
        trace = Trace(trace.t[k], trace.quat[k], trace.omega[k], trace.S[k], trace.stop,
                      {key: v[k] for key, v in trace.extra.items()})
    else:
        period = check_rate(rate)
        grid = period * np.arange(int(math.floor(t_end / period + 1e-9)) + 1)
        trace = experiments.run_analytic(exp, grid, sp, stop=True)
    if len(trace.t) < 2:
        raise InputError(f"the run stops at once ({stops.describe(trace.stop, float(trace.t[-1]))}): "
                         "start inside the workspace")
    return trace, period
