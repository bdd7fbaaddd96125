"""Kinematics of the spatial platform (docs/conventions.md §10).

The platform turns on a ball at A = (0, 0, a). Leg i (i = 0, 1, 2) sits at azimuth
γ_i = 90° + 120° i, with radial r_i = (cos γ_i, sin γ_i, 0) and tangential t_i = z × r_i;
its plane is vertical with outward direction o_i = cos β r_i + sin β t_i. Its pin on the
platform is B_i = A + R b r_i, its motor pivot D_i = A + b r_i + (e − b) o_i + (d − a) z,
a universal joint: ``pan_i`` about the vertical through D_i turns o_i into o_i', then
``tilt_i`` (the angle α_i) about o_i' × z. The motor body's centre of mass is
C_i = D_i + c (cos α_i o_i' + sin α_i z), the shaft's axis u_i = −sin α_i o_i' + cos α_i z,
and B_i = C_i + S_i u_i.

Inverse kinematics is closed form per leg, from p_i = B_i − D_i: the pan puts p_i in the
turned leg plane (its horizontal part points along −o_i'), and then, with the in-plane
coordinates (h, v) = (−|p_i,horizontal|, p_i,z), exactly the planar relations of §1 hold:
S² = h² + v² − c² = |p_i|² − c² and α = atan2(v, h) − atan2(S, c).

Angular velocities ω are world-frame here unless a name says ``body``. Arrays have any
leading shape; the leg index is the axis just before the vector axis.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from ..errors import InputError
from ..kinematics import LoopClosureError
from ..params import DEG
from . import rotations as rot
from .params import SPATIAL, SpatialParams

N_LEGS = 3
AZIMUTHS = tuple(math.radians(90.0 + 120.0 * i) for i in range(N_LEGS))
"""γ_i [rad]: leg 0 on +y."""
WORKSPACE_TILT = 13.0 * DEG
"""The tilt of the conditioning figures (the planar mechanism limit) [rad]."""
WORKSPACE_YAW = 10.0 * DEG
"""The |yaw| of the conditioning figures [rad]."""


class Legs(NamedTuple):
    """The fixed geometry, one row per leg, each shape (3, 3) [m or unit vectors].

    Attributes:
        r, t: radial and tangential unit vectors.
        o: the leg plane's outward direction at pan 0; n = z × o (horizontal, across).
        pin: B_i − A on the platform at home (b r_i, platform frame) [m].
        D: the motor pivots [m].
        A: the ball's centre, shape (3,) [m].
    """

    r: np.ndarray
    t: np.ndarray
    o: np.ndarray
    n: np.ndarray
    pin: np.ndarray
    D: np.ndarray
    A: np.ndarray


@functools.lru_cache(maxsize=32)
def legs(sp: SpatialParams = SPATIAL) -> Legs:
    """The geometry of the three legs for these parameters (cached: the arrays are
    shared, do not modify them)."""
    p = sp.planar
    g = np.array(AZIMUTHS)
    r = np.stack([np.cos(g), np.sin(g), np.zeros(3)], -1)
    t = rot.cross(rot.Z, r)
    o = math.cos(sp.beta) * r + math.sin(sp.beta) * t
    n = rot.cross(rot.Z, o)
    A = np.array([0.0, 0.0, p.a])
    D = A + p.b * r + (p.e - p.b) * o + (p.d - p.a) * rot.Z
    return Legs(r, t, o, n, p.b * r, D, A)


class LegCoordinates(NamedTuple):
    """The joint values of the three legs, each shape (..., 3).

    Attributes:
        pan: the universal joint's vertical axis [rad] (0 at home).
        alpha: the motor body's tilt α [rad] (as the planar α).
        S: the stroke C→B along the shaft [m].
    """

    pan: np.ndarray
    alpha: np.ndarray
    S: np.ndarray


def pin_vectors(R, sp: SpatialParams = SPATIAL, geo: Legs | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(p_i = B_i − D_i, ρ_i = B_i − A), each shape (..., 3, 3) [m], at the orientation R."""
    geo = legs(sp) if geo is None else geo
    R = np.asarray(R, dtype=float)
    rho = geo.pin @ np.swapaxes(R, -1, -2)  # R b r_i per leg i (a matmul: einsum costs twice as much)
    return geo.A + rho - geo.D, rho


