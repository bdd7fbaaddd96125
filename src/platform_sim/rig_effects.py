"""The effects of docs/conventions.md §7b, registered into :data:`platform_sim.effects.REGISTRY`.

Importing :mod:`platform_sim` imports this module, so the registry holds them wherever
:mod:`platform_sim.effects` is usable (``effects`` itself does not import this module).

How each effect is built (MuJoCo | analytic model); q_j is the joint's absolute value
(θ, α, θ − α, S) and J_j = ∂q̇_j/∂θ̇ its Jacobian (:func:`analytic.joint_rate_jacobians`):

- ``joint_stiffness@J:stiffness,rest`` — the engine's own spring: ``stiffness`` of the
  joint (of the ``shaft_pin`` fixed tendon, whose length is θ − α) += stiffness, with the
  relaxed value ``springref`` (the tendon's ``springlength``). The joints' ``ref`` makes
  qpos absolute, and ``springref`` is a qpos value, so ``rest`` is written as given.
  Springs at one joint add: k₁(q − r₁) + k₂(q − r₂) = (k₁ + k₂)(q − r̄) | the generalized
  force −stiffness (q_j − rest) J_j, a term of ``Model.extra_torque``.
- ``stribeck_friction@J:static,kinetic,speed`` — ``frictionloss`` += kinetic on the joint
  (the pin tendon), hard as ``coulomb_friction``'s, and a custom numeric
  ``stribeck_friction@J_n`` = (static, kinetic, speed); a model carrying one is stepped
  in Python (:mod:`platform_sim.stepping`, the one workaround), its ``frictionloss`` set
  before each step to kinetic + (static − kinetic) exp(−(v/speed)²) at the current rate
  | exact: ``Model.coulomb`` holds ``static`` (stick while |load| ≤ static |J_j|, slide
  off beyond), and :class:`StribeckDecay` in ``Model.extra_torque`` gives back
  (static − kinetic)(1 − exp(−(v/speed)²)) while sliding, so the level is §7b's.
  MuJoCo 4.0.1 has no velocity-dependent dry friction that its RK4 step at 0.1 ms resolves:
  ``frictionloss`` is one level; the velocity-dependent passive elements (damping,
  polynomial damping, the saturated back-EMF of a passive ``dcmotor``) only grow with
  speed or are unbounded; the LuGre friction of a passive ``dcmotor`` (a bristle state
  whose steady level is this law) was measured 0.02° to 15° off the exact law on fall,
  push and pull, erratically with the bristle stiffness (10 to 1000 N m/rad), and
  diverged with a hard ``frictionloss`` beside it; ``mujoco.rollout`` takes no per-step
  callback. Measured with the stepping (tests/test_rig_effects.py): ≤ 4.9e-7° from the
  exact law on the standard runs (4.1e-2° with the kinetic level alone); a platform held
  at −13° by a static level above its gravity load and a kinetic level below it stays
  put in both models (creep ≤ 6e-5°), where the kinetic level alone let it fall 12° to
  14°, and breaks away like the exact law (≤ 6.1e-5°) below it; a stepped step costs
  about 1.6 times a ``mujoco.rollout`` step.
- ``sensor_scale:factor`` — no change to either model; measured θ = factor · θ.
- ``sensor_delay:delay`` — no change to either model; measured θ(t) = θ(t − delay),
  θ(t₀) before t₀ + delay, linearly interpolated between the given samples (exact for a
  delay that is a whole number of sample intervals).

The sensor chain (:func:`effects.measure`) applies ``sensor_bias`` after the other sensor
effects, whatever the order given: measured θ = factor · θ(t − delay) + offset (§7b).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from . import analytic, kinematics, stepping
from . import effects as fx
from .effects import EffectKind, ParamInfo
from .errors import InputError
from .params import PAPER

SECTION_7B = ("stribeck_friction", "joint_stiffness", "sensor_scale", "sensor_delay")
"""The names this module registers."""

_KIN0 = kinematics.evaluate(0.0, PAPER)
REST_NEUTRAL = {
    w: float(f"{q:.6g}")
    for w, q in (("column_pivot", 0.0), ("motor_pivot", float(_KIN0.alpha)), ("shaft_pin", -float(_KIN0.alpha)),
                 ("shaft_slide", float(_KIN0.S)))
}
"""Each joint's absolute value at the level platform (θ = 0, Table 1) to the 6 digits of a
spec string: the neutral ``rest`` (any rest is neutral at zero stiffness)."""


def joint_value(where: str, theta, kin: kinematics.Kinematics):
    """q_j, the absolute value across joint ``where`` [rad, m at shaft_slide] (MuJoCo's
    qpos; the pin tendon's length θ − α)."""
    return {"column_pivot": theta, "motor_pivot": kin.alpha, "shaft_pin": theta - kin.alpha,
            "shaft_slide": kin.S}[where]


def _describe(spec, effect_name: str, where: str | None, text: str) -> None:
    """Records in the MJCF (a custom text element) what represents an effect there."""
    label = f"{effect_name}@{where}" if where else effect_name
    n = sum(1 for t in spec.texts if t.name.startswith(label))
    spec.add_text(name=f"{label}_{n}", data=text)


# ---------------------------------------------------------------------------------------
# stribeck_friction


@dataclass(frozen=True)
class StribeckDecay:
    """What Stribeck friction gives back of the static level while sliding, for
    ``analytic.Model.extra_torque``: +(static − kinetic)(1 − exp(−(v/speed)²)) sgn(θ̇) |J_j|
    [N m] with v = J_j θ̇. With ``Model.coulomb`` holding ``static`` it makes the sliding
    friction −level(v) sgn(v) J_j of §7b; it vanishes at θ̇ = 0 (smoothly: ~θ̇²), so the
    exact stick/slip law of ``coulomb`` (stick while |load| ≤ static |J_j|) is untouched.

    Attributes:
        where: the joint.  drop: static − kinetic [N m, N].  speed: [rad/s, m/s].
    """

    where: str
    drop: float
    speed: float

    def __call__(self, t, theta, dtheta, kin) -> float:
        jac = analytic.joint_rate_jacobians(kin)[self.where]
        v = jac * dtheta
        return self.drop * -np.expm1(-((v / self.speed) ** 2)) * np.sign(dtheta) * np.abs(jac)


def _stribeck_validate(v) -> None:
    if not v["kinetic"] <= v["static"]:
        raise InputError(
            f"effect stribeck_friction: need kinetic <= static, got kinetic = {v['kinetic']:g} > "
            f"static = {v['static']:g}"
        )


def _stribeck_analytic(model, where, v):
    model = dataclasses.replace(model, coulomb=(*model.coulomb, (where, v["static"])))
    if v["static"] > v["kinetic"]:
        decay = StribeckDecay(where, v["static"] - v["kinetic"], v["speed"])
        model = dataclasses.replace(model, extra_torque=(*model.extra_torque, decay))
    return model


def _stribeck_spec(spec, params, where, v) -> None:
    # MuJoCo lacks velocity-dependent dry friction (module doc): frictionloss holds the
    # kinetic level, and a custom numeric (static, kinetic, speed) makes every rollout of
    # the model step in Python, raising the level by the excess at each step's rate
    # (platform_sim.stepping, the one workaround).
    fx.REGISTRY["coulomb_friction"].spec_fn(spec, params, where, {"level": v["kinetic"]})
    spec.add_numeric(name=stepping.numeric_name(where, spec), data=[v["static"], v["kinetic"], v["speed"]])
    _describe(spec, "stribeck_friction", where,
              f"static={v['static']!r} kinetic={v['kinetic']!r} speed={v['speed']!r}: frictionloss += kinetic on "
              f"{where}; the custom numeric {stepping.PREFIX}{where}_* holds (static, kinetic, speed), and "
              "platform_sim.stepping steps the model in Python, setting frictionloss before each step to "
              "kinetic + (static - kinetic) exp(-(v/speed)^2) at the current rate v (MuJoCo has no "
              "velocity-dependent dry friction); plain MuJoCo (mujoco.rollout, simulate) feels kinetic only")


fx.register(
    EffectKind(
        name="stribeck_friction",
        doc="dry friction falling from static at rest to kinetic in motion",
        params=(
            # Plausible levels as coulomb_friction's; speeds from 1e-3 rad/s to 1 rad/s, below
            # the runs' few rad/s (a higher one is a viscous shape, a lower one a step).
            # Both levels are magnitudes: friction is there when either is. Runs that pass
            # through low speeds only briefly determine the excess only through its product
            # with the speed, so the static level alone can stay undetermined while the
            # fit beats coulomb_friction's by far more than the margin.
            ParamInfo("static", "N m", 0.0, 0.02, 3e-4, doc="friction torque at rest", plausible=(0.0, 5e-3)),
            ParamInfo("kinetic", "N m", 0.0, 0.02, 2e-4, doc="friction torque in fast motion",
                      plausible=(0.0, 5e-3)),
            ParamInfo("speed", "rad/s", 0.0, 10.0, 0.1, open_lower=True, neutral=0.1,
                      doc="Stribeck speed of the fall from static to kinetic", plausible=(1e-3, 1.0),
                      magnitude=False),
        ),
        joints=fx.JOINTS,
        spec_fn=_stribeck_spec,
        analytic_fn=_stribeck_analytic,
        joint_params={"shaft_slide": (
            # As at the rotary joints, through S' ~ 0.03 m/rad.
            ParamInfo("static", "N", 0.0, 0.5, 0.015, doc="friction force at rest", plausible=(0.0, 0.15)),
            ParamInfo("kinetic", "N", 0.0, 0.5, 0.01, doc="friction force in fast motion", plausible=(0.0, 0.15)),
            ParamInfo("speed", "m/s", 0.0, 0.3, 0.003, open_lower=True, neutral=0.003,
                      doc="Stribeck speed of the fall from static to kinetic", plausible=(3e-5, 0.03),
                      magnitude=False),
        )},
        validate=_stribeck_validate,
    )
)


# ---------------------------------------------------------------------------------------
# joint_stiffness


@dataclass(frozen=True)
class JointSpring:
    """Generalized force of a spring across a joint, for ``analytic.Model.extra_torque``.

    Attributes:
        where: the joint.  stiffness: [N m/rad, N/m].  rest: relaxed q_j [rad, m].
    """

    where: str
    stiffness: float
    rest: float

    def __call__(self, t, theta, dtheta, kin) -> float:
        """−k (q_j − rest) ∂q_j/∂θ [N m]."""
        jac = analytic.joint_rate_jacobians(kin)[self.where]
        return -self.stiffness * (joint_value(self.where, theta, kin) - self.rest) * jac


def _spring_spec(spec, params, where, v) -> None:
    el = fx._element(spec, where)
    k_old = float(el.stiffness[0])
    if where == "shaft_pin":
        rest_old = float(el.springlength[0])
    else:
        rest_old = float(el.springref)
    k = k_old + v["stiffness"]
    rest = (k_old * rest_old + v["stiffness"] * v["rest"]) / k if k > 0 else v["rest"]
    stiffness = np.array(el.stiffness, dtype=float)
    stiffness[0] = k
    el.stiffness = stiffness
    if where == "shaft_pin":
        # springlength −1 means "from qpos_spring" to the compiler (XML reference,
        # tendon/springlength): a rest of exactly −1 rad is moved by one ulp.
        if rest == -1.0:
            rest = math.nextafter(-1.0, 0.0)
        el.springlength = [rest, rest]
    else:
        el.springref = rest
    carrier = "tendon's stiffness and springlength" if where == "shaft_pin" else "joint's stiffness and springref"
    _describe(spec, "joint_stiffness", where,
              f"stiffness={v['stiffness']!r} rest={v['rest']!r}: represented by the {carrier}")


def _spring_analytic(model, where, v):
    spring = JointSpring(where, v["stiffness"], v["rest"])
    return dataclasses.replace(model, extra_torque=(*model.extra_torque, spring))


def _rest_info(where: str) -> ParamInfo:
    if where == "shaft_slide":
        # Plausible: S(0) ± 20 mm; S spans 50.7 to 73.9 mm over θ = ±25°.
        return ParamInfo("rest", "m", 0.0, 0.2, 0.005, neutral=REST_NEUTRAL[where],
                         doc="shaft length S at which the spring is relaxed", magnitude=False,
                         plausible=(REST_NEUTRAL[where] - 0.02, REST_NEUTRAL[where] + 0.02))
    # Plausible: the joint's value at θ = 0 ± 0.5 rad, about twice its travel over ±25°.
    return ParamInfo("rest", "rad", -math.pi, math.pi, 0.125, neutral=REST_NEUTRAL[where],
                     doc="absolute joint angle at which the spring is relaxed", magnitude=False,
                     plausible=(REST_NEUTRAL[where] - 0.5, REST_NEUTRAL[where] + 0.5))


# A 0.01 N m/rad spring at the column pivot gives ~2e-3 N m at 13°, a tenth of the
# gravity torque; at the slide S' ~ 0.03 m/rad makes 10 N/m about 1e-2 N m/rad.
# Plausible: up to 0.05 N m/rad, 1.1e-2 N m at 13°, twice the command's torque (a harness
# or flexure stiffer than that holds the platform); at the slide 50 N/m (x S'² ~ 0.04).
_ROT_STIFFNESS = ParamInfo("stiffness", "N m/rad", 0.0, 1.0, 0.005, doc="spring stiffness", plausible=(0.0, 0.05))
_SLIDE_STIFFNESS = ParamInfo("stiffness", "N/m", 0.0, 1000.0, 5.0, doc="spring stiffness", plausible=(0.0, 50.0))

fx.register(
    EffectKind(
        name="joint_stiffness",
        doc="a spring across the joint: -stiffness (q - rest)",
        params=(_ROT_STIFFNESS, _rest_info("column_pivot")),
        joints=fx.JOINTS,
        spec_fn=_spring_spec,
        analytic_fn=_spring_analytic,
        joint_params={w: (_SLIDE_STIFFNESS if w == "shaft_slide" else _ROT_STIFFNESS, _rest_info(w))
                      for w in fx.JOINTS},
    )
)


# ---------------------------------------------------------------------------------------
# sensor_scale, sensor_delay: the measurement only


def _scale_measure(theta, where, v, t=None):
    return v["factor"] * theta


def _delay_measure(theta, where, v, t=None):
    if v["delay"] == 0:
        return theta
    if t is None:
        raise ValueError("sensor_delay needs the sample times (effects.measure(..., t=...))")
    t = np.asarray(t, dtype=float)
    if t.shape != np.shape(theta)[-1:]:
        raise ValueError(f"sensor_delay: {t.shape[0]} sample times for {np.shape(theta)[-1]} samples")
    # np.interp holds the first sample before t[0] + delay: θ(t0) until the delay has passed.
    shifted = t - v["delay"]
    return np.apply_along_axis(lambda x: np.interp(shifted, t, x), -1, theta)


fx.register(
    EffectKind(
        name="sensor_scale",
        doc="measured theta = factor * true theta",
        # Plausible: ±20 %, a mis-set gear ratio or potentiometer gain.
        params=(ParamInfo("factor", "-", 0.5, 1.5, 0.02, neutral=1.0, doc="angle scale factor",
                          plausible=(0.8, 1.2)),),
        joints=(),
        spec_fn=fx._no_spec,
        analytic_fn=fx._no_analytic,
        measure_fn=_scale_measure,
    )
)

fx.register(
    EffectKind(
        name="sensor_delay",
        doc="measured theta(t) = true theta(t - delay); theta(0) before t = delay",
        # Plausible: up to 20 ms, 20 samples at 1 kHz (a filter or a bus).
        params=(ParamInfo("delay", "s", 0.0, 0.1, 0.002, doc="measurement delay", plausible=(0.0, 0.02)),),
        joints=(),
        spec_fn=fx._no_spec,
        analytic_fn=fx._no_analytic,
        measure_fn=_delay_measure,
    )
)
