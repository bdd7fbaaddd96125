"""Each effect of the registry in MuJoCo against the same effect in the analytic model.

Every candidate of the registry (each kind at each joint it applies to) is run at the
realistic magnitude its kind declares (``EffectKind.crossval``, :data:`CASES`) on all
eleven standard experiments, in both models, and compared sample by sample on MuJoCo's
0.1 ms grid. A sensor effect is compared on the measurement: both models' θ read through
it. ``stribeck_friction`` runs on MuJoCo through the Python stepping of
:mod:`platform_sim.stepping`, as every MuJoCo run of a model that carries it.
``platform-sim effects --check`` prints the result, and ``tests/test_effects.py`` asserts it.

Tolerances (max |θ_MuJoCo − θ_analytic|): each kind's tolerance class
(:data:`platform_sim.effects.declare.TOLERANCE_CLASSES`): ``SMOOTH_TOL_DEG`` for the
smooth effects, the baseline agreement of ``validate``; ``NONSMOOTH_TOL_DEG`` for dry
friction and the end stop, whose analytic side is exact (stick/slip and stop contact
found as events), where what is left is MuJoCo's fixed-step RK4 across the kinks of the
law, which shrinks when the timestep is cut (in proportion for friction reversals, faster
for stop impacts): discretization, not a different law.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Callable, NamedTuple

import numpy as np

from . import effects, experiments
from .effects.declare import DRY_FRICTION, SMOOTH, TOLERANCE_CLASSES
from .reference import THETA_STOP

SMOOTH_TOL_DEG = SMOOTH.tol_deg
"""Agreement required of the smooth effects [°]."""
NONSMOOTH_TOL_DEG = DRY_FRICTION.tol_deg
"""Agreement required of dry friction and the end stop [°] (the two classes share it)."""

CASES = {(kind.name, where): str(effects.make_effect(kind.name, where, **kind.crossval.values[where]))
         for kind in effects.REGISTRY.values() for where in kind.places()}
"""Every candidate (name, where) of the registry → the spec of its kind's case."""


def tolerance(name: str) -> float:
    """The agreement required of effect ``name`` [°]."""
    return effects.REGISTRY[name].crossval.tolerance.tol_deg


def experiment_for(exp: experiments.Experiment, effect: effects.Effect) -> experiments.Experiment:
    """The standard experiment as run with ``effect`` (ended at its case's ``t_end``)."""
    t_end = effect.kind.crossval.t_end
    return exp if t_end is None else dataclasses.replace(exp, t_end=t_end)


class Agreement(NamedTuple):
    """One effect on one experiment.

    Attributes:
        dev_deg: max |θ_MuJoCo − θ_analytic| with the effect, as measured [°].
        size_deg: max |measured θ with − θ without the effect| in MuJoCo, while both stay
            within 25° [°]: how much the effect does, so that agreement is not trivial.
    """

    dev_deg: float
    size_deg: float


@functools.lru_cache(maxsize=None)
def _without(exp_name: str, t_end: float | None) -> experiments.Trace:
    """Standard experiment ``exp_name`` on MuJoCo without effects (ended at t_end)."""
    return experiments.run_mujoco(dataclasses.replace(experiments.standard(exp_name), t_end=t_end))


@functools.lru_cache(maxsize=None)
def agreement(spec: str, exp_name: str) -> Agreement:
    """Runs effect ``spec`` on standard experiment ``exp_name`` in both models (cached)."""
    effect = effects.parse_effect(spec)
    exp = experiment_for(experiments.standard(exp_name), effect)
    mj = experiments.run_mujoco(exp, effects=[effect])
    an = experiments.run_analytic(exp, mj.t, effects=[effect])
    if len(an.t) != len(mj.t):
        raise RuntimeError(f"{spec} on {exp_name}: the analytic run ended at {an.t[-1]:g} s, MuJoCo's at {mj.t[-1]:g} s")
    # Sensor effects act on the measurement only: both models' θ read through the effect.
    measured = effect.measure(mj.theta, mj.t)
    dev = float(np.degrees(np.max(np.abs(measured - effect.measure(an.theta, an.t)))))
    base = _without(exp_name, exp.t_end)
    n = min(len(base.t), len(mj.t))
    inside = (np.abs(base.theta[:n]) <= THETA_STOP) & (np.abs(mj.theta[:n]) <= THETA_STOP)
    return Agreement(dev, float(np.degrees(np.max(np.abs(measured[:n] - base.theta[:n])[inside]))))


class CaseResult(NamedTuple):
    """One candidate over all standard experiments: worst deviation, largest effect size
    [°], the tolerance [°] and its class (``ToleranceClass.key``)."""

    spec: str
    dev_deg: float
    size_deg: float
    tolerance_deg: float
    tolerance_class: str

    @property
    def passed(self) -> bool:
        return self.dev_deg <= self.tolerance_deg


def run(progress: Callable[[str], None] | None = None) -> list[CaseResult]:
    """Every case of :data:`CASES` on every standard experiment; ``progress`` is called
    with one line before each case (``effects --check`` prints them)."""
    names = [e.name for e in experiments.standard_experiments()]
    out = []
    for k, ((name, _), spec) in enumerate(CASES.items(), 1):
        if progress is not None:
            progress(f"effect {k}/{len(CASES)}: {spec}")
        rows = [agreement(spec, e) for e in names]
        cls = effects.REGISTRY[name].crossval.tolerance
        out.append(CaseResult(spec, max(r.dev_deg for r in rows), max(r.size_deg for r in rows), cls.tol_deg, cls.key))
    return out


def summary(results: list[CaseResult]) -> dict[str, float]:
    """The figures README quotes: the worst deviation of each tolerance class
    (``<key>_max_dev_deg``: smooth effects, dry friction, the end stop) and the range of
    effect sizes [°]."""
    out = {f"{cls.key}_max_dev_deg": max(r.dev_deg for r in results if r.tolerance_class == cls.key)
           for cls in TOLERANCE_CLASSES if any(r.tolerance_class == cls.key for r in results)}
    out["min_size_deg"] = min(r.size_deg for r in results)
    out["max_size_deg"] = max(r.size_deg for r in results)
    return out


def summary_line(summary: dict[str, float]) -> str:
    """The check's last line: each class's worst deviation and the effect sizes."""
    worst = [f"{cls.label}: max {summary[f'{cls.key}_max_dev_deg']:.2g} deg" for cls in TOLERANCE_CLASSES
             if f"{cls.key}_max_dev_deg" in summary]
    return "; ".join(worst + [f"effect sizes {summary['min_size_deg']:.2g} to {summary['max_size_deg']:.2g} deg"])
