"""Closed-form kinematics of the loop O-A-B-C-D (paper §2, eqs. 1-12).

All functions take θ [rad] as a float or an array of any shape and return arrays of the
same shape. Derivatives are with respect to θ, so that α̇ = α'(θ) θ̇ and Ṡ = S'(θ) θ̇.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .errors import InputError
from .params import Params

JOINTS = ("column_pivot", "motor_pivot", "shaft_slide", "shaft_pin")
"""The loop's joints, where effects can sit (docs/conventions.md §1, §7). The rates across
them are θ̇, α̇, Ṡ and θ̇ − α̇; ``shaft_pin`` is the loop closure at B."""


class LoopClosureError(InputError):
    """The loop cannot close at the requested platform angle."""


class Kinematics(NamedTuple):
    """S, α and their first two θ-derivatives at a set of platform angles.

    Attributes:
        S: shaft length C→B [m].
        alpha: motor body angle α [rad].
        dS, ddS: S'(θ) [m/rad], S''(θ) [m/rad²].
        dalpha, ddalpha: α'(θ) [-], α''(θ) [1/rad].
    """

    S: np.ndarray
    alpha: np.ndarray
    dS: np.ndarray
    ddS: np.ndarray
    dalpha: np.ndarray
    ddalpha: np.ndarray


def abc_terms(p: Params) -> tuple[float, float, float]:
    """The constants A, B, C of eqs. (5)-(7) [m²]."""
    A = p.e**2 - p.c**2 + (p.a - p.d) ** 2 + p.b**2
    return A, 2 * p.e * p.b, 2 * p.b * (p.a - p.d)


def shaft_length_squared(theta, p: Params) -> np.ndarray:
    """S² = A − B cos θ + C sin θ [m²] (eq. 8 before the square root)."""
    A, B, C = abc_terms(p)
    theta = np.asarray(theta, dtype=float)
    return A - B * np.cos(theta) + C * np.sin(theta)


def check_closes(theta, p: Params) -> None:
    """Raises LoopClosureError if S² ≤ 0 at any of the given angles."""
    s2 = shaft_length_squared(theta, p)
    bad = ~(s2 > 0)
    if np.any(bad):
        t = float(np.degrees(np.asarray(theta, dtype=float)[bad].flat[0]))
        raise LoopClosureError(
            f"the loop cannot close at theta = {t:g} deg: S^2 = A - B cos(theta) + C sin(theta) "
            f"= {float(s2[bad].flat[0]):.3g} m^2 is not positive"
        )


def shaft_length(theta, p: Params) -> np.ndarray:
    """S(θ) [m], eq. (9)."""
    check_closes(theta, p)
    return np.sqrt(shaft_length_squared(theta, p))


def rest_length(p: Params) -> float:
    """The shaft's rest length S0 = S(θ = 0) [m], where its centre of mass sits at C
    (docs/conventions.md §1; Table 1 omits it)."""
    return float(shaft_length(0.0, p))


def points(theta, p: Params) -> dict[str, np.ndarray]:
    """Positions of A, B, C, D and of the shaft's centre of mass, shape (..., 2) [m]."""
    theta = np.asarray(theta, dtype=float)
    k = evaluate(theta, p)
    ones = np.ones_like(theta)
    A = np.stack([0 * ones, p.a * ones], -1)
    D = np.stack([p.e * ones, p.d * ones], -1)
    B = A + p.b * np.stack([np.cos(theta), np.sin(theta)], -1)
    C = D + p.c * np.stack([np.cos(k.alpha), np.sin(k.alpha)], -1)
    u = np.stack([-np.sin(k.alpha), np.cos(k.alpha)], -1)
    shaft_com = C + (k.S - rest_length(p))[..., None] * u
    return {"A": A, "B": B, "C": C, "D": D, "shaft_com": shaft_com, "shaft_tip": C + k.S[..., None] * u}


def loop_residual(theta, alpha, S, p: Params) -> np.ndarray:
    """Loop-closure residual (A + AB) − (D + DC + CB), shape (..., 2) [m] (eqs. 3-4)."""
    theta, alpha, S = (np.asarray(x, dtype=float) for x in (theta, alpha, S))
    rx = p.b * np.cos(theta) - (p.e + p.c * np.cos(alpha) - S * np.sin(alpha))
    ry = p.a + p.b * np.sin(theta) - (p.d + p.c * np.sin(alpha) + S * np.cos(alpha))
    return np.stack([rx, ry], -1)


def evaluate(theta, p: Params) -> Kinematics:
    """S, α and their θ-derivatives in closed form.

    With Δ = B − D and r² = |Δ|² = c² + S², α = atan2(Δy, Δx) − atan2(S, c). Writing
    N = b (Δx cos θ + Δy sin θ), one has (r²)' = 2N' and atan2(Δy, Δx)' = N / r², which
    gives the second derivatives without finite differences.
    """
    theta = np.asarray(theta, dtype=float)
    S = shaft_length(theta, p)
    ct, st = np.cos(theta), np.sin(theta)
    dx = p.b * ct - p.e
    dy = p.a - p.d + p.b * st
    r2 = dx * dx + dy * dy
    alpha = np.arctan2(dy, dx) - np.arctan2(S, p.c)

    N = p.b * (p.b - p.e * ct + (p.a - p.d) * st)
    dN = p.b * (p.e * st + (p.a - p.d) * ct)  # = S S'
    ddN = p.b * (p.e * ct - (p.a - p.d) * st)
    dS = dN / S
    ddS = (ddN - dS * dS) / S
    dphi = N / r2
    ddphi = dN * (r2 - 2 * N) / r2**2
    dpsi = p.c * dS / r2
    ddpsi = p.c * (ddS * r2 - 2 * dS * dN) / r2**2
    return Kinematics(S, alpha, dS, ddS, dphi - dpsi, ddphi - ddpsi)