def _in_plane(pv, geo: Legs) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(p·o, p·n, ρ_h = |horizontal part|, p_z) per leg."""
    po = np.einsum("...ik,ik->...i", pv, geo.o)
    pn = np.einsum("...ik,ik->...i", pv, geo.n)
    return po, pn, np.hypot(pv[..., 0], pv[..., 1]), pv[..., 2]


def _check(p2, rho_h, c: float) -> None:
    if not (np.all(p2 > c * c) and np.all(rho_h > 0)):
        raise LoopClosureError("the legs cannot close at this orientation: a pin is within c of its motor pivot "
                               "or straight above it")


def inverse(R, sp: SpatialParams = SPATIAL) -> LegCoordinates:
    """The closed-form inverse kinematics: the three legs' pan, α and S at orientation R.

    Raises:
        LoopClosureError: a leg cannot reach its pin (|B_i − D_i| ≤ c, or B_i above D_i).
    """
    geo = legs(sp)
    pv, _ = pin_vectors(R, sp, geo)
    po, pn, rho_h, pz = _in_plane(pv, geo)
    p2 = np.sum(pv * pv, -1)
    c = sp.planar.c
    _check(p2, rho_h, c)
    S = np.sqrt(p2 - c * c)
    alpha = np.arctan2(pz, -rho_h) - np.arctan2(S, c)
    return LegCoordinates(np.arctan2(-pn, -po), alpha, S)


def leg_motion(pv, dp, ddp, sp: SpatialParams = SPATIAL):
    """The leg coordinates and their first two time derivatives from the pin's motion.

    Args:
        pv, dp, ddp: p_i = B_i − D_i and its first two time derivatives, each
            shape (..., 3, 3) [m, m/s, m/s²].
        sp: parameters.

    Returns:
        (q, q̇, q̈): three :class:`LegCoordinates` (each field shape (..., 3)).

    The pan is atan2 of the horizontal part, the stroke S = sqrt(|p|² − c²), and
    α = φ − ψ with φ = atan2(p_z, −ρ_h) and ψ = atan2(S, c); each is differentiated
    as a function of scalars (ρ_h, p_z, S) whose own derivatives are explicit.
    """
    geo = legs(sp)
    c = sp.planar.c
    po, pn, rho_h, pz = _in_plane(pv, geo)
    dpo, dpn, _, dpz = _in_plane(dp, geo)
    ddpo, ddpn, _, ddpz = _in_plane(ddp, geo)
    p2 = po * po + pn * pn + pz * pz
    _check(p2, rho_h, c)
    # pan = atan2(−pn, −po): a turn of the horizontal vector (po, pn).
    r2 = rho_h * rho_h
    cross = po * dpn - pn * dpo
    dpan = cross / r2
    d_r2 = 2 * (po * dpo + pn * dpn)
    ddpan = (po * ddpn - pn * ddpo) / r2 - cross * d_r2 / (r2 * r2)
    # ρ_h and its derivatives.
    drho = (po * dpo + pn * dpn) / rho_h
    ddrho = (dpo * dpo + dpn * dpn + po * ddpo + pn * ddpn - drho * drho) / rho_h
    # S² = |p|² − c².
    S = np.sqrt(p2 - c * c)
    pdp = po * dpo + pn * dpn + pz * dpz
    dS = pdp / S
    ddS = (dpo * dpo + dpn * dpn + dpz * dpz + po * ddpo + pn * ddpn + pz * ddpz - dS * dS) / S
    # φ = atan2(v, h) with h = −ρ_h, v = p_z; |(h, v)|² = p2.
    h, dh, ddh = -rho_h, -drho, -ddrho
    num = h * dpz - pz * dh
    dphi = num / p2
    dphi2 = (h * ddpz - pz * ddh) / p2 - num * (2 * pdp) / (p2 * p2)
    # ψ = atan2(S, c); c² + S² = p2.
    dpsi = c * dS / p2
    ddpsi = c * ddS / p2 - c * dS * (2 * pdp) / (p2 * p2)
    alpha = np.arctan2(pz, h) - np.arctan2(S, c)
    q = LegCoordinates(np.arctan2(-pn, -po), alpha, S)
    return q, LegCoordinates(dpan, dphi - dpsi, dS), LegCoordinates(ddpan, dphi2 - ddpsi, ddS)


def leg_jacobian(R, sp: SpatialParams = SPATIAL) -> np.ndarray:
    """∂(pan_i, α_i, S_i)/∂ω, shape (..., 3 legs, 3 coordinates, 3) [1, 1, m per rad/s].

    ω is the world-frame angular velocity; Ḃ_i = ω × ρ_i. Each column is the leg's
    response to a unit turn about a world axis (:func:`leg_motion` with ṗ = e_k × ρ_i).
    """
    pv, rho = pin_vectors(R, sp)
    cols = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        dp = rot.cross(e, rho)
        _, dq, _ = leg_motion(pv, dp, np.zeros_like(pv), sp)
        cols.append(np.stack(dq, -1))
    return np.stack(cols, -1)


def actuator_jacobian(R, sp: SpatialParams = SPATIAL) -> np.ndarray:
    """J_S with Ṡ = J_S ω (ω world-frame), shape (..., 3, 3) [m/rad].

    From S_i² = |B_i − D_i|² − c²: Ṡ_i = p_i·(ω × ρ_i) / S_i = ω·(ρ_i × p_i) / S_i. The
    motor forces act on the platform as the moment J_Sᵀ F (world axes).
    """
    pv, rho = pin_vectors(R, sp)
    S = np.sqrt(np.sum(pv * pv, -1) - sp.planar.c ** 2)
    return rot.cross(rho, pv) / S[..., None]


def inverse_condition(R, sp: SpatialParams = SPATIAL) -> np.ndarray:
    """1/cond(J_S) = σ_min/σ_max, in [0, 1]; 0 at a singularity."""
    s = np.linalg.svd(actuator_jacobian(R, sp), compute_uv=False)
    return s[..., -1] / s[..., 0]


def points(R, sp: SpatialParams = SPATIAL) -> dict[str, np.ndarray]:
    """World positions [m]: ``A`` (3,), and per leg (..., 3, 3) ``B``, ``D``, ``C``,
    ``shaft_com``; the unit vectors ``u`` (shaft axis) and ``o_turned`` (o_i')."""
    geo = legs(sp)
    q = inverse(R, sp)
    pv, rho = pin_vectors(R, sp, geo)
    cp, spn = np.cos(q.pan)[..., None], np.sin(q.pan)[..., None]
    o_t = cp * geo.o + spn * geo.n
    ca, sa = np.cos(q.alpha)[..., None], np.sin(q.alpha)[..., None]
    C = geo.D + sp.planar.c * (ca * o_t + sa * rot.Z)
    u = -sa * o_t + ca * rot.Z
    S0 = rest_length(sp)
    return {"A": geo.A, "B": geo.A + rho, "D": np.broadcast_to(geo.D, C.shape), "C": C,
            "shaft_com": C + (q.S - S0)[..., None] * u, "u": u, "o_turned": o_t}


@functools.lru_cache(maxsize=32)
def rest_length(sp: SpatialParams = SPATIAL) -> float:
    """S0, every leg's stroke at home (the planar S(0)) [m]."""
    return float(inverse(np.eye(3), sp).S[0])


def forward(S, sp: SpatialParams = SPATIAL, R0=None, *, tol: float = 1e-14, max_iter: int = 30):
    """The orientation whose strokes are S (forward kinematics), by Newton from R0.

    Each step solves J_S δ = S − S(R) for a world rotation vector δ and sets
    R ← exp([δ]×) R, so R stays a rotation.

    Args:
        S: the three strokes [m], shape (3,).
        sp: parameters.
        R0: the start (default home, R = I).
        tol: stop when max |S − S(R)| ≤ tol [m].
        max_iter: most Newton steps.

    Returns:
        (R, iterations).

    Raises:
        InputError: Newton did not converge (a singular J_S, or strokes out of reach).
    """
    target = np.asarray(S, dtype=float)
    R = np.eye(3) if R0 is None else np.asarray(R0, dtype=float).copy()
    for it in range(max_iter + 1):
        try:
            err = target - inverse(R, sp).S
        except LoopClosureError:
            break
        if np.max(np.abs(err)) <= tol:
            return R, it
        try:
            delta = np.linalg.solve(actuator_jacobian(R, sp), err)
        except np.linalg.LinAlgError:
            break
        R = rot.exp_map(delta) @ R
    raise InputError(f"forward kinematics did not converge from the start for strokes {target.tolist()} m")


def conditioning_map(sp: SpatialParams = SPATIAL, tilt_max: float = WORKSPACE_TILT,
                     yaw_max: float = WORKSPACE_YAW, n_tilt: int = 27, n_yaw: int = 41,
                     n_azimuth: int = 72) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The worst 1/cond(J_S) over the tilt direction, on a grid of tilt and yaw.

    The orientations are :func:`rotations.tilted`: Rz(yaw) times a turn by the tilt
    about a horizontal axis, whose azimuth runs over the full circle.

    Returns:
        (tilt [rad] shape (n_tilt,), yaw [rad] shape (n_yaw,), worst 1/cond shape
        (n_tilt, n_yaw)).
    """
    tilt = np.linspace(0.0, tilt_max, n_tilt)
    yaw = np.linspace(-yaw_max, yaw_max, n_yaw)
    az = np.linspace(0.0, 2 * math.pi, n_azimuth, endpoint=False)
    T, Y, Az = np.meshgrid(tilt, yaw, az, indexing="ij")
    inv = inverse_condition(rot.tilted(T, Az, Y), sp)
    return tilt, yaw, inv.min(axis=-1)


def worst_inverse_condition(sp: SpatialParams = SPATIAL, tilt_max: float = WORKSPACE_TILT,
                            yaw_max: float = WORKSPACE_YAW) -> tuple[float, np.ndarray]:
    """The smallest 1/cond(J_S) over tilt ≤ tilt_max (any direction) and |yaw| ≤ yaw_max.

    A grid (:func:`conditioning_map`) finds the worst cell; a bounded local search from
    there refines it.

    Returns:
        (1/cond, (tilt, azimuth, yaw) where it occurs [rad]).
    """
    from scipy.optimize import minimize

    tilt = np.linspace(0.0, tilt_max, 14)
    yaw = np.linspace(-yaw_max, yaw_max, 21)
    az = np.linspace(0.0, 2 * math.pi, 72, endpoint=False)
    T, Y, Az = np.meshgrid(tilt, yaw, az, indexing="ij")
    inv = inverse_condition(rot.tilted(T, Az, Y), sp)
    k = np.unravel_index(np.argmin(inv), inv.shape)
    x0 = np.array([T[k], Az[k], Y[k]])

    def f(x):
        return float(inverse_condition(rot.tilted(x[0], x[1], x[2]), sp))

    res = minimize(f, x0, method="L-BFGS-B",
                   bounds=[(0.0, tilt_max), (x0[1] - 0.2, x0[1] + 0.2), (-yaw_max, yaw_max)])
    best = (res.fun, res.x) if res.fun < inv[k] else (float(inv[k]), x0)
    return float(best[0]), np.asarray(best[1])


def yaw_singularity(sp: SpatialParams = SPATIAL, lo: float = 0.0, hi: float = 60.0 * DEG) -> float:
    """The smallest positive pure yaw [rad] in (lo, hi] at which J_S is singular.

    J_S is singular where det J_S changes sign; the first sign change on a 0.5° grid is
    refined by Brent's method.
    """
    from scipy.optimize import brentq

    def det(y):
        return float(np.linalg.det(actuator_jacobian(rot.rot_z(y), sp)))

    grid = np.arange(lo, hi + 1e-12, 0.5 * DEG)
    vals = [det(y) for y in grid]
    for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]):
        if fa == 0:
            return float(a)
        if fa * fb < 0:
            return float(brentq(det, a, b, xtol=1e-14))
    raise InputError(f"no yaw singularity between {math.degrees(lo):g} and {math.degrees(hi):g} deg")
