"""The linearization of a given MJCF model, for ``--model FILE.xml`` (design on a model).

``diagnose`` writes ``platform_updated.xml``: the mechanism with the effects it found. To
design on it, the reduced dynamics θ̈ = f(θ, θ̇, F) are evaluated with MuJoCo itself. The
loop is closed at θ on the model's own geometry (Newton from the closed form); the
loop-consistent rates are α̇ = α' θ̇ and Ṡ = S' θ̇ from the same geometry; ``mj_forward``
gives θ̈. Then

    F* = −f(θ_ref, 0, 0) / b,   b = f(θ_ref, 0, 1) − f(θ_ref, 0, 0)   (f is affine in F),
    A = [[0, 1], [∂f/∂θ, ∂f/∂θ̇]] at F*,   B = [[0], [b]],

with central differences. The model must be the mechanism (its joint, site and motor
names), with no actuator dynamics (no activation state) and no dry friction (it has no
derivative at rest).
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from .. import kinematics
from ..errors import InputError
from ..linearize import StateSpace
from ..params import PAPER, Params

STEP_THETA = 1e-6
"""Central-difference step in θ [rad]."""
STEP_RATE = 1e-4
"""Central-difference step in θ̇ [rad/s]."""


def load(path: str | Path) -> mujoco.MjModel:
    """Compiles an MJCF file of the mechanism.

    Raises:
        InputError: unreadable or invalid file, or a model the design cannot use.
    """
    from ..inputs import MAX_MODEL_BYTES, check_file  # a regular file of bounded size, or one line

    path = check_file(path, "model", MAX_MODEL_BYTES)
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise InputError(f"{path}: not a valid MJCF model ({str(exc).splitlines()[0]})") from None
    names = {model.joint(i).name for i in range(model.njnt)}
    missing = {"column_pivot", "motor_pivot", "shaft_slide"} - names
    if missing or model.nu < 1:
        raise InputError(f"{path}: not the platform mechanism (missing {', '.join(sorted(missing)) or 'the motor'})")
    if model.na > 0:
        raise InputError(f"{path}: the design cannot use a model with actuator dynamics (an actuator lag)")
    if np.any(model.dof_frictionloss > 0):
        raise InputError(f"{path}: the design cannot linearize dry friction (frictionloss); remove it from the model")
    return model


def _gap(model, data, q) -> np.ndarray:
    """The loop's gap (x, z) [m] at joint values q = (θ, α, S), by the model's own geometry."""
    for name, v in zip(("column_pivot", "motor_pivot", "shaft_slide"), q):
        data.joint(name).qpos = v
    mujoco.mj_kinematics(model, data)
    d = data.site("shaft_tip").xpos - data.site("platform_pin").xpos
    return np.array([d[0], d[2]])


def _close(model, data, theta: float, p: Params) -> tuple[np.ndarray, np.ndarray]:
    """(q, q'): the closed loop at θ and its θ-derivative, solved on the model itself.

    The closed form of ``p`` is the first guess; Newton on (α, S) then closes the loop of
    the file's geometry, which an XML written with rounded numbers shifts by ~1e-7 m.
    """
    kin = kinematics.evaluate(theta, p)
    q = np.array([theta, float(kin.alpha), float(kin.S)])
    h = 1e-7

    def jac(q):
        return np.column_stack([(_gap(model, data, q + h * e) - _gap(model, data, q - h * e)) / (2 * h)
                                for e in np.eye(3)])

    for _ in range(20):
        g = _gap(model, data, q)
        if np.abs(g).max() < 1e-13:
            break
        q[1:] -= np.linalg.solve(jac(q)[:, 1:], g)
    else:
        raise InputError(f"the model's loop does not close at theta = {math.degrees(theta):g} deg")
    J = jac(q)
    dq = np.concatenate([[1.0], -np.linalg.solve(J[:, 1:], J[:, 0])])
    return q, dq


def _ddtheta(model, data, theta: float, dtheta: float, force: float, p: Params) -> float:
    mujoco.mj_resetData(model, data)
    q, dq = _close(model, data, theta, p)
    for name, v, w in zip(("column_pivot", "motor_pivot", "shaft_slide"), q, dq * dtheta):
        data.joint(name).qpos = v
        data.joint(name).qvel = w
    data.actuator("motor").ctrl = force
    mujoco.mj_forward(model, data)
    return float(data.joint("column_pivot").qacc[0])


def linearize_model(model: mujoco.MjModel, theta_ref: float, p: Params = PAPER) -> StateSpace:
    """The state-space model of a compiled MJCF mechanism about (θ_ref, 0, F*)."""
    data = mujoco.MjData(model)
    f = lambda th, w, F: _ddtheta(model, data, th, w, F, p)  # noqa: E731
    f0 = f(theta_ref, 0.0, 0.0)
    b = f(theta_ref, 0.0, 1.0) - f0
    if not abs(b) > 0:
        raise InputError(f"the model's motor has no leverage at theta = {math.degrees(theta_ref):g} deg")
    F_star = -f0 / b
    a_th = (f(theta_ref + STEP_THETA, 0.0, F_star) - f(theta_ref - STEP_THETA, 0.0, F_star)) / (2 * STEP_THETA)
    a_w = (f(theta_ref, STEP_RATE, F_star) - f(theta_ref, -STEP_RATE, F_star)) / (2 * STEP_RATE)
    A = np.array([[0.0, 1.0], [a_th, a_w]])
    B = np.array([[0.0], [b]])
    eig = np.linalg.eigvals(A).astype(complex)
    wn = math.sqrt(-a_th) if a_th < 0 else math.nan
    zeta = -a_w / (2 * wn) if a_th < 0 else math.nan
    stable = bool(np.all(eig.real < 0))
    nan = math.nan  # M, c_eff, k, S' are not separable from θ̈ alone (only their ratios to M are)
    return StateSpace(A, B, np.array([[1.0, 0.0]]), np.zeros((1, 1)), float(theta_ref), float(F_star), nan, nan, nan,
                      nan, eig, wn, zeta, stable, "asymptotically stable" if stable else "not asymptotically stable")
