"""Experiment design: the run that tells two fitted models apart.

Two designs are proposed for every ambiguity: the standard experiment (docs/conventions.md
§5) on which the two models differ most, and the force profile (:mod:`platform_sim.force_profiles`,
as ``simulate --force-profile`` takes it) on which they differ most, a run a user can
make on the rig.
"""

from __future__ import annotations

import math
import shlex
from typing import Sequence

import numpy as np

from .. import effects as fx
from .. import experiments as ex
from .. import force_profiles, mjcf, simulation
from ..errors import InputError
from ..kinematics import LoopClosureError
from ..params import PAPER, Params
from .budget import Budget
from .candidates import dynamic, effect_key
from .rollouts import measured

TELL_APART_T_MAX = 0.5
"""Longest run when comparing two fitted models [s]."""
PROFILE_HOLD = 1e-3
"""Control sample of the proposed force profiles [s]: the 1 kHz of ``simulate``'s default
rate, a whole number of MuJoCo steps."""
PROFILES = (
    "step:level=0.2,at=0.1",
    "step:level=-0.2,at=0.1",
    "square:amp=0.2,freq_hz=5",
    "square:amp=0.2,freq_hz=10",
    f"chirp:amp=0.2,f0_hz=2,f1_hz=20,t1={TELL_APART_T_MAX:g}",
    "prbs:amp=0.2,period=0.02",
)
"""The force profiles tried, each from rest at ±``PROFILE_THETA0_DEG``: the standard
experiments' 0.2 N, switched in the ways a rig's identification run can (a step, square
waves, a sweep, a pseudo-random sequence)."""
PROFILE_THETA0_DEG = (-13.0, 13.0)
"""Start angles of the profile runs [°] (the standard experiments')."""
MAX_DESIGNED = 5
"""Runs are proposed for the closest this many alternatives of a found effect (each costs
~1 s of simulation). More alternatives than this mean data that determine little (10
samples: 17 alternatives, whose designs took 40 s), which the report says instead."""


class Runs:
    """The measured θ of fitted models on the design runs, each simulated once: the found
    effect's model is compared with every alternative of it on the same runs."""

    def __init__(self):
        self._cache: dict[tuple, tuple[np.ndarray, np.ndarray] | None] = {}

    def measured(self, effects: Sequence[fx.Effect], p: Params, extra: Sequence[fx.Effect], theta0: float,
                 force, force_key) -> tuple[np.ndarray, np.ndarray] | None:
        """(t [s], measured θ [rad]) of the model with ``effects`` (and ``extra``, the
        experiment's payloads) from rest at theta0 [rad] under ``force`` (a constant [N]
        or a profile; ``force_key`` names it), on the full-accuracy MuJoCo model until
        |θ| = 25° or ``TELL_APART_T_MAX``; None if it cannot be run."""
        key = (tuple(effect_key(e) for e in effects), p, tuple(effect_key(e) for e in extra), theta0, force_key)
        if key not in self._cache:
            try:
                model = mjcf.build_model(p, effects=[*extra, *dynamic(effects)])
                with simulation.collect_warnings():
                    run = simulation.simulate(model, theta0, force, p=p, t_max=TELL_APART_T_MAX)
                self._cache[key] = (run.t, measured(run.theta, run, effects))
            except (simulation.SimulationError, LoopClosureError, InputError):
                self._cache[key] = None
        return self._cache[key]

    def difference(self, effects_a: Sequence[fx.Effect], effects_b: Sequence[fx.Effect], p: Params,
                   extra: Sequence[fx.Effect], theta0: float, force, force_key) -> tuple[float, float, float] | None:
        """(RMS [°], max [°], duration [s]) of the difference of the two models' measured θ
        over their common samples (see :meth:`measured`); None if either cannot be run."""
        runs = [self.measured(e, p, extra, theta0, force, force_key) for e in (effects_a, effects_b)]
        if None in runs:
            return None
        n = min(len(runs[0][1]), len(runs[1][1]))
        d = runs[0][1][:n] - runs[1][1][:n]
        return (math.degrees(float(np.sqrt(np.mean(d**2)))), math.degrees(float(np.max(np.abs(d)))),
                float(runs[0][0][n - 1]))


