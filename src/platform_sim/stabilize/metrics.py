"""What the camera sees: rate attenuation, residual angle, image blur, force (§9).

The §9 metrics are taken over the whole run, the start included. At t = 0 the platform
is at rest relative to the base, so the camera starts with the base's rate, and the
controller's first correction of it weighs in the whole-run rate RMS of a short run.
The same metrics over the steady window are given under ``steady``: from :data:`SETTLE_S`
over the most whole periods of the base motion that the run holds (to the end if it is
not periodic). The goal figures are those (docs/stabilize.md §4), and a test checks that
doubling the run moves each by less than 2 %.

Two figures are added to §9's, because §9's own depend on accidents of the run:

- ``blur_px_p95_any_phase``: the 95th percentile of the blur over exposures starting at
  every sample of whole periods, so that their start phases are spread uniformly over
  the disturbance's period. §9's frames start at j/30 s, and the ``gait`` footfalls at
  k/4 s meet a frame start every 0.5 s: 2 of 30 frames, a share set by the two numbers,
  not by the controller.
- ``platform_angle_jitter_rms_deg``: the camera-angle error less its least-squares line
  in each :data:`JITTER_WINDOW_S` of the window (the remainder dropped). An integrated
  gyro's bias makes the absolute error grow as bias · t, and its noise makes it wander as
  a random walk (docs/stabilize.md §4), so the absolute error's RMS depends on the run's
  length; the jitter, over a fixed horizon, does not.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

CAMERA_FPS = 30.0
"""Frame rate of the camera [1/s] (§9)."""
EXPOSURE_S = 10e-3
"""Exposure time of a frame [s] (§9)."""
BASE_RATE_FLOOR_DPS = 1e-3
"""Below this base rate RMS [°/s] (a still base; the mechanism's reaction moves the driven
base by about 1e-6 of its own rate) the attenuation is undefined (null)."""
SETTLE_S = 0.25
"""Start of the ``steady`` window [s]: after the start transient."""
JITTER_WINDOW_S = 1.0
"""Horizon of the jitter [s]: a line is fitted to the error in each such piece."""
FOCAL_PX = 600.0
"""Focal length [px] (§9): an angle δ [rad] sweeps f · tan δ ≈ f δ pixels."""


class Blur(NamedTuple):
    """Blur of each exposure: its start [s], shape (nframe,), and blur [px]."""

    t: np.ndarray
    px: np.ndarray


def exposure_blur(t: np.ndarray, phi: np.ndarray, starts: np.ndarray) -> Blur:
    """The angle φ sweeps during each exposure [s, s + EXPOSURE_S], in pixels at the
    image centre: f · tan(max − min of φ over the exposure), φ interpolated linearly at
    the exposure's ends.

    Args:
        t: sample times [s], shape (n,), increasing and uniformly spaced.
        phi: camera angle [rad], shape (n,).
        starts: exposure starts [s], shape (m,); each exposure must lie within t.
    """
    t, phi, starts = np.asarray(t, dtype=float), np.asarray(phi, dtype=float), np.asarray(starts, dtype=float)
    if starts.size == 0:
        return Blur(starts, np.empty(0))
    ends = starts + EXPOSURE_S
    ends_v, starts_v = np.interp(ends, t, phi), np.interp(starts, t, phi)
    dt = float(t[1] - t[0])
    first = np.searchsorted(t, starts, side="right")  # first sample strictly inside
    width = int(math.ceil(EXPOSURE_S / dt)) + 1  # samples an exposure can hold, at most
    padded = np.concatenate([phi, np.full(width, np.nan)])
    win = np.lib.stride_tricks.sliding_window_view(padded, width)[first]
    inside = t[np.minimum(first[:, None] + np.arange(width), t.size - 1)] < ends[:, None]
    inside &= (first[:, None] + np.arange(width)) < t.size
    hi = np.maximum(np.where(inside, win, -np.inf).max(axis=1), np.maximum(starts_v, ends_v))
    lo = np.minimum(np.where(inside, win, np.inf).min(axis=1), np.minimum(starts_v, ends_v))
    return Blur(starts, FOCAL_PX * np.tan(hi - lo))


def frame_blur(t: np.ndarray, phi: np.ndarray) -> Blur:
    """§9's frames: exposures starting at j / 30 s whose exposure lies within the samples.

    Args:
        t: sample times [s], shape (n,), increasing, uniformly spaced, from 0.
        phi: camera angle [rad], shape (n,).
    """
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return Blur(np.empty(0), np.empty(0))
    starts = np.arange(0.0, t[-1] - EXPOSURE_S + 1e-12, 1.0 / CAMERA_FPS)
    return exposure_blur(t, phi, starts[starts >= t[0] - 1e-12])


def any_phase_blur(t: np.ndarray, phi: np.ndarray) -> Blur:
    """Exposures starting at every sample whose exposure lies within the samples."""
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return Blur(np.empty(0), np.empty(0))
    return exposure_blur(t, phi, t[t <= t[-1] - EXPOSURE_S + 1e-12])


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def steady_window(t: np.ndarray, period: float | None) -> tuple[float, float]:
    """[t_a, t_b): from SETTLE_S over the most whole periods [s] whose exposures end within
    the samples t; to the last sample if ``period`` is None or no whole period fits."""
    t_last = float(t[-1])
    if period:
        n = math.floor((t_last - EXPOSURE_S - SETTLE_S) / period + 1e-9)
        if n >= 1:
            return SETTLE_S, SETTLE_S + n * period
    return SETTLE_S, t_last + 1e-12


def metrics(t, psi_dot, phi, phi_dot, force, saturated, phi_ref: float, period: float | None = None,
            whole: bool = True) -> dict:
    """The §9 metrics over the whole run (unless ``whole`` is False), with the same over
    the steady window (:func:`steady_window` of the base motion's ``period`` [s]) under
    ``steady`` (absent when the run is not longer than SETTLE_S plus one exposure).
    Samples from the first non-finite φ on (a plant that failed) are left out."""
    arrays = [np.asarray(x) for x in (t, psi_dot, phi, phi_dot, force, saturated)]
    bad = np.flatnonzero(~np.isfinite(arrays[2]))
    if bad.size:
        arrays = [x[:bad[0]] for x in arrays]
    if arrays[0].size < 2:
        return {}
    out = _metrics(*arrays, phi_ref) if whole else {}
    t = arrays[0]
    if np.count_nonzero(t >= SETTLE_S) > 1 and t[-1] - SETTLE_S > EXPOSURE_S:
        t_a, t_b = steady_window(t, period)
        keep = (t >= t_a - 1e-12) & (t <= t_b + EXPOSURE_S + 1e-12)  # the exposures need 10 ms past t_b
        out["steady"] = {"from_s": t_a, "to_s": float(min(t_b, t[-1])),
                         **_metrics(*(x[keep] for x in arrays), phi_ref, until=t_b)}
    return out


def _jitter(t, err) -> float:
    """RMS of err less its line in each JITTER_WINDOW_S piece of t (the whole, if shorter)."""
    n = max(1, math.floor((t[-1] - t[0]) / JITTER_WINDOW_S + 1e-9))
    width = (t[-1] - t[0]) / n if (t[-1] - t[0]) < JITTER_WINDOW_S else JITTER_WINDOW_S
    res = []
    for i in range(n):
        sel = (t >= t[0] + i * width - 1e-12) & (t < t[0] + (i + 1) * width - 1e-12)
        if np.count_nonzero(sel) > 2:
            x = t[sel] - t[sel][0]
            res.append(err[sel] - np.polyval(np.polyfit(x, err[sel], 1), x))
    return _rms(np.concatenate(res)) if res else 0.0


def _metrics(t, psi_dot, phi, phi_dot, force, saturated, phi_ref: float, until: float | None = None) -> dict:
    """The metrics of one plant's run (arrays of shape (n,), SI): the samples before
    ``until`` [s] (None: all), and the exposures that start before it.

    Returns:
        base_rate_rms_dps, platform_rate_rms_dps [°/s], attenuation_rate (platform over
        base, inertial rates), platform_angle_rms_deg (φ − φ_ref [°]),
        platform_angle_jitter_rms_deg (the same less its line in each
        JITTER_WINDOW_S [°]),
        blur_px_p95 (95th percentile over §9's frames [px]), blur_px_max, frames,
        blur_px_p95_any_phase (over exposures starting at every sample [px]),
        force_rms_n, force_peak_n [N], saturated_fraction (of the control periods).
    """
    inside = t < until - 1e-12 if until is not None else np.ones(t.size, dtype=bool)
    base = _rms(np.degrees(psi_dot[inside]))
    plat = _rms(np.degrees(phi_dot[inside]))
    err = np.degrees(np.asarray(phi) - phi_ref)
    frames = frame_blur(t - t[0], phi)  # §9's frames start with the window
    anyp = any_phase_blur(t, phi)
    if until is not None:
        frames = Blur(frames.t[frames.t + t[0] < until - 1e-12], frames.px[frames.t + t[0] < until - 1e-12])
        anyp = Blur(anyp.t[anyp.t < until - 1e-12], anyp.px[anyp.t < until - 1e-12])
    t, err, force, saturated = t[inside], err[inside], np.asarray(force)[inside], np.asarray(saturated)[inside]
    p95 = lambda b: float(np.percentile(b.px, 95)) if b.px.size else None  # noqa: E731
    return {
        "base_rate_rms_dps": base,
        "platform_rate_rms_dps": plat,
        "attenuation_rate": plat / base if base > BASE_RATE_FLOOR_DPS else None,
        "platform_angle_rms_deg": _rms(err),
        "platform_angle_jitter_rms_deg": _jitter(t, err),
        "blur_px_p95": p95(frames),
        "blur_px_max": float(frames.px.max()) if frames.px.size else None,
        "frames": int(frames.px.size),
        "blur_px_p95_any_phase": p95(anyp),
        "force_rms_n": _rms(force),
        "force_peak_n": float(np.abs(force).max()),
        "saturated_fraction": float(np.mean(saturated)),
    }
