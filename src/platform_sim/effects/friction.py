"""``coulomb_friction`` and ``viscous_friction`` at a joint (docs/conventions.md §7).

How each is built (MuJoCo | analytic model):

- ``coulomb_friction@J:level`` — ``frictionloss`` on joint J (on the ``shaft_pin``
  tendon for the pin), with ``solreffriction`` = (2 timestep, 1), the stiffest MuJoCo
  allows, and impedance 0.9999, so that the stuck phase creeps by only ~1e-8 rad/s
  | exact stick/slip dry friction (``analytic.Model.coulomb``).
- ``viscous_friction@J:coef`` — ``damping`` of the joint or tendon += coef
  | c_eff += coef (∂rate/∂θ̇)² (``Model.viscous``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .declare import DRY_FRICTION, SMOOTH, Crossval
from .joints import JOINTS, element, jacobian, timestep
from .registry import EffectKind, ParamInfo

FRICTION_IMPEDANCE = 0.9999
"""solimpfriction (dmin = dmax) of ``coulomb_friction``: near-hard, so sticking is sticking."""


def _coulomb_spec(spec, params, where, v) -> None:
    el = element(spec, where)
    el.frictionloss = float(el.frictionloss) + v["level"]
    # The stiffest reference MuJoCo accepts (refsafe: 2 timesteps), near-hard impedance:
    # the stuck phase then creeps at (1 − d)/d · w0 a / (b A) ~ 1e-8 rad/s, i.e. Coulomb.
    el.solref_friction = [2 * timestep(spec), 1.0]
    el.solimp_friction = [FRICTION_IMPEDANCE, FRICTION_IMPEDANCE, 0.001, 0.5, 2.0]


def _coulomb_analytic(model, where, v):
    return dataclasses.replace(model, coulomb=(*model.coulomb, (where, v["level"])))


def _coulomb_signature(s, where):
    # The sign law −level |J| sgn(θ̇): one column, coefficient −level.
    return np.column_stack([np.abs(jacobian(where, s.kin)) * s.sign])


COULOMB = EffectKind(
    name="coulomb_friction",
    doc="dry friction of that magnitude, opposing the rate across the joint",
    section="7",
    # Plausible: up to 5e-3 N m, about the 0.2 N command's torque at the platform
    # (0.2 N x S' = 3.8e-3 to 7.0e-3 N m over ±13°) and twice the largest gravity torque
    # (2.6e-3 N m at −13°): a bearing that holds more holds the standard runs still.
    params=(ParamInfo("level", "N m", 0.0, 0.02, 2e-4, doc="friction torque", plausible=(0.0, 5e-3)),),
    joints=JOINTS,
    # At the slide the level is a force; 0.01 N there is ~3e-4 N m at the platform.
    # Plausible: up to 0.15 N, three quarters of the 0.2 N command (~4e-3 N m at θ).
    joint_params={"shaft_slide": (ParamInfo("level", "N", 0.0, 0.5, 0.01, doc="friction force",
                                            plausible=(0.0, 0.15)),)},
    spec_fn=_coulomb_spec,
    analytic_fn=_coulomb_analytic,
    signature=_coulomb_signature,
    crossval=Crossval({"column_pivot": {"level": 2e-4}, "motor_pivot": {"level": 3e-4},
                       "shaft_pin": {"level": 2e-4}, "shaft_slide": {"level": 0.01}}, DRY_FRICTION),
)


def _viscous_spec(spec, params, where, v) -> None:
    el = element(spec, where)
    damping = np.array(el.damping, dtype=float)
    damping[0] += v["coef"]
    el.damping = damping


def _viscous_analytic(model, where, v):
    return dataclasses.replace(model, viscous=(*model.viscous, (where, v["coef"])))


def _viscous_signature(s, where):
    # −coef J² θ̇: one column, coefficient −coef.
    return np.column_stack([jacobian(where, s.kin) ** 2 * s.dtheta])


VISCOUS = EffectKind(
    name="viscous_friction",
    doc="viscous friction added to the nominal value",
    section="7",
    # Plausible: up to 1e-3 N m s/rad, 11 x Table 1's c1 (8.7e-5): at the runs' ~3 rad/s
    # it makes 3e-3 N m, as much as the gravity torque.
    params=(ParamInfo("coef", "N m s/rad", 0.0, 0.01, 1e-4, doc="added viscous coefficient",
                      plausible=(0.0, 1e-3)),),
    joints=JOINTS,
    # S' ~ 0.03 m/rad: 0.1 N s/m at the slide is ~1e-4 N m s/rad at the platform.
    # Plausible: up to 1 N s/m, ~8e-4 N m s/rad at the platform (the rotary limit).
    joint_params={"shaft_slide": (ParamInfo("coef", "N s/m", 0.0, 10.0, 0.1, doc="added viscous coefficient",
                                            plausible=(0.0, 1.0)),)},
    spec_fn=_viscous_spec,
    analytic_fn=_viscous_analytic,
    signature=_viscous_signature,
    crossval=Crossval({"column_pivot": {"coef": 5e-5}, "motor_pivot": {"coef": 1e-4},
                       "shaft_pin": {"coef": 5e-5}, "shaft_slide": {"coef": 0.1}}, SMOOTH),
)
