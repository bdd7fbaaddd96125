"""``load_friction@J:arm`` (docs/conventions.md §7c): dry friction at a pin whose level is
arm · |F_J|, F_J the in-plane force the pin transmits at that instant (the paper's own
hypothesis for its Fig. 4: "nonlinearity of physical friction that may result from higher
loads on the joints").

Analytic model, exact: ``Model.load_friction``; F_J from the Newton–Euler equations of the
three bodies (:mod:`platform_sim.reactions`), affine in θ̈, so while sliding the level and
θ̈ are solved together, and at rest the pin sticks while the load stays below arm · |F_J|
(stick/slip phases as ``coulomb_friction``'s).

MuJoCo has no load-dependent joint friction: the pin carries ``coulomb_friction``'s hard
``frictionloss`` constraint at level 0 and a custom numeric ``load_friction@J_n`` = (arm,);
a model carrying one is stepped in Python (:mod:`platform_sim.stepping`, the one
workaround, as for Stribeck friction), which before each step sets the pin's
``frictionloss`` to arm · |F_J| with F_J from MuJoCo's own quantities after
``mj_forward`` and ``mj_rnePostConstraint`` (the loop closure's ``efc_force`` at the
shaft_pin, ``cfrc_int`` at the hinges: :func:`platform_sim.reactions.mujoco_pin_force`).
platform_updated.xml carries the numeric, so the file reproduces a fit when stepped so.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import analytic, kinematics, reactions, stepping
from .declare import DRY_FRICTION, Crossval
from .friction import COULOMB
from .joints import describe
from .registry import EffectKind, ParamInfo


def _spec(spec, params, where, v) -> None:
    # The hard frictionloss constraint of coulomb_friction, at level 0: the stepping
    # raises it to arm |F_J| before each step.
    COULOMB.spec_fn(spec, params, where, {"level": 0.0})
    label = f"{stepping.LOAD_PREFIX}{where}_"
    spec.add_numeric(name=f"{label}{sum(1 for n in spec.numerics if n.name.startswith(label))}", data=[v["arm"]])
    describe(spec, "load_friction", where,
             f"arm={v['arm']!r}: the custom numeric {stepping.LOAD_PREFIX}{where}_* holds arm [m], and "
             "platform_sim.stepping steps the model in Python, setting the frictionloss of "
             f"{where} before each step to arm * |F_J|, F_J the in-plane force the pin transmits (from "
             "efc_force of the loop closure, or cfrc_int, after mj_rnePostConstraint; MuJoCo has no "
             "load-dependent friction); plain MuJoCo (mujoco.rollout, simulate) feels none of it")


def _analytic(model, where, v):
    return dataclasses.replace(model, load_friction=(*model.load_friction, (where, v["arm"])))


def _signature(s, where):
    # −|F_J| |J_j| sgn(θ̇), one column (coefficient arm), F_J with the bare model's θ̈
    # and couples (the friction's own share of both is second order in arm).
    bare = analytic.Model(params=s.params)
    T = analytic.terms(s.theta, bare)
    ddtheta = (T.Q_per_F * s.force - 0.5 * T.dM * s.dtheta**2 - T.dU - T.c_eff * s.dtheta) / T.M
    col = np.empty(s.theta.shape)
    for i in np.ndindex(s.theta.shape):
        kin = kinematics.evaluate(float(s.theta[i]), s.params)
        f = reactions.pin_forces(s.params, (), 0.0, float(s.theta[i]), float(s.dtheta[i]), float(ddtheta[i]), kin,
                                 reactions.couples(bare, float(s.dtheta[i]), kin, float(s.sign[i])))
        col[i] = math.hypot(*f[where])
    jac = np.abs(analytic.joint_rate_jacobians(s.kin)[where])
    return np.column_stack([-(col * jac * s.sign).ravel()])


LOAD = EffectKind(
    name="load_friction",
    doc="dry friction at a pin of level arm times the force the pin transmits",
    section="7c",
    # arm = μ · pin radius: 0.2 · 2 mm = 4e-4 m, the scale. The column pivot carries about
    # 0.9 N (1.4 N with the paper's 50 g load), so that arm is ~4e-4 N m there, as
    # coulomb_friction's scale. Plausible up to 2e-3 m (§7c: 1e-5 to 2e-3 m; the registry's
    # plausible ranges hold the neutral value; below 1e-5 m the friction is at most
    # 1.4e-5 N m at this rig's pins, and diagnose asks a magnitude to be determined).
    params=(ParamInfo("arm", "m", 0.0, 5e-3, 4e-4, doc="friction arm (mu times pin radius)", plausible=(0.0, 2e-3)),),
    joints=reactions.PINS,
    spec_fn=_spec,
    analytic_fn=_analytic,
    signature=_signature,
    crossval=Crossval({"column_pivot": {"arm": 4e-4}, "motor_pivot": {"arm": 4e-4}, "shaft_pin": {"arm": 4e-4}},
                      DRY_FRICTION),
)
