"""Where a spatial run stops (docs/conventions.md §10), for the MuJoCo runner and the
analytic model alike.

A run lasts ``T_END`` and stops early, at the last sample before any of: the tilt reaches
25°, |yaw| reaches 30°, a stroke leaves [40, 80] mm, or 1/cond(J_S) falls to 0.02.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from . import kinematics as kin
from . import rotations as rot
from .params import SpatialParams

T_END = 0.3
"""Length of a standard run [s]."""
TILT_STOP = math.radians(25.0)
"""Tilt (the normal's angle from the vertical) at which a run stops [rad]."""
YAW_STOP = math.radians(30.0)
"""|yaw| at which a run stops [rad]."""
STROKE_RANGE = (0.040, 0.080)
"""The strokes' range [m]; a run stops when one leaves it."""
INV_COND_STOP = 0.02
"""1/cond(J_S) at which a run stops (near a singularity)."""
REASONS = ("tilt", "yaw", "stroke", "conditioning")


def margins(R: np.ndarray, S: np.ndarray, sp: SpatialParams, *, bound: bool = False) -> np.ndarray:
    """How far each condition is from stopping, positive while the run goes on.

    Args:
        R: orientations, shape (n, 3, 3).  S: strokes [m], shape (n, 3).
        bound: where a lower bound of 1/cond(J_S) already clears its stop, give the
            conditioning's margin from that bound instead of the exact value (an SVD per
            sample, otherwise the runner's largest cost). The bound is |det J_S| / ‖J_S‖_F³
            ≤ σ_min/σ_max (σ_min = det/(σ_max σ_mid) ≥ det/σ_max³, σ_max ≤ ‖J_S‖_F); where
            it does not clear the stop the exact value is used, so the signs, and so where
            and why a run stops, are the same.

    Returns:
        Shape (n, 4), in the order of :data:`REASONS` (angles in rad, strokes in m).
    """
    _, _, yaw = rot.to_euler(R)
    lo, hi = STROKE_RANGE
    stroke = np.minimum(S.min(axis=-1) - lo, hi - S.max(axis=-1))
    if bound:
        J = kin.actuator_jacobian(R, sp)
        det = np.abs(np.sum(J[..., 0, :] * rot.cross(J[..., 1, :], J[..., 2, :]), -1))
        inv_cond = det / np.sum(J * J, axis=(-2, -1)) ** 1.5
        low = inv_cond <= INV_COND_STOP
        if np.any(low):
            inv_cond[low] = kin.inverse_condition(R[low], sp)
    else:
        inv_cond = kin.inverse_condition(R, sp)
    return np.stack([TILT_STOP - rot.tilt(R), YAW_STOP - np.abs(yaw), stroke, inv_cond - INV_COND_STOP], -1)


def first_stop(R: np.ndarray, S: np.ndarray, sp: SpatialParams) -> tuple[int | None, str | None]:
    """(index of the first sample where a condition is reached, its reason), or (None, None)."""
    m = margins(R, S, sp, bound=True)
    bad = np.any(m <= 0, axis=-1)
    if not np.any(bad):
        return None, None
    i = int(np.argmax(bad))
    return i, REASONS[int(np.argmin(m[i]))]


def events(sp: SpatialParams, strokes: Callable[[np.ndarray], np.ndarray]) -> list[Callable]:
    """``solve_ivp`` terminal events for the analytic state y = (q, ω), one per reason.

    Args:
        sp: parameters.
        strokes: the strokes [m], shape (3,), at a quaternion, shape (4,).
    """
    def make(k: int):
        def ev(t, y, *args):
            R = rot.quat_to_matrix(y[:4])[None]
            return float(margins(R, strokes(y[:4])[None], sp)[0, k])
        ev.terminal, ev.direction = True, -1
        return ev

    return [make(k) for k in range(len(REASONS))]


def describe(reason: str | None, t: float) -> str:
    """One phrase for metrics and reports."""
    text = {"tilt": "tilt reached 25 deg", "yaw": "|yaw| reached 30 deg",
            "stroke": "a stroke left [40, 80] mm", "conditioning": "1/cond(J_S) fell to 0.02"}
    return f"ran to t = {t:.4g} s" if reason is None else f"{text[reason]} after t = {t:.4g} s"

