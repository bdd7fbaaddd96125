"""The linearization of a given MJCF model, for ``--model FILE.xml`` (design on a model).

``diagnose`` writes ``platform_updated.xml``: the mechanism with the effects it found,
listed as spec strings in its custom text ``platform_sim_effects``. To design on it, the
reduced dynamics are evaluated with MuJoCo itself. The loop is closed at θ on the
model's own geometry (Newton from the closed form); the loop-consistent rates are
α̇ = α' θ̇ and Ṡ = S' θ̇ from the same geometry; ``mj_forward`` gives θ̈ (and, with an
actuator lag, the lag's rate). With x = (θ, θ̇) and θ̈ = f(θ, θ̇, F):

    F* = −f(θ_ref, 0, 0) / b,   b = f(θ_ref, 0, 1) − f(θ_ref, 0, 0)   (f is affine in F),
    A = [[0, 1], [∂f/∂θ, ∂f/∂θ̇]] at F*,   B = [[0], [b]],

with central differences. An actuator lag (``actuator_lag``: MuJoCo's filter dynamics on
the motor) is a state of the design model: x = (θ, θ̇, a), a the filter's state (the
command the motor applies), θ̈ = f(θ, θ̇, a), ȧ = (F − a)/τ, and A, B are 3 × 3 and 3 × 1,
every entry from MuJoCo. Whatever else the model holds that is smooth enters the same
way: viscous friction, a payload, the actuator's gain and offset, springs, a base tilt,
the affine part of a discovered term (an actuator of its own, whose force does not
depend on its control).

What has no linearization is left out, listed (:class:`LeftOut`) and said:

- dry friction (:func:`is_dry_friction`: Coulomb, Stribeck, a load-dependent level): it
  has no derivative at rest. Its constant sliding level (MuJoCo's ``frictionloss``) is
  given with the motor force that balances it at θ_ref, for the controller's friction
  feedforward (:mod:`.controllers`);
- an end stop out of reach of θ_ref: it acts only at contact (θ_ref must lie between the
  stops);
- the part of a discovered term that the file does not carry (its custom text
  ``platform_sim_discovered`` says which);
- measurement effects (``sensor_bias`` and the like): they are not part of the plant; the
  bench's sensors are those of ``--sensor``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np

from .. import analytic, kinematics
from .. import effects as fx
from ..effects.declare import DRY_FRICTION as _DRY_FRICTION_CLASS
from ..errors import InputError
from ..linearize import StateSpace
from ..params import PAPER, Params

STEP_THETA = 1e-6
"""Central-difference step in θ [rad]."""
STEP_RATE = 1e-4
"""Central-difference step in θ̇ [rad/s]."""
STEP_ACT = 1e-3
"""Central-difference step in the lag's state [N] (θ̈ and ȧ are affine in it)."""
PIN_JOINTS = {"column_pivot": "joint", "motor_pivot": "joint", "shaft_slide": "joint", "shaft_pin": "tendon"}
"""Where dry friction can sit in the MJCF: the three joints and the pin tendon (§7)."""
MECHANISM_JOINTS = ("column_pivot", "motor_pivot", "shaft_slide")


def is_dry_friction(kind: fx.EffectKind) -> bool:
    """Whether an effect kind is dry friction: a law that sticks and slips, so has no
    derivative at rest. The one place that decides it: the kinds that declare the
    cross-validation's dry-friction tolerance class (``coulomb_friction``,
    ``stribeck_friction``, and ``load_friction`` of §7c)."""
    return kind.crossval.tolerance is _DRY_FRICTION_CLASS


class LeftOut(NamedTuple):
    """What the linear design left out of the model.

    Attributes:
        what: its spec (from the model's ``platform_sim_effects``), or a description.
        where: the joint (§7), or None.
        level: a dry friction's constant sliding level [N m; N at shaft_slide], or None
            (none, or one that depends on the load).
        force: the motor force that balances that level at θ_ref [N]:
            level · |J_j| / S' (J_j the joint's rate per θ̇), or None.
        why: why it was left out.
    """

    what: str
    where: str | None
    level: float | None
    force: float | None
    why: str


