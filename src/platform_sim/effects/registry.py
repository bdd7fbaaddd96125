"""The registry: what an effect kind is (:class:`EffectKind`), an effect with its values
(:class:`Effect`), the spec parser and the sensor chain.

Spec strings: ``name[@where]:param=value,...`` (see :func:`parse_effect`). The kinds
themselves are defined one family per module of this package and registered by its
``__init__``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Callable, Mapping

import mujoco
import numpy as np

from .. import analytic
from ..errors import InputError
from ..params import Params
from ..specs import parse_values
from .declare import Bounds, Codec, Crossval, FitContext, Nesting, ParamInfo, default_grid, fit_bounds


@dataclass(frozen=True, kw_only=True)
class EffectKind:
    """A registry entry: everything the package knows of one kind of effect.

    What it is:

    Attributes:
        name: the vocabulary word of docs/conventions.md §7.
        doc: one line of what it means.
        section: the section of the conventions that defines it ("7", "7b", ...).
        params: its parameters (at the rotary joints, for effects with a joint).
        joints: the joints it can sit at; () for effects that have no joint.
        joint_params: parameters that differ at a joint (units of a force at
            ``shaft_slide``), keyed by joint.
        validate: ``(values) -> None``, raises InputError for values that are each in
            bounds but not together (e.g. lower >= upper).

    How it enters the models:

    Attributes:
        spec_fn: ``(spec, params, where, values) -> None``, edits the MjSpec.
        analytic_fn: ``(model, where, values) -> analytic.Model``.
        measure_fn: ``(theta, where, values, t) -> theta``, for sensor effects.
        measure_last: a sensor effect applied after all others, whatever the order
            given (an offset of the reading: ``sensor_bias``).
        delay: ``(values) -> delay [s]`` for a sensor effect that only delays the
            reading (:func:`sensor_affine` keeps it apart from the affine part).
        once: a model holds at most one (both models refuse a second); ``diagnose``
            then never adds a second.
        start_problem: ``(values, theta0) -> why or None``: why no run can start at
            θ0 [rad] with these values (a stop that holds the platform at t = 0).

    What ``diagnose`` needs to screen, fit and discover it (:mod:`.declare`):

    Attributes:
        codec: its optimizer coordinates, a :class:`~.declare.Codec` class (default:
            value / scale).
        grid: ``(params, bounds, ctx) -> [values, ...]``, the screening grid from which
            its fits start (None: :func:`~.declare.default_grid`); the grid may be empty.
        narrow: ``(params, bounds, ctx) -> bounds``: the fit bounds narrowed where the
            data or the timestep require (None: the registry's bounds,
            :func:`~.declare.fit_bounds`).
        min_steps: (parameter, n): the fit keeps that parameter ≥ n timesteps (a time
            constant the fixed-step integrator must resolve); a fit pressed against it
            is refitted on a finer step.
        nests: the effect at the same joint that is its special case
            (:class:`~.declare.Nesting`), fitted first; where that one does not help,
            this one is not fitted.
        signature: ``(state, where) -> basis``, shape (n, m): the generalized forces
            about θ [N m] the effect can produce along the samples of a
            :class:`~.declare.State`, which a discovered term is compared with; None for
            an effect whose force is no function of (θ, θ̇, F) (a filter state, a
            stop's contact, a law shaped by a speed) or that acts on the measurement.

    How it is cross-validated:

    Attributes:
        crossval: its case for ``platform-sim effects --check``
            (:class:`~.declare.Crossval`).
    """

    name: str
    doc: str
    section: str
    params: tuple[ParamInfo, ...]
    joints: tuple[str, ...]
    joint_params: Mapping[str, tuple[ParamInfo, ...]] = field(default_factory=dict)
    validate: Callable | None = None
    spec_fn: Callable
    analytic_fn: Callable
    measure_fn: Callable | None = None
    measure_last: bool = False
    delay: Callable | None = None
    once: bool = False
    start_problem: Callable | None = None
    codec: type[Codec] = Codec
    grid: Callable | None = None
    narrow: Callable | None = None
    min_steps: tuple[str, float] | None = None
    nests: Nesting | None = None
    signature: Callable | None
    crossval: Crossval

    @property
    def is_sensor(self) -> bool:
        """It changes the measurement, not the mechanism."""
        return self.measure_fn is not None

    def params_at(self, where: str | None = None) -> tuple[ParamInfo, ...]:
        """The parameters at joint ``where`` (their units and bounds may depend on it)."""
        return self.joint_params.get(where, self.params)

    def param(self, name: str, where: str | None = None) -> ParamInfo:
        for p in self.params_at(where):
            if p.name == name:
                return p
        raise InputError(
            f"effect {self.name} has no parameter {name!r} (it has: {', '.join(p.name for p in self.params)})"
        )

    def neutral(self, where: str | None = None) -> dict[str, float]:
        """The values at which the effect does nothing."""
        return {p.name: p.neutral for p in self.params_at(where)}

    def places(self) -> tuple[str | None, ...]:
        """Where it can sit: its joints, or (None,) for an effect without one."""
        return self.joints or (None,)

    def fit_bounds(self, where: str | None, ctx: FitContext) -> list[Bounds]:
        """The interval a fit keeps each parameter at ``where`` in: the registry's bounds
        (:func:`~.declare.fit_bounds`), ``min_steps`` timesteps at least, narrowed by
        ``narrow``."""
        params = self.params_at(where)
        out = [fit_bounds(pi) for pi in params]
        if self.min_steps is not None:
            name, n = self.min_steps
            out = [Bounds(max(b.lo, n * ctx.dt), b.hi) if pi.name == name else b for pi, b in zip(params, out)]
        return out if self.narrow is None else self.narrow(params, out, ctx)

    def screen_grid(self, where: str | None, bounds: list[Bounds], ctx: FitContext) -> list[dict[str, float]]:
        """The values a fit at ``where`` may start from, within ``bounds`` (its
        :meth:`fit_bounds`)."""
        return (self.grid or default_grid)(self.params_at(where), bounds, ctx)

    def at_step_bound(self, values: Mapping[str, float], dt: float) -> bool:
        """``values`` sit on the ``min_steps`` bound of timestep dt [s]."""
        return self.min_steps is not None and values[self.min_steps[0]] <= self.min_steps[1] * dt * (1 + 1e-6)


@dataclass(frozen=True)
class Effect:
    """An effect with its values, e.g. ``payload:mass=0.015,x=0.012,y=0.005``.

    Attributes:
        name: registry key.  where: joint name, or None.  values: parameter → value.
    """

    name: str
    where: str | None
    values: Mapping[str, float]

    @property
    def kind(self) -> EffectKind:
        return REGISTRY[self.name]

    @property
    def param_infos(self) -> tuple[ParamInfo, ...]:
        """The parameters' units and bounds at this effect's joint."""
        return self.kind.params_at(self.where)

    def modify_spec(self, spec: mujoco.MjSpec, params: Params) -> None:
        """Edits the MuJoCo spec in place."""
        self.kind.spec_fn(spec, params, self.where, dict(self.values))

    def modify_analytic(self, model: analytic.Model) -> analytic.Model:
        """Returns the analytic model with this effect added."""
        return self.kind.analytic_fn(model, self.where, dict(self.values))

    def measure(self, theta: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
        """The measured θ given the true θ [rad]: :func:`measure` with this effect alone."""
        return measure(theta, (self,), t)

    def __str__(self) -> str:
        where = f"@{self.where}" if self.where else ""
        vals = ",".join(f"{k}={v:.6g}" for k, v in self.values.items())
        return f"{self.name}{where}:{vals}"


REGISTRY: dict[str, EffectKind] = {}


def register(kind: EffectKind) -> EffectKind:
    """Adds ``kind`` to the registry (tests/test_registry.py checks what it declares).

    Raises:
        ValueError: its cross-validation case does not cover exactly its joints.
    """
    if set(kind.crossval.values) != set(kind.places()):
        raise ValueError(f"effect kind {kind.name}: its crossval case has values for "
                         f"{sorted(map(str, kind.crossval.values))}, it needs them for each of {list(kind.places())}")
    REGISTRY[kind.name] = kind
    return kind


def make_effect(name: str, where: str | None = None, **values: float) -> Effect:
    """Builds a checked effect. Missing parameters are an error.

    Raises:
        InputError: unknown name, joint or parameter, a missing parameter, or a value out
            of its bounds.
    """
    if name not in REGISTRY:
        raise InputError(f"unknown effect {name!r} (known: {', '.join(REGISTRY)})")
    kind = REGISTRY[name]
    _check_joint(kind, where)
    checked = {}
    for key, value in values.items():
        checked[key] = kind.param(key, where).check(value, name)
    missing = [p.name for p in kind.params_at(where) if p.name not in checked]
    if missing:
        raise InputError(f"effect {name}: missing parameter(s) {', '.join(missing)}")
    if kind.validate is not None:
        kind.validate(checked)
    return Effect(name, where, {p.name: checked[p.name] for p in kind.params_at(where)})


_SPEC_RE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:@\s*([^:\s]*)\s*)?(?::(.*))?$")


def _check_joint(kind: EffectKind, where: str | None) -> None:
    if kind.joints:
        if where is None:
            raise InputError(
                f"effect {kind.name} needs a joint: {kind.name}@JOINT with JOINT one of {', '.join(kind.joints)}"
            )
        if where not in kind.joints:
            raise InputError(f"effect {kind.name}: unknown joint {where!r} (one of {', '.join(kind.joints)})")
    elif where is not None:
        raise InputError(f"effect {kind.name} takes no joint, got @{where}")


def parse_effect(text: str) -> Effect:
    """Parses ``name[@where]:param=value,...`` (docs/conventions.md §7) into a checked Effect.

    The checks come in this order: syntax, name, joint, parameter names, values present
    and numeric, values physical, all parameters given.

    Raises:
        InputError: one line naming the spec and what is wrong with it: syntax, unknown
            name, joint or parameter, a missing, repeated or non-numeric value, or a
            value that is not physical.
    """
    try:
        if not isinstance(text, str) or not text.strip():
            raise InputError("empty effect spec (expected name[@where]:param=value,...)")
        m = _SPEC_RE.match(text)
        if m is None:
            raise InputError("expected name[@where]:param=value,...")
        name, where, body = m.group(1), m.group(2), m.group(3)
        if where == "":
            raise InputError("empty joint after '@'")
        if name not in REGISTRY:
            raise InputError(f"unknown effect {name!r} (known: {', '.join(REGISTRY)})")
        kind = REGISTRY[name]
        _check_joint(kind, where)
        values = parse_values(body or "", [p.name for p in kind.params_at(where)], noun="parameter")
        return make_effect(name, where, **values)
    except InputError as exc:
        raise InputError(f"bad effect {text!r}: {exc}") from None


def candidates() -> list[tuple[str, str | None]]:
    """Every (name, where) of the catalogue: each effect at each joint it applies to."""
    return [(k.name, w) for k in REGISTRY.values() for w in (k.joints or (None,))]


def param_infos(name: str, where: str | None = None) -> tuple[ParamInfo, ...]:
    """The parameters of effect ``name`` at ``where``, with units, bounds and scales."""
    if name not in REGISTRY:
        raise InputError(f"unknown effect {name!r} (known: {', '.join(REGISTRY)})")
    return REGISTRY[name].params_at(where)


def sensor_affine(effects) -> tuple[float, float, float]:
    """(a, b, delay [s]): the sensor chain of ``effects`` (:func:`measure`) reads the true θ
    as a · θ(t − delay) + b (the first sample held until the delay has passed), so that
    (measured − b) / a undoes it at any sample."""
    static = [e for e in effects if e.kind.is_sensor and e.kind.delay is None]
    b = float(measure(np.zeros(1), static)[0])
    a = float(measure(np.ones(1), static)[0]) - b
    delay = sum(float(e.kind.delay(e.values)) for e in effects if e.kind.delay is not None)
    return a, b, delay


def on_analytic(model: analytic.Model, effects) -> analytic.Model:
    """The analytic model with ``effects`` applied in order (a sensor effect leaves it as
    it is): the one place the analytic model takes effects, as :func:`platform_sim.mjcf.load_spec`
    is for the MJCF."""
    for effect in effects:
        model = effect.modify_analytic(model)
    return model


def measure(theta: np.ndarray, effects, t: np.ndarray | None = None) -> np.ndarray:
    """The sensor-effect chain: the measured θ [rad] given the true θ [rad], after every
    sensor effect in ``effects``, in order but those that declare ``measure_last``
    (``sensor_bias``) last, so that a scale acts on the true θ (§7b); the others change
    the mechanism and are skipped. The one definition of
    the chain: the sensor model (:class:`platform_sim.sensor.Sensor`) and ``diagnose`` call it.

    Args:
        theta: true θ [rad], any shape; samples along the last axis.
        effects: catalogue effects, any kind.
        t: the sample times [s], shape (θ's last axis,); only ``sensor_delay`` needs them.

    Returns:
        The measured θ [rad], θ's shape (θ itself, as a float array, if no sensor effect).
    """
    out = np.asarray(theta, dtype=float)
    for effect in sorted((e for e in effects if e.kind.is_sensor), key=lambda e: e.kind.measure_last):
        out = effect.kind.measure_fn(out, effect.where, dict(effect.values), t)
    return out