def best_profile(effects_a: Sequence[fx.Effect], effects_b: Sequence[fx.Effect], base: Params = PAPER,
                 budget: Budget | None = None, runs: Runs | None = None) -> dict | None:
    """The force profile of ``PROFILES`` (from ±13°) on which two fitted models differ most.

    Args:
        effects_a, effects_b: the two models' effects.
        base: the mechanism's parameters (gravity and friction as they are).
        budget: once it has run out, no further profile is run (None: unbounded).
        runs: the runs already simulated (None: a fresh :class:`Runs`).

    Returns:
        {"force_profile": spec, "theta0_deg", "t_end_s", "simulate": the ``platform-sim
        simulate`` command of the run (add ``--effect`` and ``--out``), "rms_diff_deg",
        "max_diff_deg"} of the largest RMS difference, or None if none runs on both.
    """
    runs = Runs() if runs is None else runs
    best = None
    for spec in PROFILES:
        force = force_profiles.parse(spec, hold=PROFILE_HOLD)
        for th0 in PROFILE_THETA0_DEG:
            if budget is not None and budget.expired():
                return best
            got = runs.difference(effects_a, effects_b, base, (), math.radians(th0), force, spec)
            if got is None or (best is not None and got[0] <= best["rms_diff_deg"]):
                continue
            rms, mx, t_end = got
            t_end = math.floor(t_end / PROFILE_HOLD + 1e-9) * PROFILE_HOLD
            best = {"force_profile": spec, "theta0_deg": th0, "t_end_s": round(t_end, 6),
                    "simulate": (f"platform-sim simulate --model mujoco --theta0-deg={th0:g} --force-profile "
                                 f"{shlex.quote(spec)} --t-end {t_end:g}"),
                    "rms_diff_deg": rms, "max_diff_deg": mx}
    return best


def tell_apart(effects_a: Sequence[fx.Effect], effects_b: Sequence[fx.Effect], base: Params = PAPER,
               budget: Budget | None = None, runs: Runs | None = None) -> dict | None:
    """The standard experiment (docs/conventions.md §5) on which two fitted models differ
    most, and the force profile (:func:`best_profile`).

    Both run from rest until |θ| = 25° (at most ``TELL_APART_T_MAX``) on the full-accuracy
    MuJoCo model; their measured θ is compared over the common samples. Pass one
    :class:`Runs` to every call that compares the same model with others.

    Returns:
        {"experiment", "rms_diff_deg", "max_diff_deg", "profile": :func:`best_profile` or
        None} of the standard experiment with the largest RMS difference, or None if no
        standard experiment runs on both.
    """
    runs = Runs() if runs is None else runs
    best = None
    for exp in ex.standard_experiments():
        if budget is not None and budget.expired():
            break
        got = runs.difference(effects_a, effects_b, exp.params(base), ex.payload_effects(exp.payloads), exp.theta0,
                              exp.force, exp.name)
        if got is not None and (best is None or got[0] > best["rms_diff_deg"]):
            best = {"experiment": exp.name, "rms_diff_deg": got[0], "max_diff_deg": got[1]}
    if best is not None:
        best["profile"] = best_profile(effects_a, effects_b, base, budget, runs)
    return best


def over_noise(ta: dict | None, sigma: float) -> None:
    """Adds ``over_noise`` (the RMS difference over σ̂ [rad]) to a :func:`tell_apart`
    result and to its profile, in place."""
    for d in (ta, (ta or {}).get("profile")):
        if d is not None:
            d["over_noise"] = math.radians(d["rms_diff_deg"]) / sigma