DRY = "dry friction: no derivative at rest"
STOP = "an end stop out of reach of theta_ref: it acts only at contact"
SENSOR = "a measurement effect, not part of the plant (the bench's sensors are --sensor's)"
DISCOVERED = "the part of the discovered term the file does not carry"


class DesignModel(NamedTuple):
    """An MJCF file to design on: its smooth part, compiled, and what was left out."""

    path: str
    model: mujoco.MjModel
    left_out: tuple[LeftOut, ...]
    effects: tuple[str, ...]
    """The effects the file says it carries (``platform_sim_effects``), as spec strings."""


def _text(spec: mujoco.MjSpec, name: str) -> str:
    return next((t.data for t in spec.texts if t.name == name), "")


def _file_effects(spec: mujoco.MjSpec, path: Path) -> list[fx.Effect]:
    """The effects of the file's ``platform_sim_effects`` text."""
    out = []
    for text in (x.strip() for x in _text(spec, "platform_sim_effects").split(";")):
        if text and text != "none":
            try:
                out.append(fx.parse_effect(text))
            except InputError as exc:
                raise InputError(f"{path}: its platform_sim_effects list: {exc}") from None
    return out


def load(path: str | Path, theta_ref: float = 0.0, p: Params = PAPER) -> DesignModel:
    """Compiles an MJCF file of the mechanism with what has no linearization left out.

    Args:
        path: the file.
        theta_ref: the design angle [rad] (the friction's equivalent motor force, the stops).
        p: the parameters whose geometry the friction's lever arms come from.

    Raises:
        InputError: unreadable or invalid file, a model the design cannot use, or θ_ref
            outside its end stops.
    """
    from ..inputs import MAX_MODEL_BYTES, check_file  # a regular file of bounded size, or one line

    path = check_file(path, "model", MAX_MODEL_BYTES)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        model = spec.compile()
    except ValueError as exc:
        raise InputError(f"{path}: not a valid MJCF model ({str(exc).splitlines()[0]})") from None
    names = {model.joint(i).name for i in range(model.njnt)}
    missing = set(MECHANISM_JOINTS) - names
    if missing or mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "motor") < 0:
        raise InputError(f"{path}: not the platform mechanism (missing {', '.join(sorted(missing)) or 'the motor'})")
    motor = model.actuator("motor")
    lags = (int(mujoco.mjtDyn.mjDYN_FILTER), int(mujoco.mjtDyn.mjDYN_FILTEREXACT))
    if model.na > int(model.actuator_actnum[motor.id]) or (model.na and int(model.actuator_dyntype[motor.id]) not in lags):
        raise InputError(f"{path}: the design takes one first-order lag of the motor as actuator dynamics, no other")
    found = _file_effects(spec, path)
    left = _dry_friction(spec, model, found, theta_ref, p)
    left += _stops(spec, model, found, theta_ref, path)
    left += [LeftOut(str(e), e.where, None, None, SENSOR) for e in found if e.kind.is_sensor]
    left += _discovered(spec)
    return DesignModel(str(path), spec.compile(), tuple(left), tuple(str(e) for e in found))


