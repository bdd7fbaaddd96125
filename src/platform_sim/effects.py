"""The effect catalogue of docs/conventions.md §7, as a registry.

An effect is a small frozen object: its kind (name, allowed joints, parameters with
units and bounds) and its values. It changes the MuJoCo model through ``MjSpec``
(:meth:`Effect.modify_spec`), the analytic model (:meth:`Effect.modify_analytic`) and,
for sensor effects, the measurement (:func:`measure`). The same object drives both
models, so each effect can be checked in one model against the other.

Spec strings: ``name[@where]:param=value,...`` (see :func:`parse_effect`).

How each effect is built (MuJoCo | analytic model):

- ``coulomb_friction@J:level`` — ``frictionloss`` on joint J (on the ``shaft_pin``
  tendon for the pin), with ``solreffriction`` = (2 timestep, 1), the stiffest MuJoCo
  allows, and impedance 0.9999, so that the stuck phase creeps by only ~1e-8 rad/s
  | exact stick/slip dry friction (``analytic.Model.coulomb``).
- ``viscous_friction@J:coef`` — ``damping`` of the joint or tendon += coef
  | c_eff += coef (∂rate/∂θ̇)² (``Model.viscous``).
- ``payload:mass,x,y`` — a body with a point mass on the platform | ``Model.payloads``.
- ``actuator_gain:gain`` — ``gainprm[0]`` *= gain | ``Model.actuator_gain``.
- ``actuator_offset:force`` — affine ``biasprm[0]`` += force | ``Model.actuator_offset``.
- ``actuator_lag:tau`` — ``dyntype`` filter with ``dynprm[0]`` = tau; the filter state
  starts at 0 | the filter state as a third state (``Model.actuator_tau``). The offset
  does not pass through the filter: applied force = gain · u + offset.
- ``sensor_bias:offset`` — no change to either model; :func:`measure` adds it.
- ``base_tilt:angle`` — gravity = −g (sin β, 0, cos β) (paper (x, y) = MuJoCo (x, z))
  | ``Model.base_tilt``.
- ``end_stop@column_pivot:lower,upper`` — joint range with limits, ``solreflimit`` =
  (END_STOP_TIMECONST, 1), ``solimplimit`` END_STOP_SOLIMP | the same soft-limit law in θ
  (``analytic.EndStop``).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from typing import Callable, Mapping

import mujoco
import numpy as np

from . import analytic
from .errors import InputError
from .specs import parse_values
from .kinematics import JOINTS  # noqa: F401  (the joints an effect can sit at)
from .params import Params

FRICTION_IMPEDANCE = 0.9999
"""solimpfriction (dmin = dmax) of ``coulomb_friction``: near-hard, so sticking is sticking."""
END_STOP_TIMECONST = 1e-3
"""solreflimit time constant of ``end_stop`` [s] (10 steps of 0.1 ms; damping ratio 1):
stiff (MuJoCo's default is 20 ms), yet resolved by RK4 at 0.1 ms. At 0.5 ms the impacts
of the standard runs agree with the analytic stop to only ~7e-3°, at 1 ms to ~1.5e-3°."""
END_STOP_SOLIMP = (1e-4, 0.9999, 2e-3, 0.5, 2.0)
"""solimplimit of ``end_stop``: the impedance rises from ~0 at contact to 0.9999 at 2 mrad
(0.11°) of penetration. A constant impedance switches the stop force on at once, and
MuJoCo's fixed-step RK4 then resolves contact only to first order in the timestep
(~0.03° error after one bounce at 0.1 ms); with the ramp the force rises smoothly and
the impact is resolved to ~1e-4°. The standard runs overshoot their stop by up to ~0.24°."""
PAYLOAD_INERTIA = 1e-12
"""The payload body's inertia [kg m²]: MuJoCo needs one > 0; ~1e-7 of J_p22."""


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


@dataclass(frozen=True)
class EffectKind:
    """A registry entry.

    Attributes:
        name: the vocabulary word of docs/conventions.md §7.
        doc: one line of what it means.
        params: its parameters (at the rotary joints, for effects with a joint).
        joints: the joints it can sit at; () for effects that have no joint.
        spec_fn: ``(spec, params, where, values) -> None``, edits the MjSpec.
        analytic_fn: ``(model, where, values) -> analytic.Model``.
        measure_fn: ``(theta, where, values, t) -> theta``, for sensor effects.
        joint_params: parameters that differ at a joint (units of a force at
            ``shaft_slide``), keyed by joint.
        validate: ``(values) -> None``, raises InputError for values that are each in
            bounds but not together (e.g. lower >= upper).
    """

    name: str
    doc: str
    params: tuple[ParamInfo, ...]
    joints: tuple[str, ...]
    spec_fn: Callable
    analytic_fn: Callable
    measure_fn: Callable | None = None
    joint_params: Mapping[str, tuple[ParamInfo, ...]] = field(default_factory=dict)
    validate: Callable | None = None

    @property
    def n_params(self) -> int:
        return len(self.params)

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


def _timestep(spec: mujoco.MjSpec) -> float:
    return float(spec.option.timestep)


def _element(spec: mujoco.MjSpec, where: str):
    """The MjSpec element at a joint: the shaft_pin is a fixed tendon (the loop closure)."""
    return spec.tendon(where) if where == "shaft_pin" else spec.joint(where)


# ---------------------------------------------------------------------------------------
# coulomb_friction, viscous_friction: at a joint


def _coulomb_spec(spec, params, where, v) -> None:
    el = _element(spec, where)
    el.frictionloss = float(el.frictionloss) + v["level"]
    # The stiffest reference MuJoCo accepts (refsafe: 2 timesteps), near-hard impedance:
    # the stuck phase then creeps at (1 − d)/d · w0 a / (b A) ~ 1e-8 rad/s, i.e. Coulomb.
    el.solref_friction = [2 * _timestep(spec), 1.0]
    el.solimp_friction = [FRICTION_IMPEDANCE, FRICTION_IMPEDANCE, 0.001, 0.5, 2.0]


def _coulomb_analytic(model, where, v):
    return dataclasses.replace(model, coulomb=(*model.coulomb, (where, v["level"])))


def _viscous_spec(spec, params, where, v) -> None:
    el = _element(spec, where)
    damping = np.array(el.damping, dtype=float)
    damping[0] += v["coef"]
    el.damping = damping


def _viscous_analytic(model, where, v):
    return dataclasses.replace(model, viscous=(*model.viscous, (where, v["coef"])))


register(
    EffectKind(
        name="coulomb_friction",
        doc="dry friction of that magnitude, opposing the rate across the joint",
        # Plausible: up to 5e-3 N m, about the 0.2 N command's torque at the platform
        # (0.2 N x S' = 3.8e-3 to 7.0e-3 N m over ±13°) and twice the largest gravity torque
        # (2.6e-3 N m at −13°): a bearing that holds more holds the standard runs still.
        params=(ParamInfo("level", "N m", 0.0, 0.02, 2e-4, doc="friction torque", plausible=(0.0, 5e-3)),),
        joints=JOINTS,
        spec_fn=_coulomb_spec,
        analytic_fn=_coulomb_analytic,
        # At the slide the level is a force; 0.01 N there is ~3e-4 N m at the platform.
        # Plausible: up to 0.15 N, three quarters of the 0.2 N command (~4e-3 N m at θ).
        joint_params={"shaft_slide": (ParamInfo("level", "N", 0.0, 0.5, 0.01, doc="friction force",
                                                plausible=(0.0, 0.15)),)},
    )
)

register(
    EffectKind(
        name="viscous_friction",
        doc="viscous friction added to the nominal value",
        # Plausible: up to 1e-3 N m s/rad, 11 x Table 1's c1 (8.7e-5): at the runs' ~3 rad/s
        # it makes 3e-3 N m, as much as the gravity torque.
        params=(ParamInfo("coef", "N m s/rad", 0.0, 0.01, 1e-4, doc="added viscous coefficient",
                          plausible=(0.0, 1e-3)),),
        joints=JOINTS,
        spec_fn=_viscous_spec,
        analytic_fn=_viscous_analytic,
        # S' ~ 0.03 m/rad: 0.1 N s/m at the slide is ~1e-4 N m s/rad at the platform.
        # Plausible: up to 1 N s/m, ~8e-4 N m s/rad at the platform (the rotary limit).
        joint_params={"shaft_slide": (ParamInfo("coef", "N s/m", 0.0, 10.0, 0.1, doc="added viscous coefficient",
                                                plausible=(0.0, 1.0)),)},
    )
)


# ---------------------------------------------------------------------------------------
# payload: a point mass on the platform


def _payload_spec(spec: mujoco.MjSpec, params: Params, where, v) -> None:
    n = sum(1 for b in spec.bodies if b.name.startswith("payload"))
    body = spec.body("platform").add_body(name=f"payload_{n}", pos=[v["x"], 0.0, v["y"]])
    # A point mass: MuJoCo needs a positive inertia, 1e-12 kg m² is ~1e-7 of J_p22.
    # (ipos must be set: MjSpec leaves it NaN, "from the geoms", by default.)
    body.mass, body.ipos, body.inertia, body.explicitinertial = v["mass"], [0, 0, 0], [PAYLOAD_INERTIA] * 3, True
    body.add_geom(
        name=f"payload_{n}_visual", type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[0.004 + 0.1 * v["mass"] ** (1 / 3) * 0.05, 0, 0], rgba=[0.2, 0.7, 0.3, 1],
        contype=0, conaffinity=0, density=0,
    )


def _payload_analytic(model: analytic.Model, where, v) -> analytic.Model:
    pl = analytic.Payload(v["mass"], v["x"], v["y"])
    return dataclasses.replace(model, payloads=(*model.payloads, pl))


register(
    EffectKind(
        name="payload",
        doc="point mass fixed to the platform at (x, y) in the platform frame",
        params=(
            # Plausible: up to 0.15 kg, 1.6 x the platform's 92 g (a small camera); and on the
            # platform: Table 1's J_p22 and m_p make it a plate √(12 J/m) = 84 mm long, so
            # |x| ≤ 50 mm (its half-length and a margin), |y| ≤ 50 mm (a sensor on top).
            ParamInfo("mass", "kg", 0.0, 1.0, 0.02, doc="mass", plausible=(0.0, 0.15)),
            ParamInfo("x", "m", -0.1, 0.1, 0.01, doc="position along the platform (towards B)",
                      plausible=(-0.05, 0.05), magnitude=False),
            ParamInfo("y", "m", -0.1, 0.1, 0.01, doc="height above the platform's axis",
                      plausible=(-0.05, 0.05), magnitude=False),
        ),
        joints=(),
        spec_fn=_payload_spec,
        analytic_fn=_payload_analytic,
    )
)


# ---------------------------------------------------------------------------------------
# actuator_gain, actuator_offset, actuator_lag: the motor


def _gain_spec(spec, params, where, v) -> None:
    act = spec.actuator("motor")
    gain = np.array(act.gainprm, dtype=float)
    gain[0] *= v["gain"]
    act.gainprm = gain


def _gain_analytic(model, where, v):
    return dataclasses.replace(model, actuator_gain=model.actuator_gain * v["gain"])


def _offset_spec(spec, params, where, v) -> None:
    act = spec.actuator("motor")
    # Affine bias b0 + b1 length + b2 velocity; only the constant is used.
    act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    bias = np.array(act.biasprm, dtype=float)
    bias[0] += v["force"]
    act.biasprm = bias


def _offset_analytic(model, where, v):
    return dataclasses.replace(model, actuator_offset=model.actuator_offset + v["force"])


def _lag_spec(spec, params, where, v) -> None:
    act = spec.actuator("motor")
    if act.dyntype != mujoco.mjtDyn.mjDYN_NONE:
        raise InputError("effect actuator_lag given twice (one first-order lag only)")
    # act' = (ctrl − act)/tau, force = gain · act + bias; MjData starts act at 0.
    act.dyntype = mujoco.mjtDyn.mjDYN_FILTER
    dyn = np.array(act.dynprm, dtype=float)
    dyn[0] = v["tau"]
    act.dynprm = dyn


def _lag_analytic(model, where, v):
    if model.has_lag:
        raise InputError("effect actuator_lag given twice (one first-order lag only)")
    return dataclasses.replace(model, actuator_tau=v["tau"])


register(
    EffectKind(
        name="actuator_gain",
        doc="applied force = gain · F",
        # Plausible: a force constant within ±50 % of its datasheet value; beyond that the
        # drive is mis-scaled or mis-wired, another fault.
        params=(ParamInfo("gain", "-", 0.0, 5.0, 0.1, neutral=1.0, doc="force gain", plausible=(0.5, 1.5)),),
        joints=(),
        spec_fn=_gain_spec,
        analytic_fn=_gain_analytic,
    )
)

register(
    EffectKind(
        name="actuator_offset",
        doc="applied force = F + force",
        # Plausible: up to half the 0.2 N command (an amplifier offset or a cable's pull).
        params=(ParamInfo("force", "N", -1.0, 1.0, 0.01, doc="force offset", plausible=(-0.1, 0.1)),),
        joints=(),
        spec_fn=_offset_spec,
        analytic_fn=_offset_analytic,
    )
)

register(
    EffectKind(
        name="actuator_lag",
        doc="applied force follows F through 1/(tau s + 1), from 0 at t = 0",
        # Plausible: up to 50 ms, a third of a push (a voice coil's L/R is ~1 ms, a
        # drive's current loop faster; 50 ms is a slow, filtered command).
        params=(ParamInfo("tau", "s", 0.0, 0.5, 0.005, open_lower=True, doc="time constant",
                          plausible=(0.0, 0.05)),),
        joints=(),
        spec_fn=_lag_spec,
        analytic_fn=_lag_analytic,
    )
)


# ---------------------------------------------------------------------------------------
# sensor_bias: the measurement only


def _no_spec(spec, params, where, v) -> None:
    return None


def _no_analytic(model, where, v):
    return model


def _bias_measure(theta, where, v, t=None):
    return theta + v["offset"]


register(
    EffectKind(
        name="sensor_bias",
        doc="measured theta = true theta + offset",
        # Plausible: ±0.1 rad (5.7°), an encoder zeroed by eye.
        params=(ParamInfo("offset", "rad", -0.2, 0.2, 0.005, doc="angle offset", plausible=(-0.1, 0.1)),),
        joints=(),
        spec_fn=_no_spec,
        analytic_fn=_no_analytic,
        measure_fn=_bias_measure,
    )
)


# ---------------------------------------------------------------------------------------
# base_tilt: the gravity direction


def _tilt_spec(spec, params, where, v) -> None:
    # Gravity in base axes is R(−β) (0, −g); applied to the current vector so that tilts add.
    gx, gy, gz = (float(x) for x in spec.option.gravity)
    c, s = math.cos(v["angle"]), math.sin(v["angle"])
    spec.option.gravity = [c * gx + s * gz, gy, -s * gx + c * gz]


def _tilt_analytic(model, where, v):
    return dataclasses.replace(model, base_tilt=model.base_tilt + v["angle"])


register(
    EffectKind(
        name="base_tilt",
        doc="the base is rotated counter-clockwise by angle",
        # Plausible: ±0.1 rad (5.7°), a bench or a robot's trunk levelled by eye.
        params=(ParamInfo("angle", "rad", -0.5, 0.5, 0.02, doc="tilt of the base", plausible=(-0.1, 0.1)),),
        joints=(),
        spec_fn=_tilt_spec,
        analytic_fn=_tilt_analytic,
    )
)


# ---------------------------------------------------------------------------------------
# end_stop: hard stops of the platform


def _stop_validate(v) -> None:
    if not v["lower"] < v["upper"]:
        raise InputError(f"effect end_stop: need lower < upper, got lower = {v['lower']:g} >= upper = {v['upper']:g} rad")


def _stop_spec(spec, params, where, v) -> None:
    joint = spec.joint(where)
    if joint.limited == mujoco.mjtLimited.mjLIMITED_TRUE:
        raise InputError("effect end_stop given twice")
    joint.range = [v["lower"], v["upper"]]
    joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    joint.solref_limit = [max(END_STOP_TIMECONST, 2 * _timestep(spec)), 1.0]
    joint.solimp_limit = list(END_STOP_SOLIMP)


def _stop_analytic(model, where, v):
    if model.end_stops:
        raise InputError("effect end_stop given twice")
    stop = analytic.EndStop(v["lower"], v["upper"], END_STOP_TIMECONST, 1.0, *END_STOP_SOLIMP)
    return dataclasses.replace(model, end_stops=(stop,))


register(
    EffectKind(
        name="end_stop",
        doc="hard stops of the platform",
        params=(
            # ±0.45 rad lies beyond the 25° end of the standard runs: out of reach.
            # Plausible: each stop on its own side of level, anywhere out to ±0.45 rad.
            ParamInfo("lower", "rad", -0.45, 0.45, 0.2, neutral=-0.45, doc="lower stop angle",
                      plausible=(-0.45, 0.0)),
            ParamInfo("upper", "rad", -0.45, 0.45, 0.2, neutral=0.45, doc="upper stop angle",
                      plausible=(0.0, 0.45)),
        ),
        joints=("column_pivot",),
        spec_fn=_stop_spec,
        analytic_fn=_stop_analytic,
        validate=_stop_validate,
    )
)


def sensor_affine(effects) -> tuple[float, float, float]:
    """(a, b, delay [s]): the sensor chain of ``effects`` (:func:`measure`) reads the true θ
    as a · θ(t − delay) + b (the first sample held until the delay has passed), so that
    (measured − b) / a undoes it at any sample."""
    static = [e for e in effects if e.kind.is_sensor and e.name != "sensor_delay"]
    b = float(measure(np.zeros(1), static)[0])
    a = float(measure(np.ones(1), static)[0]) - b
    delay = sum(float(e.values["delay"]) for e in effects if e.name == "sensor_delay")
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
    sensor effect in ``effects``, in order but ``sensor_bias`` last (so a scale acts on the
    true θ, §7b); the others change the mechanism and are skipped. The one definition of
    the chain: the sensor model (:class:`platform_sim.sensor.Sensor`) and ``diagnose`` call it.

    Args:
        theta: true θ [rad], any shape; samples along the last axis.
        effects: catalogue effects, any kind.
        t: the sample times [s], shape (θ's last axis,); only ``sensor_delay`` needs them.

    Returns:
        The measured θ [rad], θ's shape (θ itself, as a float array, if no sensor effect).
    """
    out = np.asarray(theta, dtype=float)
    for effect in sorted((e for e in effects if e.kind.is_sensor), key=lambda e: e.name == "sensor_bias"):
        out = effect.kind.measure_fn(out, effect.where, dict(effect.values), t)
    return out
