"""Residuals: where and how one run's residual (model − measured) departs from white noise.

The breakdown says how large the residual is against the noise, whether it is white
(the Ljung–Box test of :func:`ljung_box`, the one the verdict makes, and the lag-1
autocorrelation), where it is worst (time windows, θ bins), and which simple
shape carries it (an offset, a drift in t, a term in θ̇).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.special

from .runs import Series

EXPLAINED_RATIO = 1.5
"""A residual counts as at the noise when its RMS is ≤ this · σ̂."""
WHITE_ALPHA = 1e-3
"""Family-wise level of the whiteness tests: each of R runs is tested at WHITE_ALPHA / R
(Bonferroni). A correct model then fails a diagnosis by chance once in a thousand (the
held-out and blind cases must come out explained), while a smooth structure (a sine of
40 to 120 samples' period) of half the noise's RMS under the noise is rejected in 98 %
of 300-sample runs and of 0.7 × the noise's RMS in 99 % of 150-sample runs (the demo's
runs are 135 to 299 samples; measured with R = 3, tests/test_diagnose_verdict.py)."""
WHITE_LAGS = 10
"""Ljung–Box lags: min(WHITE_LAGS, n // 5) for a run of n samples (Box & Jenkins' rule)."""


PHASES = 4
"""Each run is cut into this many equal time windows for the phase breakdown."""
THETA_BIN_DEG = 5.0
"""Width of the θ bins of the angle breakdown [°]."""


def ljung_box(r: np.ndarray, lags: int) -> tuple[float, float]:
    """Ljung–Box Q = n (n + 2) Σ_{k=1..h} ρ_k² / (n − k) of residual r, shape (n,), and its
    p-value under white noise (χ² with h degrees of freedom).

    Why this statistic: a model that misses an effect leaves a residual that is smooth on
    the sample scale (it changes over tens of samples), so ρ_k is positive at every small
    lag and Q sums that evidence over h lags; white noise (and quantization well below
    it, as on the demo rig: 0.005° under 0.02°) gives ρ_k ~ N(0, 1/n) at every lag.
    """
    n = r.size
    rc = r - r.mean()
    den = float(rc @ rc)
    if n < 3 or lags < 1 or den <= 0:
        return 0.0, 1.0
    rho = np.array([float(rc[k:] @ rc[:-k]) / den for k in range(1, lags + 1)])
    q = float(n * (n + 2) * np.sum(rho**2 / (n - np.arange(1, lags + 1))))
    # The χ² survival function (scipy.stats.chi2.sf's own kernel; scipy.stats would add
    # 0.4 s to every command's start).
    return q, float(scipy.special.chdtrc(lags, q))


def white_lags(n: int) -> int:
    """The Ljung–Box lags for a run of n samples: min(WHITE_LAGS, n // 5), at least 1."""
    return max(1, min(WHITE_LAGS, n // 5))


def disagreement(s: Series, pred: np.ndarray, sigma: float, white_level: float = WHITE_ALPHA) -> dict:
    """Where and how one run's residual (model − measured) departs from white noise.

    Returns a dict with the RMS and largest residual [°], the RMS in units of σ̂, the
    Ljung–Box p-value (``ljung_p``; white when ≥ ``white_level``, the verdict's level for
    this run), the lag-1 autocorrelation (≈ 0 for white noise, → 1 for a systematic
    residual), the worst
    time window and θ bin, and the shares of the residual's mean square carried by an
    offset, a linear trend in t and a term in θ̇ (least squares on 1, t, θ̇ of the model),
    with a one-line description.
    """
    r = pred - s.theta
    ok = np.isfinite(r) & s.keep  # the wild samples set aside do not count
    if np.count_nonzero(ok) < 2:
        return _diverged(s)
    r, t, th, pr = r[ok], s.t[ok], s.theta[ok], pred[ok]
    ms = float(np.mean(r**2)) if r.size else 0.0
    rms = math.sqrt(ms)
    out = {"rmse_deg": math.degrees(rms), "max_abs_deg": math.degrees(float(np.max(np.abs(r)))) if r.size else 0.0,
           "rmse_over_noise": rms / sigma}
    rc = r - r.mean()
    out["lag1_autocorr"] = float(rc[1:] @ rc[:-1] / (rc @ rc)) if r.size > 2 and rc @ rc > 0 else 0.0
    out["ljung_p"] = ljung_box(r, white_lags(r.size))[1]
    out["white_level"] = white_level
    # Phases: equal time windows.
    edges = np.linspace(t[0], t[-1], PHASES + 1)
    phases = []
    for a, b in zip(edges[:-1], edges[1:]):
        m = (t >= a) & (t <= b)
        phases.append({"t_from_s": float(a), "t_to_s": float(b),
                       "rmse_deg": math.degrees(math.sqrt(float(np.mean(r[m] ** 2)))) if np.any(m) else 0.0})
    out["phases"] = phases
    w = max(phases, key=lambda p: p["rmse_deg"])
    out["worst_phase"] = w
    # θ bins.
    deg = np.degrees(th)
    lo = math.floor(deg.min() / THETA_BIN_DEG) * THETA_BIN_DEG
    bins = []
    for a in np.arange(lo, deg.max() + THETA_BIN_DEG, THETA_BIN_DEG):
        m = (deg >= a) & (deg < a + THETA_BIN_DEG)
        if np.count_nonzero(m) >= 3:
            bins.append({"theta_from_deg": float(a), "theta_to_deg": float(a + THETA_BIN_DEG),
                         "rmse_deg": math.degrees(math.sqrt(float(np.mean(r[m] ** 2)))), "n": int(np.count_nonzero(m))})
    out["theta_bins"] = bins
    out["worst_theta_bin"] = max(bins, key=lambda b: b["rmse_deg"]) if bins else None
    # Structure: offset, trend in t, a term in θ̇ (growing with speed, or a timing error).
    shares = residual_shares(r, t, np.gradient(pr, t) if r.size > 2 else np.zeros_like(r))
    out["shares"] = shares
    out["description"] = _describe(out, sigma)
    return out


def residual_shares(r: np.ndarray, t: np.ndarray, speed: np.ndarray) -> dict[str, float]:
    """Shares of the residual's mean square carried by a constant offset, a drift linear
    in t and a term in the speed, in that order (each what it adds to the ones before).

    Args:
        r: residual, shape (n,).
        t: times [s], shape (n,).
        speed: θ̇ of the model [rad/s], shape (n,).

    Returns:
        {"offset", "trend", "speed"}, each in [0, 1]; all 0 for a zero residual or n ≤ 3.
    """
    ms = float(np.mean(r**2)) if r.size else 0.0
    if not (ms > 0 and r.size > 3):
        return {"offset": 0.0, "trend": 0.0, "speed": 0.0}

    def explained(cols):
        A = np.stack(cols, axis=1)
        coef, *_ = np.linalg.lstsq(A, r, rcond=None)
        return 1.0 - float(np.mean((r - A @ coef) ** 2)) / ms

    one = np.ones_like(r)
    tt = (t - t.mean()) / max(float(np.ptp(t)), 1e-12)
    e1 = float(r.mean() ** 2) / ms
    e2 = explained([one, tt])
    e3 = explained([one, tt, speed / max(float(np.max(np.abs(speed))), 1e-12)])
    return {"offset": e1, "trend": max(e2 - e1, 0.0), "speed": max(e3 - e2, 0.0)}


def _diverged(s: Series) -> dict:
    """The breakdown of a run the model could not simulate to its end (no residual)."""
    inf = float("inf")
    phase = {"t_from_s": float(s.t[0]), "t_to_s": float(s.t[-1]), "rmse_deg": inf}
    return {"rmse_deg": inf, "max_abs_deg": inf, "rmse_over_noise": inf, "lag1_autocorr": 0.0, "ljung_p": 0.0,
            "phases": [phase], "worst_phase": phase, "theta_bins": [], "worst_theta_bin": None,
            "shares": {"offset": 0.0, "trend": 0.0, "speed": 0.0},
            "description": "the model diverged on this run: no residual to describe"}


def _describe(d: dict, sigma: float) -> str:
    ratio = d["rmse_over_noise"]
    white = d["ljung_p"] >= d["white_level"]
    if ratio <= EXPLAINED_RATIO and white:
        return f"within the noise (RMSE {ratio:.2f} x noise, residual white: lag-1 autocorrelation {d['lag1_autocorr']:.2f})"
    parts = []
    sh = d["shares"]
    for key, text in (("offset", "a constant offset"), ("trend", "a drift growing with time"),
                      ("speed", "a term growing with the speed")):
        if sh[key] >= 0.2:
            parts.append(f"{text} ({100 * sh[key]:.0f} %)")
    struct = "; ".join(parts) if parts else "no simple offset/trend/speed shape"
    w, b = d["worst_phase"], d["worst_theta_bin"]
    where = f"worst at t = {w['t_from_s']:.3f}-{w['t_to_s']:.3f} s ({w['rmse_deg']:.3f} deg RMS)"
    if b:
        where += f" and at theta = {b['theta_from_deg']:.0f}..{b['theta_to_deg']:.0f} deg ({b['rmse_deg']:.3f} deg RMS)"
    kind = "systematic" if d["lag1_autocorr"] >= 0.5 else "noisy" if white else "structured"
    return f"RMSE {ratio:.1f} x noise, {kind} (lag-1 autocorrelation {d['lag1_autocorr']:.2f}); {struct}; {where}"
