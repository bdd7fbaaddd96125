"""``joint_stiffness@J:stiffness,rest`` (docs/conventions.md §7b): a spring across a joint.

MuJoCo: the engine's own spring: ``stiffness`` of the joint (of the ``shaft_pin`` fixed
tendon, whose length is θ − α) += stiffness, with the relaxed value ``springref`` (the
tendon's ``springlength``). The joints' ``ref`` makes qpos absolute, and ``springref`` is a
qpos value, so ``rest`` is written as given. Springs at one joint add: k₁(q − r₁) + k₂(q −
r₂) = (k₁ + k₂)(q − r̄) | analytic model: the generalized force −stiffness (q_j − rest) J_j
(q_j the joint's absolute value θ, α, θ − α, S and J_j = ∂q̇_j/∂θ̇ its Jacobian), a term
of ``Model.extra_torque``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .. import analytic
from .declare import SMOOTH, Codec, Crossval
from .joints import JOINTS, REST_NEUTRAL, describe, element, jacobian, joint_value
from .registry import EffectKind, ParamInfo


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


def _spec(spec, params, where, v) -> None:
    el = element(spec, where)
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
    describe(spec, "joint_stiffness", where,
             f"stiffness={v['stiffness']!r} rest={v['rest']!r}: represented by the {carrier}")


def _analytic(model, where, v):
    spring = JointSpring(where, v["stiffness"], v["rest"])
    return dataclasses.replace(model, extra_torque=(*model.extra_torque, spring))


class SpringCodec(Codec):
    """A joint_stiffness as (k, k·(rest − rest₀)), rest₀ its neutral rest: the spring's
    generalized force −k (q − rest₀) J + k (rest − rest₀) J is linear in both, where in
    (k, rest) the fit crawls along k·rest = const. k is kept ≥ 1e-4 of its scale so that
    rest stays defined."""

    def __init__(self, params, bounds, label):
        super().__init__(params, bounds, label)
        (k_lo, k_hi), (r_lo, r_hi) = self.bounds
        sk, sr = self.scales
        self.r0 = params[1].neutral
        self.k_min = max(k_lo, 1e-4 * sk)
        self._zb = (np.array([self.k_min / sk, k_hi * (r_lo - self.r0) / (sk * sr)]),
                    np.array([k_hi / sk, k_hi * (r_hi - self.r0) / (sk * sr)]))
        self.labels = [f"{label}.stiffness", f"{label}.stiffness*(rest-rest0)"]

    def z_bounds(self):
        return self._zb

    def encode(self, values):
        v = self.clip(values)
        k = max(v["stiffness"], self.k_min)
        sk, sr = self.scales
        return np.clip(np.array([k / sk, k * (v["rest"] - self.r0) / (sk * sr)]), *self._zb)

    def decode(self, z):
        sk, sr = self.scales
        k = max(float(z[0]) * sk, self.k_min)
        return self.clip({"stiffness": k, "rest": self.r0 + float(z[1]) * sk * sr / k})


def _grid(params, bounds, ctx) -> list[dict[str, float]]:
    """stiffness at 0.3, 1, 3, 10 · scale (a spring that matters against gravity is up to
    ten scales stiff), rest at neutral and ± scale."""
    pk, pr = params
    return [{"stiffness": pk.scale * a, "rest": pr.neutral + d * pr.scale}
            for a in (0.3, 1.0, 3.0, 10.0) for d in (0.0, 1.0, -1.0)]


def _signature(s, where):
    # −k (q − rest) J = −k J q + k rest J: the columns J and J q.
    jac = jacobian(where, s.kin)
    return np.column_stack([jac, jac * joint_value(where, s.theta, s.kin)])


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

SPRING = EffectKind(
    name="joint_stiffness",
    doc="a spring across the joint: -stiffness (q - rest)",
    section="7b",
    params=(_ROT_STIFFNESS, _rest_info("column_pivot")),
    joints=JOINTS,
    joint_params={w: (_SLIDE_STIFFNESS if w == "shaft_slide" else _ROT_STIFFNESS, _rest_info(w)) for w in JOINTS},
    spec_fn=_spec,
    analytic_fn=_analytic,
    codec=SpringCodec,
    grid=_grid,
    signature=_signature,
    # Springs that move θ by 1.5° to 17° and still let every standard run reach 25°
    # (stiffer ones hold some runs short of it).
    crossval=Crossval({"column_pivot": {"stiffness": 0.005, "rest": 0.1},
                       "motor_pivot": {"stiffness": 0.005, "rest": 1.3},
                       "shaft_pin": {"stiffness": 0.003, "rest": -1.1},
                       "shaft_slide": {"stiffness": 3.0, "rest": 0.06}}, SMOOTH),
)
