"""``stribeck_friction@J:static,kinetic,speed`` (docs/conventions.md §7b): dry friction whose
level falls from ``static`` at rest to ``kinetic`` in motion.

MuJoCo: ``frictionloss`` += kinetic on the joint (the pin tendon), hard as
``coulomb_friction``'s, and a custom numeric ``stribeck_friction@J_n`` = (static, kinetic,
speed); a model carrying one is stepped in Python (:mod:`platform_sim.stepping`, the one
workaround), its ``frictionloss`` set before each step to kinetic + (static − kinetic)
exp(−(v/speed)²) at the current rate | analytic model, exact: ``Model.coulomb`` holds
``static`` (stick while |load| ≤ static |J_j|, slide off beyond), and
:class:`StribeckDecay` in ``Model.extra_torque`` gives back (static − kinetic)(1 −
exp(−(v/speed)²)) while sliding, so the level is §7b's.

MuJoCo 4.0.1 has no velocity-dependent dry friction that its RK4 step at 0.1 ms resolves:
``frictionloss`` is one level; the velocity-dependent passive elements (damping,
polynomial damping, the saturated back-EMF of a passive ``dcmotor``) only grow with speed
or are unbounded; the LuGre friction of a passive ``dcmotor`` (a bristle state whose
steady level is this law) was measured 0.02° to 15° off the exact law on fall, push and
pull, erratically with the bristle stiffness (10 to 1000 N m/rad), and diverged with a
hard ``frictionloss`` beside it; ``mujoco.rollout`` takes no per-step callback. Measured
with the stepping (tests/test_rig_effects.py): ≤ 4.9e-7° from the exact law on the
standard runs (4.1e-2° with the kinetic level alone); a platform held at −13° by a static
level above its gravity load and a kinetic level below it stays put in both models (creep
≤ 6e-5°), where the kinetic level alone let it fall 12° to 14°, and breaks away like the
exact law (≤ 6.1e-5°) below it; a stepped step costs about 1.6 times a ``mujoco.rollout``
step.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .. import analytic, stepping
from ..errors import InputError
from .declare import DRY_FRICTION, Bounds, Codec, Crossval, Nesting
from .friction import COULOMB
from .joints import JOINTS, describe
from .registry import EffectKind, ParamInfo

SPEED_RANGE = (0.01, 30.0)
"""stribeck_friction's speed is fitted within these multiples of its scale (0.1 rad/s,
3 mm/s at the slide): below, the fall to kinetic happens within the first 1e-3 rad/s,
where the runs show no samples; above, the level never reaches kinetic on a run
(the platform turns at ≲ 3 rad/s) and only ``static`` is seen."""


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


def _validate(v) -> None:
    if not v["kinetic"] <= v["static"]:
        raise InputError(
            f"effect stribeck_friction: need kinetic <= static, got kinetic = {v['kinetic']:g} > "
            f"static = {v['static']:g}"
        )


def _analytic(model, where, v):
    model = dataclasses.replace(model, coulomb=(*model.coulomb, (where, v["static"])))
    if v["static"] > v["kinetic"]:
        decay = StribeckDecay(where, v["static"] - v["kinetic"], v["speed"])
        model = dataclasses.replace(model, extra_torque=(*model.extra_torque, decay))
    return model


def _spec(spec, params, where, v) -> None:
    # MuJoCo lacks velocity-dependent dry friction (module doc): frictionloss holds the
    # kinetic level, and a custom numeric (static, kinetic, speed) makes every rollout of
    # the model step in Python, raising the level by the excess at each step's rate
    # (platform_sim.stepping, the one workaround).
    COULOMB.spec_fn(spec, params, where, {"level": v["kinetic"]})
    spec.add_numeric(name=stepping.numeric_name(where, spec), data=[v["static"], v["kinetic"], v["speed"]])
    describe(spec, "stribeck_friction", where,
             f"static={v['static']!r} kinetic={v['kinetic']!r} speed={v['speed']!r}: frictionloss += kinetic on "
             f"{where}; the custom numeric {stepping.PREFIX}{where}_* holds (static, kinetic, speed), and "
             "platform_sim.stepping steps the model in Python, setting frictionloss before each step to "
             "kinetic + (static - kinetic) exp(-(v/speed)^2) at the current rate v (MuJoCo has no "
             "velocity-dependent dry friction); plain MuJoCo (mujoco.rollout, simulate) feels kinetic only")


class StribeckCodec(Codec):
    """A stribeck_friction as (kinetic, static − kinetic, ln(speed/scale)): every point of
    the box is a valid effect (kinetic ≤ static; static clipped to its bound), and the
    speed, known only to a factor, gets a coordinate of order one across its range."""

    def __init__(self, params, bounds, label):
        super().__init__(params, bounds, label)
        (s_lo, s_hi), (k_lo, k_hi), (v_lo, v_hi) = self.bounds
        ss, sk, sv = self.scales
        self._zb = (np.array([k_lo / sk, 0.0, np.log(v_lo / sv)]),
                    np.array([k_hi / sk, (s_hi - k_lo) / ss, np.log(v_hi / sv)]))
        self.labels = [f"{label}.kinetic", f"{label}.static-kinetic", f"{label}.ln(speed/{sv:g})"]

    def z_bounds(self):
        return self._zb

    def encode(self, values):
        v = self.clip(values)
        ss, sk, sv = self.scales
        z = [v["kinetic"] / sk, max(v["static"] - v["kinetic"], 0.0) / ss, np.log(v["speed"] / sv)]
        return np.clip(np.array(z), *self._zb)

    def decode(self, z):
        ss, sk, sv = self.scales
        kinetic = float(z[0]) * sk
        return self.clip({"static": kinetic + max(float(z[1]), 0.0) * ss, "kinetic": kinetic,
                          "speed": sv * float(np.exp(z[2]))})


def _narrow(params, bounds, ctx) -> list[Bounds]:
    """The speed within ``SPEED_RANGE`` scales."""
    out = list(bounds)
    s = params[2].scale
    out[2] = Bounds(max(out[2].lo, SPEED_RANGE[0] * s), min(out[2].hi, SPEED_RANGE[1] * s))
    return out


def _grid(params, bounds, ctx) -> list[dict[str, float]]:
    """kinetic at 0.3, 1, 3 · scale, static = kinetic + 0.5, 2 · scale, speed at 1, 3 ·
    scale. Never static = kinetic: that is coulomb_friction (its own candidate), and a fit
    started there stays there (below stepping.NEGLIGIBLE an excess changes nothing, so its
    finite differences see no slope; seen at the shaft pin: 11 x the noise where a start
    with an excess reached the truth)."""
    ps, pk, pv = params
    return [{"static": pk.scale * a + ps.scale * b, "kinetic": pk.scale * a, "speed": pv.scale * v}
            for a in (0.3, 1.0, 3.0) for b in (0.5, 2.0) for v in (1.0, 3.0)]


STRIBECK = EffectKind(
    name="stribeck_friction",
    doc="dry friction falling from static at rest to kinetic in motion",
    section="7b",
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
    joints=JOINTS,
    joint_params={"shaft_slide": (
        # As at the rotary joints, through S' ~ 0.03 m/rad.
        ParamInfo("static", "N", 0.0, 0.5, 0.015, doc="friction force at rest", plausible=(0.0, 0.15)),
        ParamInfo("kinetic", "N", 0.0, 0.5, 0.01, doc="friction force in fast motion", plausible=(0.0, 0.15)),
        ParamInfo("speed", "m/s", 0.0, 0.3, 0.003, open_lower=True, neutral=0.003,
                  doc="Stribeck speed of the fall from static to kinetic", plausible=(3e-5, 0.03),
                  magnitude=False),
    )},
    validate=_validate,
    spec_fn=_spec,
    analytic_fn=_analytic,
    codec=StribeckCodec,
    grid=_grid,
    narrow=_narrow,
    # static = kinetic: Coulomb friction at that level, whatever the speed.
    nests=Nesting("coulomb_friction", lambda v: {"static": v["level"], "kinetic": v["level"]}),
    signature=None,  # its level is shaped by a fitted speed: no fixed basis (discovery sees a dry friction)
    crossval=Crossval({"column_pivot": {"static": 3e-4, "kinetic": 2e-4, "speed": 0.1},
                       "motor_pivot": {"static": 4.5e-4, "kinetic": 3e-4, "speed": 0.1},
                       "shaft_pin": {"static": 3e-4, "kinetic": 2e-4, "speed": 0.1},
                       "shaft_slide": {"static": 0.015, "kinetic": 0.01, "speed": 0.003}}, DRY_FRICTION),
)
