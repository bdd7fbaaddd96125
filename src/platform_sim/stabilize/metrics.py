"""What the camera sees: rate attenuation, residual angle, image blur, force (§9).

The §9 metrics are taken over the whole run, the start included. At t = 0 the platform
is at rest relative to the base, so the camera starts with the base's rate, and the
controller's first correction of it weighs in the whole-run rate RMS of a short run.
The same metrics after :data:`SETTLE_S` are given under ``steady``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

CAMERA_FPS = 30.0
"""Frame rate of the camera [1/s] (§9)."""
EXPOSURE_S = 10e-3
"""Exposure time of a frame [s] (§9)."""
BASE_RATE_FLOOR_DPS = 1e-6
"""Below this base rate RMS [°/s] (a still base) the attenuation is undefined (null)."""
SETTLE_S = 0.25
"""Start of the ``steady`` metrics [s]: after the start transient."""
FOCAL_PX = 600.0
"""Focal length [px] (§9): an angle δ [rad] sweeps f · tan δ ≈ f δ pixels."""


class Blur(NamedTuple):
    """Blur of each frame: its exposure start [s], shape (nframe,), and blur [px]."""

    t: np.ndarray
    px: np.ndarray


def frame_blur(t: np.ndarray, phi: np.ndarray) -> Blur:
    """The angle φ sweeps during each exposure, in pixels at the image centre.

    Frames start at j / 30 s. A frame counts if its exposure [t_j, t_j + 10 ms] lies within
    the samples. The sweep is max − min of φ over the exposure, with φ interpolated
    linearly at the exposure's ends.

    Args:
        t: sample times [s], shape (n,), increasing.
        phi: camera angle [rad], shape (n,).
    """
    starts = np.arange(0.0, t[-1] - EXPOSURE_S + 1e-12, 1.0 / CAMERA_FPS)
    px = np.empty(starts.size)
    for j, t0 in enumerate(starts):
        t1 = t0 + EXPOSURE_S
        inner = (t > t0) & (t < t1)
        seg = np.concatenate([np.interp([t0, t1], t, phi), phi[inner]])
        px[j] = FOCAL_PX * math.tan(float(seg.max() - seg.min()))
    return Blur(starts, px)


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def metrics(t, psi_dot, phi, phi_dot, force, saturated, phi_ref: float) -> dict:
    """The §9 metrics over the whole run, with the same after SETTLE_S under ``steady``
    (absent when the run is not longer than SETTLE_S)."""
    out = _metrics(t, psi_dot, phi, phi_dot, force, saturated, phi_ref)
    t = np.asarray(t)
    late = t >= SETTLE_S
    if np.count_nonzero(late) > 1 and t[-1] - SETTLE_S > EXPOSURE_S:
        out["steady"] = {"from_s": SETTLE_S, **_metrics(*(np.asarray(x)[late] - (SETTLE_S if i == 0 else 0)
                                                       for i, x in enumerate((t, psi_dot, phi, phi_dot, force, saturated))),
                                                       phi_ref)}
    return out


def _metrics(t, psi_dot, phi, phi_dot, force, saturated, phi_ref: float) -> dict:
    """The §9 metrics of one plant's run (arrays of shape (n,), SI).

    Returns:
        base_rate_rms_dps, platform_rate_rms_dps [°/s], attenuation_rate (platform over
        base, inertial rates), platform_angle_rms_deg (φ − φ_ref [°]), blur_px_p95 (95th
        percentile over the frames [px]), blur_px_max, frames, force_rms_n,
        force_peak_n [N], saturated_fraction (of the control periods).
    """
    base = _rms(np.degrees(psi_dot))
    plat = _rms(np.degrees(phi_dot))
    blur = frame_blur(np.asarray(t), np.asarray(phi))
    return {
        "base_rate_rms_dps": base,
        "platform_rate_rms_dps": plat,
        "attenuation_rate": plat / base if base > BASE_RATE_FLOOR_DPS else None,
        "platform_angle_rms_deg": _rms(np.degrees(np.asarray(phi) - phi_ref)),
        "blur_px_p95": float(np.percentile(blur.px, 95)) if blur.px.size else None,
        "blur_px_max": float(blur.px.max()) if blur.px.size else None,
        "frames": int(blur.px.size),
        "force_rms_n": _rms(force),
        "force_peak_n": float(np.abs(force).max()),
        "saturated_fraction": float(np.mean(saturated)),
    }
