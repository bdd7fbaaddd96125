"""The generic pieces an effect kind declares for ``diagnose`` and the cross-validation.

Every kind of the registry declares, in its own module, what the rest of the package needs
to screen, fit, bound, nest, limit, discover and cross-validate it (see
:class:`platform_sim.effects.EffectKind`); this module holds what those declarations are
made of, so that :mod:`platform_sim.diagnose` and :mod:`platform_sim.effect_crossval`
ask the kind and never test its name:

- :class:`ParamInfo`: one parameter, with its unit, bounds, scale and neutral value.
- :func:`fit_bounds` and :class:`FitContext`: the interval a fit keeps a parameter in, and
  what a kind's narrowing of it may depend on (the timestep, the measured angles).
- :class:`Codec`: a parameter vector in the optimizer's scaled coordinates and back.
- :func:`default_grid`: the screening grid of a kind that declares none of its own.
- :class:`Nesting`: the effect that is a kind's special case.
- :class:`State` and :func:`gravity_signature`: the samples a discovery signature (the
  basis of the generalized forces an effect can produce) is evaluated on.
- :class:`Crossval` and the tolerance classes: the kind's case for
  ``platform-sim effects --check``.

The effects layer owns these; it imports neither diagnose nor the cross-validation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping, NamedTuple, Sequence

import numpy as np

from .. import analytic, kinematics
from ..errors import InputError
from ..params import Params

# ---------------------------------------------------------------------------------------
# parameters


@dataclass(frozen=True)
class ParamInfo:
    """One parameter of an effect kind.

    Attributes:
        name: as written in spec strings.
        unit: SI unit.
        lower, upper: physical bounds (inclusive unless ``open_lower``).
        scale: a typical magnitude of the effect [unit] (its departure from ``neutral``),
            for initial guesses, step sizes and random draws.
        open_lower: the lower bound itself is excluded (e.g. tau > 0).
        neutral: the value at which the effect does nothing (e.g. gain 1, level 0; for
            ``end_stop`` the bound, where the stop is out of reach).
        doc: what it is, in a few words.
        plausible: (low, high), inclusive [unit]: the values this rig can physically
            show (paper Table 1 sizes and masses, docs/conventions.md §2), narrower than
            the bounds, which only keep the models valid. ``diagnose`` does not report a
            fitted value outside it as found. None: not set (every registered parameter
            sets it; tests/test_effects.py checks).
        magnitude: the effect vanishes when this parameter is at ``neutral`` (a level, a
            mass, a gain); False for one that only places or shapes it (a payload's x and
            y, a spring's rest, a Stribeck speed): ``diagnose`` asks an effect's
            magnitudes, not its placements, to differ from neutral.
    """

    name: str
    unit: str
    lower: float
    upper: float
    scale: float
    open_lower: bool = False
    neutral: float = 0.0
    doc: str = ""
    plausible: tuple[float, float] | None = None
    magnitude: bool = True

    def check(self, value: float, kind: str) -> float:
        """Returns ``value`` as a float, or raises InputError if it is out of bounds."""
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(f"effect {kind}: {self.name} must be a finite number, got {value!r}")
        low_ok = value > self.lower if self.open_lower else value >= self.lower
        if not (low_ok and value <= self.upper):
            op = ">" if self.open_lower else ">="
            unit = f" {self.unit}" if self.unit not in ("", "-") else ""
            raise InputError(
                f"effect {kind}: {self.name} = {value:g}{unit} is not physical "
                f"(need {op} {self.lower:g} and <= {self.upper:g})"
            )
        return float(value)


# ---------------------------------------------------------------------------------------
# fit bounds


class Bounds(NamedTuple):
    """The interval a fit keeps one parameter in [the parameter's unit]."""

    lo: float
    hi: float


def fit_bounds(pi: ParamInfo) -> Bounds:
    """Finite optimizer bounds from the registry's physical bounds (± 1000 scales of
    neutral where a bound is infinite; an open lower bound moved inside by 1e-6 scale)."""
    big = 1e3 * pi.scale
    lo = max(pi.lower, pi.neutral - big) if math.isfinite(pi.lower) else pi.neutral - big
    hi = min(pi.upper, pi.neutral + big) if math.isfinite(pi.upper) else pi.neutral + big
    if pi.open_lower:
        lo = lo + 1e-6 * pi.scale
    return Bounds(lo, hi)


@dataclass(frozen=True)
class FitContext:
    """What a kind's fit bounds and screening grid may depend on.

    Attributes:
        dt: the fit's timestep [s].
        thetas: each run's measured θ [rad], shape (n_k,) each.
    """

    dt: float
    thetas: Sequence[np.ndarray]

    @property
    def theta0_range(self) -> tuple[float, float]:
        """(lowest, highest) first sample of the runs [rad]."""
        return min(float(th[0]) for th in self.thetas), max(float(th[0]) for th in self.thetas)

    @property
    def theta_range(self) -> tuple[float, float]:
        """(lowest, highest) sample of all runs [rad]."""
        return min(float(np.min(th)) for th in self.thetas), max(float(np.max(th)) for th in self.thetas)


# ---------------------------------------------------------------------------------------
# the optimizer's coordinates


class Codec:
    """Maps one effect's values to the optimizer's scaled coordinates and back.

    z = value / scale, with the registry's ``ParamInfo.scale``, so that every coordinate
    is of order one where the effect is of its typical size. Values are clipped into the
    fit bounds both ways. A kind whose fit crawls in these coordinates (a valley along a
    product of its parameters) declares a subclass.

    Args:
        params: the kind's parameters at the candidate's joint.
        bounds: the fit bounds of each (:meth:`EffectKind.fit_bounds`).
        label: the candidate's name, for the coordinates' labels.
    """

    def __init__(self, params: Sequence[ParamInfo], bounds: Sequence[Bounds], label: str):
        self.params = tuple(params)
        self.names = [pi.name for pi in params]
        self.scales = np.array([pi.scale for pi in params], dtype=float)
        self.bounds = list(bounds)
        self.labels = [f"{label}.{n}" for n in self.names]

    @property
    def size(self) -> int:
        return len(self.names)

    def z_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds in scaled coordinates, each of shape (size,)."""
        lo = np.array([b.lo for b in self.bounds]) / self.scales
        hi = np.array([b.hi for b in self.bounds]) / self.scales
        return lo, hi

    def clip(self, values: Mapping[str, float]) -> dict[str, float]:
        return {n: float(min(max(values[n], b.lo), b.hi)) for n, b in zip(self.names, self.bounds)}

    def encode(self, values: Mapping[str, float]) -> np.ndarray:
        """Values [registry units] → z, shape (size,)."""
        v = self.clip(values)
        return np.array([v[n] for n in self.names]) / self.scales

    def decode(self, z: np.ndarray) -> dict[str, float]:
        """z, shape (size,) → values [registry units]."""
        return self.clip({n: float(x) * s for n, x, s in zip(self.names, z, self.scales)})


# ---------------------------------------------------------------------------------------
# screening grids

SCREEN_STEPS = (0.1, 0.3, 1.0, 3.0, 10.0)
"""Magnitudes tried for a one-parameter effect, in units of its ``ParamInfo.scale``
(both signs where the bounds allow)."""


def steps_from_neutral(pi: ParamInfo, b: Bounds, steps: Sequence[float]) -> list[float]:
    """neutral ± each step · scale that lies within b, in that order, without repeats."""
    out = []
    for st in steps:
        for sign in (1.0, -1.0):
            v = pi.neutral + sign * st * pi.scale
            if b.lo <= v <= b.hi and v not in out:
                out.append(v)
    return out


def default_grid(params: Sequence[ParamInfo], bounds: Sequence[Bounds], ctx: FitContext) -> list[dict[str, float]]:
    """The screening grid of a kind that declares none: one parameter, neutral ±
    ``SCREEN_STEPS`` · scale within the fit bounds; several, neutral and ± scale for each
    (parameters bounded at their neutral value, like a mass, get 0.3, 1, 3 · scale), all
    combinations."""
    if len(params) == 1:
        return [{params[0].name: v} for v in steps_from_neutral(params[0], bounds[0], SCREEN_STEPS)]
    axes = []
    for pi, b in zip(params, bounds):
        if b.lo >= pi.neutral - 1e-12 * pi.scale:  # one-sided (a mass): never at neutral
            axes.append(steps_from_neutral(pi, b, (0.3, 1.0, 3.0)))
        else:
            axes.append([pi.neutral] + steps_from_neutral(pi, b, (1.0,)))
    grid: list[dict] = [{}]
    for pi, vals in zip(params, axes):
        grid = [{**g, pi.name: v} for g in grid for v in vals]
    return grid


# ---------------------------------------------------------------------------------------
# nesting


@dataclass(frozen=True)
class Nesting:
    """The effect at the same joint that is a kind's special case.

    Attributes:
        inner: its name (``coulomb_friction`` for ``stribeck_friction``).
        values: the inner effect's values → the values of this kind's parameters that
            make it the inner effect; the others are free (any value gives the same
            model).
    """

    inner: str
    values: Callable[[Mapping[str, float]], dict[str, float]]


# ---------------------------------------------------------------------------------------
# discovery signatures


class State(NamedTuple):
    """Samples of the platform's state on which a kind's discovery signature is evaluated
    (arrays of one shape).

    Attributes:
        params: the mechanism.  theta: θ [rad].  dtheta: θ̇ [rad/s].  force: the
        commanded F [N].  sign: the sign of θ̇ as the caller takes it (discovery smooths
        it, an exact law is np.sign).  kin: the loop closure at θ.
    """

    params: Params
    theta: np.ndarray
    dtheta: np.ndarray
    force: np.ndarray
    sign: np.ndarray
    kin: kinematics.Kinematics


def state(params: Params, theta, dtheta, force, sign) -> State:
    """The :class:`State` at these samples (the loop closure evaluated once)."""
    theta = np.asarray(theta, dtype=float)
    return State(params, theta, np.asarray(dtheta, dtype=float), np.asarray(force, dtype=float),
                 np.asarray(sign, dtype=float), kinematics.evaluate(theta, params))


def gravity_signature(s: State, **model) -> np.ndarray:
    """−∂U/∂θ of the analytic model with ``model``'s fields minus that of the bare model:
    the extra gravity torque [N m], shape θ's."""
    p = s.params
    return -(analytic.terms(s.theta, analytic.Model(params=p, **model)).dU
             - analytic.terms(s.theta, analytic.Model(params=p)).dU)


# ---------------------------------------------------------------------------------------
# cross-validation


class ToleranceClass(NamedTuple):
    """How closely MuJoCo must agree with the analytic model on a class of effects.

    Attributes:
        key: its name in ``effect_crossval.summary``.  label: how the check names it.
        tol_deg: the agreement required, max |θ_MuJoCo − θ_analytic| [°].
    """

    key: str
    label: str
    tol_deg: float


SMOOTH = ToleranceClass("smooth", "smooth effects", 1e-4)
"""Smooth laws: the baseline agreement of ``validate``."""
DRY_FRICTION = ToleranceClass("dry_friction", "dry friction", 1e-2)
"""Laws that stick and slip. The analytic side is exact (stick/slip found as events); what
is left is MuJoCo's fixed-step RK4 across the kinks of the law, which shrinks in
proportion to the timestep: discretization, not a different law."""
END_STOP = ToleranceClass("end_stop", "end stop", 1e-2)
"""Stop contact (found as events on the analytic side); MuJoCo's fixed step resolves the
impacts, which shrinks faster than the timestep."""
TOLERANCE_CLASSES = (SMOOTH, DRY_FRICTION, END_STOP)


@dataclass(frozen=True)
class Crossval:
    """A kind's case for ``platform-sim effects --check``: one realistic magnitude per
    joint, run on every standard experiment in both models (sensor effects compared on
    the measurement).

    Attributes:
        values: joint (None for a kind without one) → parameter values; every joint the
            kind applies to has one.
        tolerance: its :class:`ToleranceClass`.
        t_end: the standard runs end here [s] for this kind (None: at |θ| = 25°), for an
            effect that can hold the platform short of 25°.
    """

    values: Mapping[str | None, Mapping[str, float]]
    tolerance: ToleranceClass
    t_end: float | None = None