def _dry_friction(spec, model, found, theta_ref: float, p: Params) -> list[LeftOut]:
    """Leaves the dry friction out of ``spec``: every ``frictionloss`` (MuJoCo's dry
    friction; only the dry-friction kinds write it) set to 0, and the custom numerics of
    the dry-friction kinds (``KIND@JOINT_n``, which :mod:`platform_sim.stepping` reads
    for a rate- or load-dependent level) deleted; returns what was there, per joint."""
    named: dict[str, list[str]] = {}
    for e in found:
        if is_dry_friction(e.kind):
            named.setdefault(e.where, []).append(str(e))
    kin = kinematics.evaluate(theta_ref, p)
    jac = analytic.joint_rate_jacobians(kin)
    s1 = float(kin.dS)  # S' = ∂S/∂θ: the motor's lever on θ [m/rad]
    left = []
    for where, kind in PIN_JOINTS.items():
        obj = mujoco.mjtObj.mjOBJ_JOINT if kind == "joint" else mujoco.mjtObj.mjOBJ_TENDON
        element = getattr(spec, kind)(where) if mujoco.mj_name2id(model, obj, where) >= 0 else None
        level = float(element.frictionloss) if element is not None else 0.0
        if level > 0 or named.get(where):
            force = level * abs(float(jac[where])) / s1 if level > 0 else None
            what = "; ".join(named.get(where, [])) or f"dry friction (frictionloss {level:.6g}) at {where}"
            left.append(LeftOut(what, where, level if level > 0 else None, force, DRY))
        if element is not None:
            element.frictionloss = 0.0
    marks = tuple(f"{k.name}@" for k in fx.REGISTRY.values() if is_dry_friction(k))
    for n in [n for n in spec.numerics if n.name.startswith(marks)]:
        spec.delete(n)
    return left


def _stops(spec, model, found, theta_ref: float, path: Path) -> list[LeftOut]:
    """The column pivot's end stops, out of the design (θ_ref between them)."""
    joint = spec.joint("column_pivot")
    if joint.limited != mujoco.mjtLimited.mjLIMITED_TRUE:
        return []
    lo, hi = (float(x) for x in joint.range)
    if not lo < theta_ref < hi:
        raise InputError(f"{path}: theta_ref = {math.degrees(theta_ref):g} deg is not between the model's end stops "
                         f"({math.degrees(lo):g}, {math.degrees(hi):g}) deg")
    joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    what = next((str(e) for e in found if e.name == "end_stop"), f"end stops at ({lo:.6g}, {hi:.6g}) rad")
    return [LeftOut(what, "column_pivot", None, None, STOP)]


def _discovered(spec) -> list[LeftOut]:
    """What the file's discovered term says it does not carry (its affine part, an
    actuator of the file, enters the linearization)."""
    from ..diagnose.discovery_sim import TEXT  # the custom text diagnose writes with a discovered term

    text = _text(spec, TEXT)
    rest = text.rpartition("NOT carried by this MJCF")[2].partition(":")[2].strip()
    return [LeftOut(f"discovered: {rest}", None, None, None, DISCOVERED)] if text and rest != "nothing" else []


def analytic_model(dm: DesignModel, theta_ref: float) -> analytic.Model:
    """The analytic model with the file's smooth mechanism effects, for what needs the
    analytic terms (the base-rate feedforward of :mod:`.controllers`: N, Σ m x').

    Raises:
        InputError: the file holds what the analytic model's linearization does not (an
            actuator lag, a spring, a discovered term's actuator).
    """
    smooth = [e for e in map(fx.parse_effect, dm.effects) if not e.kind.is_sensor and not is_dry_friction(e.kind)]
    model = fx.on_analytic(analytic.Model(), smooth)
    try:
        if dm.model.nu > 1:
            raise InputError("a discovered term's actuator is in the file")
        from ..linearize import linearize

        linearize(theta_ref, model)
    except InputError as exc:
        raise InputError(f"{dm.path}: the base-rate feedforward (--base-imu) needs the analytic model of the file, "
                         f"and {exc}") from None
    return model


def _gap(model, data, q) -> np.ndarray:
    """The loop's gap (x, z) [m] at joint values q = (θ, α, S), by the model's own geometry."""
    for name, v in zip(MECHANISM_JOINTS, q):
        data.joint(name).qpos = v
    mujoco.mj_kinematics(model, data)
    d = data.site("shaft_tip").xpos - data.site("platform_pin").xpos
    return np.array([d[0], d[2]])


def close_loop(model, data, theta: float, p: Params = PAPER) -> tuple[np.ndarray, np.ndarray]:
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


