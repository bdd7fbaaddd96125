"""The candidates: every effect of the registry (docs/conventions.md §7) at every joint it
applies to, and the bounds a fit gives their parameters."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Mapping, NamedTuple, Sequence

from .. import effects as fx
from .runs import Series


@dataclass(frozen=True)
class Candidate:
    """One entry of the catalogue at one place: ``coulomb_friction@column_pivot``."""

    name: str
    where: str | None = None

    @property
    def kind(self) -> fx.EffectKind:
        return fx.REGISTRY[self.name]

    @property
    def params(self) -> tuple[fx.ParamInfo, ...]:
        """The parameters at this place (units and bounds may depend on the joint)."""
        return self.kind.params_at(self.where)

    def neutral(self) -> dict[str, float]:
        """The values at which the effect does nothing."""
        return self.kind.neutral(self.where)

    def __str__(self) -> str:
        return f"{self.name}@{self.where}" if self.where else self.name


def catalogue() -> list[Candidate]:
    """Every effect of the registry (§7 and §7b) at every joint it applies to."""
    return [Candidate(n, w) for n, w in fx.candidates()]


def dynamic(effects: Iterable[fx.Effect]) -> tuple[fx.Effect, ...]:
    """The effects that change the mechanism (the sensor effects change the measurement)."""
    return tuple(e for e in effects if not e.kind.is_sensor)


def effect_key(effect: fx.Effect) -> tuple:
    """A hashable full-precision key (``str(effect)`` rounds to 6 digits, finite
    differences do not)."""
    return (effect.name, effect.where, tuple(float(v) for v in effect.values.values()))


class Bounds(NamedTuple):
    """The interval a fit keeps one parameter in [the parameter's unit]."""

    lo: float
    hi: float


STOP_CLEARANCE = 0.005
"""An end stop is fitted at least this far beyond every run's initial angle [rad]: the
platform starts at rest, so no stop holds it at t = 0."""
LAG_MIN_STEPS = 0.5
"""actuator_lag's tau is fitted ≥ this many timesteps: RK4 steps the filter
act' = (u − act)/tau stably only for dt/tau < 2.79 (measured: tau = 0.2 ms diverges on a
1 ms step, tau = 0.5 ms is within 1.3e-4° of the 0.1 ms model)."""
STRIBECK_SPEED = (0.01, 30.0)
"""stribeck_friction's speed is fitted within these multiples of its scale (0.1 rad/s,
3 mm/s at the slide): below, the fall to kinetic happens within the first 1e-3 rad/s,
where the runs show no samples; above, the level never reaches kinetic on a run
(the platform turns at ≲ 3 rad/s) and only ``static`` is seen."""


def fit_bounds(pi: fx.ParamInfo) -> Bounds:
    """Finite optimizer bounds from the registry's physical bounds (± 1000 scales of
    neutral where a bound is infinite; an open lower bound moved inside by 1e-6 scale)."""
    big = 1e3 * pi.scale
    lo = max(pi.lower, pi.neutral - big) if math.isfinite(pi.lower) else pi.neutral - big
    hi = min(pi.upper, pi.neutral + big) if math.isfinite(pi.upper) else pi.neutral + big
    if pi.open_lower:
        lo = lo + 1e-6 * pi.scale
    return Bounds(lo, hi)


def _stop_bounds(lo_pi: fx.ParamInfo, hi_pi: fx.ParamInfo, series: Sequence[Series]) -> list[Bounds]:
    """The lower and the upper stop's bounds, leaving every initial angle free."""
    th0_min = min(float(s.theta[0]) for s in series)
    th0_max = max(float(s.theta[0]) for s in series)
    lo = Bounds(lo_pi.lower, max(lo_pi.lower + 1e-9, min(lo_pi.upper, th0_min - STOP_CLEARANCE)))
    hi = Bounds(min(hi_pi.upper - 1e-9, max(hi_pi.lower, th0_max + STOP_CLEARANCE)), hi_pi.upper)
    return [lo, hi]


def candidate_bounds(c: Candidate, series: Sequence[Series], dt: float) -> list[Bounds]:
    """The optimizer's bounds for each parameter of c: the physical ones, narrowed where
    the data or the timestep dt [s] require it (end stops clear of the initial angles; a
    lag of at least ``LAG_MIN_STEPS`` steps)."""
    if c.name == "end_stop":
        return _stop_bounds(*c.params, series)
    out = [fit_bounds(pi) for pi in c.params]
    if c.name == "actuator_lag":
        out = [Bounds(max(b.lo, LAG_MIN_STEPS * dt), b.hi) for b in out]
    if c.name == "stribeck_friction":
        s = c.params[2].scale
        out[2] = Bounds(max(out[2].lo, STRIBECK_SPEED[0] * s), min(out[2].hi, STRIBECK_SPEED[1] * s))
    return out


def make_clipped(c: Candidate, values: Mapping[str, float]) -> fx.Effect:
    """The effect with values clipped into the fit bounds of its registry entry.

    Raises:
        InputError: values that are in bounds one by one but not together.
    """
    clean = {}
    for pi in c.params:
        b = fit_bounds(pi)
        clean[pi.name] = float(min(max(values[pi.name], b.lo), b.hi))
    return fx.make_effect(c.name, c.where, **clean)
