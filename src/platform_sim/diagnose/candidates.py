"""The candidates: every effect of the registry (docs/conventions.md §7) at every joint it
applies to, and the bounds a fit gives their parameters."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

from .. import effects as fx
from ..effects.declare import Bounds, FitContext, fit_bounds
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


def context(series: Sequence[Series], dt: float) -> FitContext:
    """What the kinds' fit bounds and grids may depend on: the timestep dt [s] and the
    measured angles of ``series``."""
    return FitContext(dt, [s.theta for s in series])


def candidate_bounds(c: Candidate, series: Sequence[Series], dt: float) -> list[Bounds]:
    """The optimizer's bounds for each parameter of c: the physical ones, narrowed where
    the data or the timestep dt [s] require it (:meth:`platform_sim.effects.EffectKind.fit_bounds`:
    an end stop clear of the initial angles, a lag of at least half a step, ...)."""
    return c.kind.fit_bounds(c.where, context(series, dt))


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