def set_state(model, data, theta: float, dtheta: float, act: float | None, force: float, p: Params = PAPER) -> None:
    """Puts the mechanism at (θ, θ̇) on its closed loop, the lag's state at ``act`` (a
    model with a lag) and the motor's command at ``force`` [N], and runs mj_forward."""
    mujoco.mj_resetData(model, data)
    q, dq = close_loop(model, data, theta, p)
    for name, v, w in zip(MECHANISM_JOINTS, q, dq * dtheta):
        data.joint(name).qpos = v
        data.joint(name).qvel = w
    motor = model.actuator("motor")
    if model.na:
        data.act[int(model.actuator_actadr[motor.id])] = act
    data.ctrl[motor.id] = force
    mujoco.mj_forward(model, data)


def linearize_model(model: mujoco.MjModel, theta_ref: float, p: Params = PAPER) -> StateSpace:
    """The state-space model of a compiled MJCF mechanism about (θ_ref, 0, F*): state
    (θ − θ_ref, θ̇), or (θ − θ_ref, θ̇, a − F*) with an actuator lag (see the module's
    docstring)."""
    data = mujoco.MjData(model)
    lag = model.na > 0
    adr = int(model.actuator_actadr[model.actuator("motor").id]) if lag else None

    def f(th, w, F, act=None):
        """(θ̈, ȧ) at θ, θ̇, the command F and (with a lag) the lag's state."""
        set_state(model, data, th, w, act, F, p)
        return float(data.joint("column_pivot").qacc[0]), float(data.act_dot[adr]) if lag else 0.0

    # The force that holds θ_ref acts through the lag's state where there is one (then
    # the command equals it in steady state), else through the command.
    hold = (lambda u: f(theta_ref, 0.0, u, u)[0]) if lag else (lambda u: f(theta_ref, 0.0, u)[0])
    f0 = hold(0.0)
    b = hold(1.0) - f0
    if not abs(b) > 0:
        raise InputError(f"the model's motor has no leverage at theta = {math.degrees(theta_ref):g} deg")
    F_star = -f0 / b
    a = F_star if lag else None
    a_th = (f(theta_ref + STEP_THETA, 0.0, F_star, a)[0] - f(theta_ref - STEP_THETA, 0.0, F_star, a)[0]) / (2 * STEP_THETA)
    a_w = (f(theta_ref, STEP_RATE, F_star, a)[0] - f(theta_ref, -STEP_RATE, F_star, a)[0]) / (2 * STEP_RATE)
    if lag:
        up, down = f(theta_ref, 0.0, F_star, F_star + STEP_ACT), f(theta_ref, 0.0, F_star, F_star - STEP_ACT)
        da = [(x - y) / (2 * STEP_ACT) for x, y in zip(up, down)]  # ∂θ̈/∂a, ∂ȧ/∂a
        du = (f(theta_ref, 0.0, F_star + STEP_ACT, F_star)[1] - f(theta_ref, 0.0, F_star - STEP_ACT, F_star)[1]) / (
            2 * STEP_ACT)
        A = np.array([[0.0, 1.0, 0.0], [a_th, a_w, da[0]], [0.0, 0.0, da[1]]])
        B = np.array([[0.0], [0.0], [du]])
    else:
        A = np.array([[0.0, 1.0], [a_th, a_w]])
        B = np.array([[0.0], [b]])
    eig = np.linalg.eigvals(A).astype(complex)
    wn = math.sqrt(-a_th) if a_th < 0 else math.nan
    zeta = -a_w / (2 * wn) if a_th < 0 else math.nan
    stable = bool(np.all(eig.real < 0))
    C = np.zeros((1, A.shape[0]))
    C[0, 0] = 1.0
    nan = math.nan  # M, c_eff, k, S' are not separable from θ̈ alone (only their ratios to M are)
    return StateSpace(A, B, C, np.zeros((1, 1)), float(theta_ref), float(F_star), nan, nan, nan,
                      nan, eig, wn, zeta, stable, "asymptotically stable" if stable else "not asymptotically stable")
