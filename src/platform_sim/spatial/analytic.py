"""The analytic model of the spatial platform in minimal coordinates (docs/conventions.md §10).

The state is y = (q, ω): the platform's orientation as a unit quaternion q = (w, x, y, z)
and its body-frame angular velocity ω [rad/s], seven numbers for three degrees of
freedom. Nothing here reads the MJCF: the legs' motion comes from the closed-form inverse
kinematics (:mod:`.kinematics`), and the equation of motion from d'Alembert's principle
with the legs' virtual displacements δq_i = J_i δφ (J_i the leg Jacobian):

    (I_p + Σ J_iᵀ M_i J_i) ω̇ = −ω × I_p ω − c3 ω − Σ J_iᵀ (M_i q̈_i⁰ + h_i + ∇U_i + D q̇_i − F_i e_S),

with, per leg, q_i = (pan, α, S) and the leg's own Lagrangian (derived by hand below,
symbolically in ``analytic/derive_spatial.py``):

    T_i = ½ M_pp paṅ² + ½ M_αα α̇² + m_sh c α̇ Ṡ + ½ m_sh Ṡ²,
    M_pp = m_m c² cos²α + J_m + m_sh (c cos α − s sin α)² + J_sh sin²α + J_ax cos²α,
    M_αα = m_m c² + J_m + J_sh + m_sh (s² + c²),   s = S − S0,
    U_i = g [m_m (d + c sin α) + m_sh (d + c sin α + s cos α)],
    D = diag(c1, c1, c4) (each universal-joint axis and the slide on its own rate).

h_i are the leg's velocity terms, q̈_i⁰ its acceleration at ω̇ = 0 (the second
derivative of the inverse kinematics), I_p = diag(J_p22, J_p22, 2 J_p22) and J_ax =
m_sh r²/2. The platform's centre of mass is at A, so gravity acts on the legs only. The
motor force F_i pushes the shaft along +u_i against the motor body: it does work on S_i
alone. With paṅ = 0 the leg's terms are those of the planar three-body model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import kinematics as kin
from . import rotations as rot
from .forces import Forces, controls
from .params import SPATIAL, SpatialParams

@dataclass(frozen=True)
class Model:
    """Which analytic model to integrate.

    Attributes:
        params: the mechanism's parameters (gravity and friction included).
    """

    params: SpatialParams = SPATIAL


class Terms(NamedTuple):
    """The equation of motion M ω̇ = f at one state (body frame).

    Attributes:
        M: generalized inertia, shape (3, 3) [kg m²].
        f: every generalized force but the inertial M ω̇, shape (3,) [N m].
        per_force: the moment of a unit force on each leg, J_Sᵀ in body axes,
            shape (3, 3) [m] (column i: leg i).
    """

    M: np.ndarray
    f: np.ndarray
    per_force: np.ndarray


def _platform_inertia(sp: SpatialParams) -> np.ndarray:
    J = sp.planar.J_p22
    return np.diag([J, J, 2 * J])


def leg_terms(q: kin.LegCoordinates, dq: kin.LegCoordinates, sp: SpatialParams):
    """The legs' mass matrices and every force but M q̈ and the motor force, per leg.

    Args:
        q, dq: the leg coordinates and their rates (fields shape (3,)).
        sp: parameters.

    Returns:
        (M, b): M shape (3, 3, 3) (leg, row, column), b shape (3, 3) (leg, coordinate):
        b = h(q, q̇) + ∇U(q) + D q̇ in the coordinates (pan, α, S).
    """
    p = sp.planar
    c, m_m, m_sh, J_m, J_sh, J_ax = p.c, p.m_m, p.m_sh, p.J_m22, p.J_sh22, sp.J_sh_axial
    s = q.S - kin.rest_length(sp)
    ca, sa = np.cos(q.alpha), np.sin(q.alpha)
    lever = c * ca - s * sa  # the shaft CoM's horizontal distance from the pan axis
    M_pp = m_m * c * c * ca * ca + J_m + m_sh * lever**2 + J_sh * sa * sa + J_ax * ca * ca
    dMpp_da = (-2 * m_m * c * c * ca * sa + 2 * m_sh * lever * (-c * sa - s * ca)
               + 2 * (J_sh - J_ax) * sa * ca)
    dMpp_dS = -2 * m_sh * lever * sa
    M_aa = m_m * c * c + J_m + J_sh + m_sh * (s * s + c * c)
    M = np.zeros((3, 3, 3))
    M[:, 0, 0], M[:, 1, 1], M[:, 2, 2] = M_pp, M_aa, m_sh
    M[:, 1, 2] = M[:, 2, 1] = m_sh * c
    w_p, w_a, w_S = dq.pan, dq.alpha, dq.S
    h = np.stack([
        (dMpp_da * w_a + dMpp_dS * w_S) * w_p,
        2 * m_sh * s * w_S * w_a - 0.5 * dMpp_da * w_p**2,
        -m_sh * s * w_a**2 - 0.5 * dMpp_dS * w_p**2,
    ], -1)
    gradU = p.g * np.stack([np.zeros_like(ca), m_m * c * ca + m_sh * lever, m_sh * ca], -1)
    damp = np.stack([p.c1 * w_p, p.c1 * w_a, p.c4 * w_S], -1)
    return M, h + gradU + damp


def legs_at(R: np.ndarray, omega_world: np.ndarray, sp: SpatialParams):
    """(q, q̇, q̈ at ω̇ = 0, J) of the legs for the platform's orientation and world
    angular velocity; J = ∂q̇/∂ω (world), shape (3 legs, 3 coordinates, 3 axes).

    One call of :func:`kinematics.leg_motion` on a batch of four pin motions: the
    actual one (ṗ = ω × ρ, p̈ = ω × ṗ at ω̇ = 0) and a unit turn about each world axis
    (ṗ = e_k × ρ), whose rates are J's columns.
    """
    pv, rho = kin.pin_vectors(R, sp)
    dp = rot.cross(omega_world, rho)
    units = rot.cross(_AXES, rho[None])  # (axis, leg, 3)
    dp_all = np.concatenate([dp[None], units])
    ddp_all = np.zeros_like(dp_all)
    ddp_all[0] = rot.cross(omega_world, dp)
    q, dq, ddq = kin.leg_motion(np.broadcast_to(pv, dp_all.shape), dp_all, ddp_all, sp)
    J = np.stack([x[1:] for x in dq], 1)  # (axis, coordinate, leg)
    first = kin.LegCoordinates(*(x[0] for x in q))
    return (first, kin.LegCoordinates(*(x[0] for x in dq)), kin.LegCoordinates(*(x[0] for x in ddq)),
            np.transpose(J, (2, 1, 0)))


_AXES = np.eye(3)[:, None, :]


def terms(R: np.ndarray, omega_body: np.ndarray, model: Model = Model()) -> Terms:
    """M and f of M ω̇ = f + J_Sᵀ F at orientation R and body angular velocity ω."""
    sp = model.params
    R = np.asarray(R, dtype=float)
    w = np.asarray(omega_body, dtype=float)
    q, dq, ddq0, Jw = legs_at(R, R @ w, sp)
    Jb = Jw @ R  # q̇ = J_world R ω_body
    Ml, bl = leg_terms(q, dq, sp)
    Ip = _platform_inertia(sp)
    M = Ip + np.einsum("lci,lcd,ldj->ij", Jb, Ml, Jb)
    gen = np.einsum("lcd,ld->lc", Ml, np.stack(ddq0, -1)) + bl
    f = -rot.cross(w, Ip @ w) - sp.planar.c3 * w - np.einsum("lci,lc->i", Jb, gen)
    return Terms(M, f, Jb[:, 2, :].T)


def angular_acceleration(R, omega_body, F, model: Model = Model()) -> np.ndarray:
    """ω̇ (body frame) [rad/s²] under the motor forces F [N], shape (3,)."""
    T = terms(R, omega_body, model)
    return np.linalg.solve(T.M, T.f + T.per_force @ np.asarray(F, dtype=float))


def rhs(t: float, y: np.ndarray, model: Model = Model(), force: Forces = 0.0) -> np.ndarray:
    """dy/dt for y = (q, ω), ready for ``solve_ivp``; ``force`` as :mod:`.forces` accepts."""
    q, w = y[:4], y[4:]
    R = rot.quat_to_matrix(q)
    dw = angular_acceleration(R, w, controls(force, t), model)
    return np.concatenate([rot.quat_rate(q, w), dw])


def potential(R, model: Model = Model()) -> np.ndarray:
    """The legs' potential energy [J] (zero level z = 0; the platform's CoM is fixed)."""
    p = model.params.planar
    pts = kin.points(R, model.params)
    return p.g * (p.m_m * pts["C"][..., 2].sum(-1) + p.m_sh * pts["shaft_com"][..., 2].sum(-1))


def energy(R, omega_body, model: Model = Model()) -> float:
    """Kinetic plus potential energy [J] at one state."""
    T = terms(R, omega_body, model)
    w = np.asarray(omega_body, dtype=float)
    return float(0.5 * w @ T.M @ w + potential(R, model))


def gravity_moment(R, model: Model = Model()) -> np.ndarray:
    """Gravity's moment on the platform at rest, world axes [N m], shape (3,)."""
    R = np.asarray(R, dtype=float)
    T = terms(R, np.zeros(3), model)
    return R @ (T.f)


def holding_forces(R, model: Model = Model()) -> np.ndarray:
    """The forces F [N] that hold the platform at rest at R (J_Sᵀ F = −gravity's moment)."""
    R = np.asarray(R, dtype=float)
    T = terms(R, np.zeros(3), model)
    return np.linalg.solve(T.per_force, -T.f)
