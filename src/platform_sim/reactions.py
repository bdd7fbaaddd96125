"""The forces the pins transmit, in both models: what ``load_friction`` (docs/conventions.md
§7c) needs, whose level at a pin is arm · |F_J|.

Analytic model (:func:`pin_forces`), Newton–Euler of the three bodies in the plane (paper
(x, y), docs/conventions.md §1), given the motion (θ, θ̇, θ̈) and the couples the joints
apply:

- platform (with its payloads), moments about A:
  J_p θ̈ + Σ_k m_k (P_k − A) × (a_k − g) = (B − A) × R_B + τ_A + τ_B;
- motor body and shaft together (the slide's forces and the motor force are internal),
  moments about D:
  (J_m + J_sh) α̈ + m_m (C − D) × (a_C − g) + m_sh (H − D) × (a_H − g)
  = −(B − D) × R_B + τ_D − τ_B.

These two give R_B, the force on the platform from the shaft at B (the shaft_pin); then
linear momentum gives R_A = Σ m (a − g) − R_B on the platform side (the column_pivot's
force on the platform) and R_D = Σ m (a − g) + R_B on the motor side (the motor_pivot's).
τ_A, τ_B, τ_D are the couples on the platform from the column, on the platform from the
shaft and on the motor body from the base (viscous and dry friction); every reaction is
affine in θ̈ and in them, which :func:`platform_sim.analytic` uses to solve the friction
level and the acceleration together. g is the gravity vector (base tilt included), a
point's acceleration r'' θ̇² + r' θ̈ from the closed-form kinematics. The motor force does
not appear: given θ̈, it is internal to the motor side.

MuJoCo (:func:`mujoco_pin_force`), from its own quantities after ``mj_forward`` and
``mj_rnePostConstraint``: the loop closure's constraint force (``efc_force`` of the
connect) at the shaft_pin; at the two hinges ``cfrc_int``, the force a body receives from
its parent, of the platform and of the motor body (each with its subtree: payloads, and the
shaft), which includes the connect's force on that subtree.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np

from .kinematics import Kinematics, rest_length
from .params import Params

PINS = ("column_pivot", "motor_pivot", "shaft_pin")
"""The joints that transmit a force between two bodies (the slide's is along no pin)."""


class Couples(NamedTuple):
    """Couples the joints apply [N m]: on the platform from the column (A), on the platform
    from the shaft (B; the shaft gets −B), on the motor body from the base (D)."""

    A: float = 0.0
    B: float = 0.0
    D: float = 0.0


def _cross(u, v) -> float:
    return u[0] * v[1] - u[1] * v[0]


def pin_forces(p: Params, payloads, tilt: float, theta: float, dtheta: float, ddtheta: float, kin: Kinematics,
               couples: Couples = Couples()) -> dict[str, np.ndarray]:
    """The in-plane force each pin transmits [N], shape (2,) each (module doc).

    Args:
        p: the mechanism (its masses; the one-body model has the motor side massless).
        payloads: point masses on the platform (``analytic.Payload``).
        tilt: base tilt [rad]: gravity in base axes is −g (sin tilt, cos tilt).
        theta, dtheta, ddtheta: θ [rad], θ̇ [rad/s], θ̈ [rad/s²].
        kin: the loop closure at θ (scalars).
        couples: the joints' couples (:class:`Couples`).

    Returns:
        ``column_pivot``: R_A, on the platform from the column; ``shaft_pin``: R_B, on the
        platform from the shaft; ``motor_pivot``: R_D, on the motor body from the base.
    """
    g = (-p.g * math.sin(tilt), -p.g * math.cos(tilt))
    w2, x = dtheta * dtheta, ddtheta
    ct, st = math.cos(theta), math.sin(theta)
    al, da, dda = float(kin.alpha), float(kin.dalpha), float(kin.ddalpha)
    ca, sa = math.cos(al), math.sin(al)
    s, dS, ddS = float(kin.S) - rest_length(p), float(kin.dS), float(kin.ddS)
    e, u = (ca, sa), (-sa, ca)  # D→C, and the shaft axis

    def acc(r1, r2):  # a = r'' θ̇² + r' θ̈ of a point whose θ-derivatives are r1, r2
        return (r2[0] * w2 + r1[0] * x, r2[1] * w2 + r1[1] * x)

    rB = (p.b * ct, p.b * st)  # B − A
    # Motor side: C − D = c e(α); H = C + s u; e' = α' u, u' = −α' e.
    rC = (p.c * ca, p.c * sa)
    C1 = (p.c * da * u[0], p.c * da * u[1])
    C2 = tuple(p.c * dda * u[i] - p.c * da * da * e[i] for i in range(2))
    rH = (rC[0] + s * u[0], rC[1] + s * u[1])
    H1 = tuple(C1[i] + dS * u[i] - s * da * e[i] for i in range(2))
    H2 = tuple(C2[i] + ddS * u[i] - 2 * dS * da * e[i] - s * dda * e[i] - s * da * da * u[i] for i in range(2))
    aC, aH = acc(C1, C2), acc(H1, H2)
    dd_alpha = dda * w2 + da * x
    fC = tuple(p.m_m * (aC[i] - g[i]) for i in range(2))  # m (a − g): what the body's motion takes
    fH = tuple(p.m_sh * (aH[i] - g[i]) for i in range(2))

    # Platform side: its own centre of mass is A (fixed); each payload at A + R(θ)(x, y).
    L1 = p.J_p22 * x - couples.A - couples.B
    fP = [-p.m_p * g[0], -p.m_p * g[1]]
    for pl in payloads:
        r = (pl.x * ct - pl.y * st, pl.x * st + pl.y * ct)
        a = (-r[0] * w2 - r[1] * x, -r[1] * w2 + r[0] * x)  # r' = R(θ)(−y, x) = (−r_y, r_x), r'' = −r
        f = (pl.mass * (a[0] - g[0]), pl.mass * (a[1] - g[1]))
        L1 += _cross(r, f)
        fP[0] += f[0]
        fP[1] += f[1]
    L2 = (p.J_m22 + p.J_sh22) * dd_alpha + _cross(rC, fC) + _cross(rH, fH) - couples.D + couples.B
    # (B − A) × R_B = L1 and (B − D) × R_B = −L2, with B − D = C − D + S u.
    rDB = (rC[0] + float(kin.S) * u[0], rC[1] + float(kin.S) * u[1])
    det = _cross(rB, rDB)
    RB = np.array([(L1 * rDB[0] + L2 * rB[0]) / det, (L1 * rDB[1] + L2 * rB[1]) / det])
    return {
        "column_pivot": np.array([fP[0], fP[1]]) - RB,
        "shaft_pin": RB,
        "motor_pivot": np.array([fC[0] + fH[0], fC[1] + fH[1]]) + RB,
    }


def mujoco_pin_force(model: mujoco.MjModel, data: mujoco.MjData, where: str) -> float:
    """|F_J| [N]: the in-plane force pin ``where`` transmits, from MuJoCo's quantities
    (module doc). Needs ``mj_forward`` and ``mj_rnePostConstraint`` done on ``data``.

    The plane of motion is MuJoCo's (x, z).
    """
    return PinForce(model, where)(data)


class PinForce:
    """:func:`mujoco_pin_force` of one pin of one model, its names resolved once (the
    stepping loop reads it at every step).

    Args:
        model: the compiled model.
        where: a pin (:data:`PINS`).
    """

    def __init__(self, model: mujoco.MjModel, where: str):
        self.where = where
        if where == "shaft_pin":
            self._eq = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, "loop_closure")
            # Equality rows come first in efc, in the equalities' order, a connect's three
            # of them: the first equality's are rows 0-2 (no search; reading efc_type and
            # efc_id each step cost as much as the step's mj_forward).
            self._first = self._eq == 0 and model.eq_type[0] == mujoco.mjtEq.mjEQ_CONNECT
        else:
            self._body = model.body("platform" if where == "column_pivot" else "motor_body").id

    @property
    def needs_rne(self) -> bool:
        """Whether it reads ``cfrc_int`` (``mj_rnePostConstraint`` first), not only the
        constraint forces of ``mj_forward``."""
        return self.where != "shaft_pin"

    def __call__(self, data: mujoco.MjData) -> float:
        if self.where == "shaft_pin":
            if self._first:
                f = data.efc_force
                return math.hypot(float(f[0]), float(f[2]))
            ne = data.ne
            rows = np.flatnonzero((data.efc_type[:ne] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
                                  & (data.efc_id[:ne] == self._eq))
            f = data.efc_force[rows]
            return math.hypot(float(f[0]), float(f[2]))
        f = data.cfrc_int[self._body]
        return math.hypot(float(f[3]), float(f[5]))


# ---------------------------------------------------------------------------------------
# load_friction in the analytic model: the level and the acceleration solved together

_ROTARY = {"column_pivot": "A", "shaft_pin": "B", "motor_pivot": "D"}


def _jacobians(kin: Kinematics) -> dict[str, float]:
    da = float(kin.dalpha)
    return {"column_pivot": 1.0, "shaft_pin": 1.0 - da, "motor_pivot": da, "shaft_slide": float(kin.dS)}


def _add(c: Couples, where: str, value: float) -> Couples:
    key = _ROTARY.get(where)
    return c if key is None else c._replace(**{key: getattr(c, key) + value})


def _level(arm: float, p0: np.ndarray, q: np.ndarray) -> float:
    """ℓ ≥ 0 with ℓ = arm |p0 + q ℓ|: the root of (1 − arm²|q|²) ℓ² − 2 arm² (p0·q) ℓ −
    arm² |p0|² = 0 that is ≥ 0 (the only one, the product of the roots being ≤ 0)."""
    a2 = arm * arm
    lead = 1.0 - a2 * float(q @ q)
    if not lead > 0:
        raise ValueError(f"load_friction: arm = {arm:g} m locks the pin (arm |dF/dlevel| >= 1)")
    pq = a2 * float(p0 @ q)
    return (pq + math.sqrt(pq * pq + lead * a2 * float(p0 @ p0))) / lead


def couples(model, dtheta: float, kin: Kinematics, mode: float) -> Couples:
    """The couples of the viscous friction (Table 1's and ``viscous``) and of the
    constant dry friction (``coulomb``, sliding in direction ``mode``) of an analytic
    model at rate θ̇ [rad/s] (:class:`Couples`)."""
    p = model.effective_params
    jac = _jacobians(kin)
    out = Couples()
    coef = {"column_pivot": p.c3, "shaft_pin": p.c2, "motor_pivot": p.c1}
    for where, c in model.viscous:
        coef[where] = coef.get(where, 0.0) + c
    for where, c in coef.items():
        out = _add(out, where, -c * jac[where] * dtheta)
    for where, level in model.coulomb:
        out = _add(out, where, -math.copysign(level, mode * jac[where]))
    return out


def sliding(model, theta: float, dtheta: float, kin: Kinematics, M: float, Q: float, cap: float, mode: int
            ) -> tuple[float, list[float]]:
    """θ̈ [rad/s²] and the ``load_friction`` levels [N m] of an analytic model sliding in
    direction ``mode`` (±1), solved together (exactly: each level is arm times the norm of
    a force affine in θ̈ and in the levels, a quadratic for one effect; several are solved
    in turn until they settle).

    Args:
        model: the ``analytic.Model`` (its ``load_friction``, ``coulomb``, ``viscous``,
            payloads, tilt and parameters).
        theta, dtheta: the state.  kin: the loop closure at θ.
        M: the generalized inertia [kg m²].
        Q: every generalized force but dry friction and stops [N m].
        cap: the capacity of the constant dry friction (``coulomb``) [N m].
        mode: the sliding direction.
    """
    p = model.effective_params
    jac = _jacobians(kin)
    base = couples(model, dtheta, kin, mode)
    loads = model.load_friction
    levels = [0.0] * len(loads)

    def solve(levels):
        cp = base
        for (where, _), lv in zip(loads, levels):
            cp = _add(cp, where, -math.copysign(lv, mode * jac[where]))
        x = (Q - mode * (cap + sum(lv * abs(jac[w]) for (w, _), lv in zip(loads, levels)))) / M
        return x, pin_forces(p, model.payloads, model.base_tilt, theta, dtheta, x, kin, cp)

    for _ in range(100):
        before = list(levels)
        for k, (where, arm) in enumerate(loads):
            p0 = solve(levels[:k] + [0.0] + levels[k + 1:])[1][where]
            q = solve(levels[:k] + [1.0] + levels[k + 1:])[1][where] - p0
            levels[k] = _level(arm, p0, q)
        if len(loads) == 1 or max(abs(a - b) for a, b in zip(levels, before)) <= 1e-14 * max(levels + [1e-300]):
            break
    return solve(levels)[0], levels


def stuck_capacity(model, theta: float, kin: Kinematics, Q: float) -> float:
    """The capacity Σ level |J| [N m] of the ``load_friction`` of an analytic model at
    rest (θ̇ = θ̈ = 0) holding the generalized force Q [N m]: each pin's reaction with the
    holding couples in it. Where several dry frictions hold together, each is taken to
    hold its share of Q in proportion to its capacity (MuJoCo's solver splits a stuck
    load its own way; a single dry friction, the usual case, holds all of it)."""
    p = model.effective_params
    jac = _jacobians(kin)
    coulomb = [(w, lv * abs(jac[w])) for w, lv in model.coulomb]
    loads = model.load_friction
    caps = [0.0] * len(loads)
    for _ in range(100):
        total = sum(c for _, c in coulomb) + sum(caps)
        couples = Couples()
        for where, c in coulomb + [(w, c) for (w, _), c in zip(loads, caps)]:
            if total > 0 and jac[where] != 0:
                couples = _add(couples, where, -Q * c / total / jac[where])
        R = pin_forces(p, model.payloads, model.base_tilt, theta, 0.0, 0.0, kin, couples)
        new = [arm * float(np.linalg.norm(R[w])) * abs(jac[w]) for w, arm in loads]
        if max(abs(a - b) for a, b in zip(new, caps)) <= 1e-14 * max(new + [1e-300]):
            return sum(new)
        caps = new
    return sum(caps)
