"""What the effects at a joint share: the MjSpec element that carries them, the joint's
absolute value and Jacobian, and the custom text that records an effect in the MJCF."""

from __future__ import annotations

import mujoco

from .. import analytic, kinematics
from ..kinematics import JOINTS  # noqa: F401  (the joints an effect can sit at)
from ..params import PAPER

_KIN0 = kinematics.evaluate(0.0, PAPER)
REST_NEUTRAL = {
    w: float(f"{q:.6g}")
    for w, q in (("column_pivot", 0.0), ("motor_pivot", float(_KIN0.alpha)), ("shaft_pin", -float(_KIN0.alpha)),
                 ("shaft_slide", float(_KIN0.S)))
}
"""Each joint's absolute value at the level platform (θ = 0, Table 1) to the 6 digits of a
spec string: the neutral ``rest`` of a spring (any rest is neutral at zero stiffness)."""


def joint_value(where: str, theta, kin: kinematics.Kinematics):
    """q_j, the absolute value across joint ``where`` [rad, m at shaft_slide] (MuJoCo's
    qpos; the pin tendon's length θ − α)."""
    return {"column_pivot": theta, "motor_pivot": kin.alpha, "shaft_pin": theta - kin.alpha,
            "shaft_slide": kin.S}[where]


def jacobian(where: str, kin: kinematics.Kinematics):
    """J_j = ∂q̇_j/∂θ̇ of joint ``where`` (:func:`analytic.joint_rate_jacobians`)."""
    return analytic.joint_rate_jacobians(kin)[where]


def timestep(spec: mujoco.MjSpec) -> float:
    return float(spec.option.timestep)


def element(spec: mujoco.MjSpec, where: str):
    """The MjSpec element at a joint: the shaft_pin is a fixed tendon (the loop closure)."""
    return spec.tendon(where) if where == "shaft_pin" else spec.joint(where)


def describe(spec: mujoco.MjSpec, effect_name: str, where: str | None, text: str) -> None:
    """Records in the MJCF (a custom text element) what represents an effect there."""
    label = f"{effect_name}@{where}" if where else effect_name
    n = sum(1 for t in spec.texts if t.name.startswith(label))
    spec.add_text(name=f"{label}_{n}", data=text)
