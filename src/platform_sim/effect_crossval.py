"""Each effect of the registry in MuJoCo against the same effect in the analytic model.

Every candidate (effect at each joint it applies to) is run at one realistic magnitude
(:data:`CASES`) on all eleven standard experiments, in both models, and compared sample by
sample on MuJoCo's 0.1 ms grid. ``platform-sim effects --check`` prints the result, and
``tests/test_effects.py`` asserts it.

Tolerances (max |θ_MuJoCo − θ_analytic|):

- :data:`SMOOTH_TOL_DEG` for the smooth effects, the baseline agreement of ``validate``.
- :data:`NONSMOOTH_TOL_DEG` for dry friction and the end stop. The analytic side is exact
  (stick/slip and stop contact found as events); what is left is MuJoCo's fixed-step RK4
  across the kinks of the law, which shrinks when the timestep is cut (in proportion for
  friction reversals, faster for stop impacts): discretization, not a different law.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import numpy as np

from . import effects, experiments
from .reference import THETA_STOP

SMOOTH_TOL_DEG = 1e-4
"""Agreement required of the smooth effects [°]."""
NONSMOOTH_TOL_DEG = 1e-2
"""Agreement required of dry friction and the end stop [°]."""
NONSMOOTH = ("coulomb_friction", "end_stop")
"""The effects whose law has kinks (sticking, stop contact)."""
STOP_T_END = 0.3
"""Runs with end stops end here [s]: held at a stop, they never reach 25°."""

CASES = {
    ("coulomb_friction", "column_pivot"): "coulomb_friction@column_pivot:level=2e-4",
    ("coulomb_friction", "motor_pivot"): "coulomb_friction@motor_pivot:level=3e-4",
    ("coulomb_friction", "shaft_pin"): "coulomb_friction@shaft_pin:level=2e-4",
    ("coulomb_friction", "shaft_slide"): "coulomb_friction@shaft_slide:level=0.01",
    ("viscous_friction", "column_pivot"): "viscous_friction@column_pivot:coef=5e-5",
    ("viscous_friction", "motor_pivot"): "viscous_friction@motor_pivot:coef=1e-4",
    ("viscous_friction", "shaft_pin"): "viscous_friction@shaft_pin:coef=5e-5",
    ("viscous_friction", "shaft_slide"): "viscous_friction@shaft_slide:coef=0.1",
    ("payload", None): "payload:mass=0.03,x=-0.005,y=0.01",
    ("actuator_gain", None): "actuator_gain:gain=0.9",
    ("actuator_offset", None): "actuator_offset:force=0.01",
    ("actuator_lag", None): "actuator_lag:tau=0.005",
    ("sensor_bias", None): "sensor_bias:offset=0.005",
    ("base_tilt", None): "base_tilt:angle=0.02",
    ("end_stop", "column_pivot"): "end_stop@column_pivot:lower=-0.24,upper=0.24",
}
"""One realistic magnitude for every candidate (name, where) of the registry."""


def tolerance(name: str) -> float:
    """The agreement required of effect ``name`` [°]."""
    return NONSMOOTH_TOL_DEG if name in NONSMOOTH else SMOOTH_TOL_DEG


def experiment_for(exp: experiments.Experiment, effect: effects.Effect) -> experiments.Experiment:
    """The standard experiment as run with ``effect`` (shortened for end stops)."""
    return dataclasses.replace(exp, t_end=STOP_T_END) if effect.name == "end_stop" else exp


class Agreement(NamedTuple):
    """One effect on one experiment.

    Attributes:
        dev_deg: max |θ_MuJoCo − θ_analytic| with the effect [°].
        size_deg: max |measured θ with − θ without the effect| in MuJoCo, while both stay
            within 25° [°]: how much the effect does, so that agreement is not trivial.
    """

    dev_deg: float
    size_deg: float


@functools.lru_cache(maxsize=None)
def agreement(spec: str, exp_name: str) -> Agreement:
    """Runs effect ``spec`` on standard experiment ``exp_name`` in both models (cached)."""
    effect = effects.parse_effect(spec)
    exp = experiment_for(experiments.standard(exp_name), effect)
    mj = experiments.run_mujoco(exp, effects=[effect])
    an = experiments.run_analytic(exp, mj.t, effects=[effect])
    if len(an.t) != len(mj.t):
        raise RuntimeError(f"{spec} on {exp_name}: the analytic run ended at {an.t[-1]:g} s, MuJoCo's at {mj.t[-1]:g} s")
    dev = float(np.degrees(np.max(np.abs(mj.deviation(an)))))
    base = experiments.run_mujoco(exp)
    n = min(len(base.t), len(mj.t))
    inside = (np.abs(base.theta[:n]) <= THETA_STOP) & (np.abs(mj.theta[:n]) <= THETA_STOP)
    measured = effect.measure(mj.theta[:n])  # sensor effects act on the measurement only
    return Agreement(dev, float(np.degrees(np.max(np.abs(measured - base.theta[:n])[inside]))))


class CaseResult(NamedTuple):
    """One candidate over all standard experiments: worst deviation, largest effect size
    [°], and the tolerance [°]."""

    spec: str
    dev_deg: float
    size_deg: float
    tolerance_deg: float

    @property
    def passed(self) -> bool:
        return self.dev_deg <= self.tolerance_deg


def run() -> list[CaseResult]:
    """Every case of :data:`CASES` on every standard experiment."""
    names = [e.name for e in experiments.standard_experiments()]
    out = []
    for (name, _), spec in CASES.items():
        rows = [agreement(spec, e) for e in names]
        out.append(CaseResult(spec, max(r.dev_deg for r in rows), max(r.size_deg for r in rows), tolerance(name)))
    return out


def summary(results: list[CaseResult]) -> dict[str, float]:
    """The figures README quotes: worst deviation of the smooth effects, of dry friction
    and of the end stop [°], and the range of effect sizes [°]."""
    def worst(pred) -> float:
        return max(r.dev_deg for r in results if pred(effects.parse_effect(r.spec).name))

    return {
        "smooth_max_dev_deg": worst(lambda n: n not in NONSMOOTH),
        "coulomb_max_dev_deg": worst(lambda n: n == "coulomb_friction"),
        "end_stop_max_dev_deg": worst(lambda n: n == "end_stop"),
        "min_size_deg": min(r.size_deg for r in results),
        "max_size_deg": max(r.size_deg for r in results),
    }
