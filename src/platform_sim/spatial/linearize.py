"""The spatial analytic model linearized about an equilibrium orientation (for controller design).

State δx = (φ, ω): φ the rotation vector of R R*ᵀ (world axes) [rad], ω the body angular
velocity [rad/s]; input δF = F − F* [N], F* the forces that hold R* at rest. About home
(R* = I) the model is δẋ = A δx + B δF with A = [[0, I], [K, C]] and B = [[0], [M⁻¹ J_Sᵀ]];
K and C are fourth-order central differences of the analytic angular acceleration (step
1e-4 rad and rad/s: truncation of order h⁴, round-off about 1e-12 of the largest entry);
B is exact, M⁻¹ J_Sᵀ, since ω̇ is affine in F.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import analytic
from . import rotations as rot

STEP = 1e-4
"""Central-difference step in φ [rad] and ω [rad/s]."""


class StateSpace(NamedTuple):
    """δẋ = A δx + B δF about (R*, ω = 0, F*).

    Attributes:
        A: shape (6, 6); state (φ [rad], ω [rad/s]).
        B: shape (6, 3) [rad/(N s²)]; input δF [N].
        R_star: the equilibrium orientation, shape (3, 3).
        F_star: the holding forces [N], shape (3,).
        eigenvalues: of A [1/s], shape (6,), complex, sorted by real part.
        yaw_rate: the real eigenvalue of the mode that turns about z [1/s] (> 0: yaw
            runs off under the constant forces F*).
        tilt_real_max: the largest real part among the modes that tilt [1/s] (< 0:
            tilt settles).
    """

    A: np.ndarray
    B: np.ndarray
    R_star: np.ndarray
    F_star: np.ndarray
    eigenvalues: np.ndarray
    yaw_rate: float
    tilt_real_max: float


def linearize(R_star=None, model: analytic.Model = analytic.Model()) -> StateSpace:
    """The linear model of the analytic spatial model about R* (default home)."""
    R_star = np.eye(3) if R_star is None else np.asarray(R_star, dtype=float)
    F_star = analytic.holding_forces(R_star, model)

    def acc(phi, w, F):
        return analytic.angular_acceleration(rot.exp_map(phi) @ R_star, w, F, model)

    def d(f, k):
        e = np.zeros(3)
        e[k] = STEP
        return (8 * (f(e) - f(-e)) - (f(2 * e) - f(-2 * e))) / (12 * STEP)

    zero = np.zeros(3)
    A = np.zeros((6, 6))
    A[:3, 3:] = R_star  # φ̇ = R ω_body at the equilibrium (φ is in world axes)
    for k in range(3):
        A[3:, k] = d(lambda e: acc(e, zero, F_star), k)
        A[3:, 3 + k] = d(lambda e: acc(zero, e, F_star), k)
    T = analytic.terms(R_star, zero, model)
    B = np.zeros((6, 3))
    B[3:] = np.linalg.solve(T.M, T.per_force)
    w, v = np.linalg.eig(A)
    order = np.argsort(w.real)
    w, v = w[order], v[:, order]
    # A mode turns about z when its rotation part lies along z (the 3-fold symmetry
    # decouples yaw from tilt at home).
    along_z = np.abs(v[2]) ** 2 / np.maximum(np.sum(np.abs(v[:3]) ** 2, axis=0), 1e-300)
    yaw_modes = along_z > 0.5
    yaw_rate = float(np.max(w[yaw_modes].real)) if np.any(yaw_modes) else float("nan")
    tilt_max = float(np.max(w[~yaw_modes].real)) if np.any(~yaw_modes) else float("nan")
    return StateSpace(A, B, R_star, F_star, w, yaw_rate, tilt_max)
