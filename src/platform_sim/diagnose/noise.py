"""The noise level of the measured θ, from the data alone.

Each window of 5 consecutive samples gives one number d = Σ w θ, with weights w that
annihilate every polynomial of degree ≤ 3 on that window's times (the divided-difference
weights w_j ∝ 1 / ∏_{k≠j} (t_j − t_k)), scaled so that Σ w² = 70. For evenly spaced
samples they are 1, −4, 6, −4, 1 and d is the fourth difference Δ⁴θ. The part of d from a
smooth run sampled at 1 kHz is far below the noise, so d is noise with variance 70 σ²
whatever the spacing, and σ̂ = 1.4826 · MAD(d) / √70, pooled over all runs. The MAD keeps
impacts (end stops), stick-slip kinks and single wild samples from inflating it. Where
samples are dropped or the times jitter, Δ⁴θ would not annihilate the run's slope and
curvature and the estimate would come out high; the divided-difference weights do.

Windows evenly spaced to within ``EVEN_RTOL`` of their step use the integer weights
1, −4, 6, −4, 1 directly: the general weights there differ from them only by rounding,
and the integer ones make the estimate of evenly sampled data bit for bit the plain
fourth-difference estimate (times read from decimal text are even to ~1e-13 of the step).

Windows that hold a wild sample set aside (:mod:`.outliers`) are left out: the MAD would
shrug off a few of them, but they are no noise of the sensor's.

Readings on a lattice (an encoder, a quantizing ADC: every θ a multiple of a quantum q
from the first) carry the quantization error too, of variance q²/12. Where that error
is not small against the noise, d takes few values and its MAD is a poor measure of its
spread (for a 12-bit encoder, q = 0.088°, with 0.01° of noise: 43 % low, and the true
model would fail the 1.5 × noise test; for q = 0.05° with 0.002° of noise, 50 % high).
There the estimate is the RMS of d, clipped at ``CLIP`` times itself (impacts, kinks):
within 6 % on those cases.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

NOISE_FLOOR = 1e-7
"""Smallest noise estimate [rad] (noise-free synthetic data)."""

EVEN_RTOL = 1e-9
"""A window of 5 samples is evenly spaced when its 4 steps differ from their mean by at
most this fraction of it (then its weights are the integer 1, −4, 6, −4, 1)."""

_DELTA4_SQ = 70.0
"""Σ w² of the fourth difference: 1² + 4² + 6² + 4² + 1²."""

QUANTUM_SHARE = 0.5
"""The clipped RMS replaces the MAD estimate where the readings' quantum q gives
q/√12 ≥ this share of the MAD estimate (q = 0.005° with 0.02° of noise, the demo's
sensor, stays with the MAD: 0.07)."""
QUANTUM_RTOL = 0.05
"""Readings lie on a lattice of step q when every gap between their sorted distinct
values is a whole number of q to within this fraction of q (values written with a few
decimals are still seen as quantized); q is tried as the smallest gap and its half,
third and quarter."""
CLIP = 5.0
"""The clipped RMS leaves out every d beyond this many of its own RMS estimates (impacts,
kinks): no d of quantization error gets there (|d| ≤ 8 q, 3.3 times its RMS), and a
Gaussian one with probability 6e-7, so no correction for the clipping is needed."""


@dataclass(frozen=True)
class NoiseEstimate:
    """σ̂ of the measured θ [rad], pooled and per run, with the estimator's name."""

    sigma: float
    per_series: tuple[float, ...]
    method: str = "1.4826 * MAD(4th difference of theta) / sqrt(70), pooled over runs"


UNEVEN_METHOD = ("1.4826 * MAD(4th divided difference of theta, weights scaled to sum w^2 = 70) / sqrt(70), "
                 "pooled over runs")
"""``NoiseEstimate.method`` where some window is unevenly spaced."""
QUANTIZED_METHOD = ("RMS of the 4th (divided) difference of theta, clipped at 5 of its RMS, / sqrt(70), "
                    "pooled over runs: the readings are quantized at {quantum_deg:.4g} deg")
"""``NoiseEstimate.method`` where the quantum dominates (see ``QUANTUM_SHARE``)."""


def delta4(theta: np.ndarray) -> np.ndarray:
    """The fourth difference of θ, shape (n − 4,)."""
    return theta[4:] - 4 * theta[3:-1] + 6 * theta[2:-2] - 4 * theta[1:-3] + theta[:-4]


def uneven_windows(t: np.ndarray) -> np.ndarray:
    """Which windows of 5 consecutive samples are not evenly spaced (see ``EVEN_RTOL``).

    Args:
        t: sample times [s], shape (n,), strictly increasing.

    Returns:
        Booleans, shape (max(n − 4, 0),).
    """
    if t.size < 5:
        return np.zeros(0, dtype=bool)
    h = np.lib.stride_tricks.sliding_window_view(np.diff(t), 4)
    mean = h.mean(axis=1)
    return np.abs(h - mean[:, None]).max(axis=1) > EVEN_RTOL * mean


def window_weights(times: np.ndarray) -> np.ndarray:
    """The divided-difference weights of windows of 5 samples, scaled to Σ w² = 70
    (1, −4, 6, −4, 1 up to rounding where the spacing is even).

    Args:
        times: each window's sample times [s], shape (m, 5), strictly increasing in a row.

    Returns:
        Weights, shape (m, 5): Σ_j w_j t_j^k = 0 for k = 0…3 in each row, w_0 > 0.
    """
    # Times relative to the middle sample in units of the mean step: O(1) numbers, so the
    # products below neither overflow nor lose digits to the absolute time.
    tau = (times - times[:, 2:3]) / ((times[:, 4] - times[:, 0]) / 4)[:, None]
    gaps = tau[:, :, None] - tau[:, None, :]
    gaps[:, np.arange(5), np.arange(5)] = 1.0
    w = 1.0 / gaps.prod(axis=2)
    return w * np.sqrt(_DELTA4_SQ / (w**2).sum(axis=1))[:, None]


def fourth_differences(t: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """d = Σ w θ over each window of 5 samples (the module docstring), shape (n − 4,):
    Δ⁴θ where the spacing is even, the scaled divided difference where it is not."""
    d = delta4(theta)
    odd = uneven_windows(t)
    if odd.any():
        windows = np.lib.stride_tricks.sliding_window_view
        d[odd] = (window_weights(windows(t, 5)[odd]) * windows(theta, 5)[odd]).sum(axis=1)
    return d


def quantum(theta: np.ndarray) -> float | None:
    """The quantum q [rad] of readings on a lattice (see ``QUANTUM_RTOL``), or None.

    Args:
        theta: one run's readings [rad], shape (n,).
    """
    v = np.unique(theta)
    if v.size < 10:
        return None
    gaps = np.diff(v)
    # A fast run may skip every other level: the quantum can be a fraction of the
    # smallest gap.
    for parts in range(1, 5):
        q = float(gaps.min()) / parts
        k = gaps / q
        if float(np.max(np.abs(k - np.round(k)))) <= QUANTUM_RTOL:
            return q
    return None


def sigma_of(d: np.ndarray, q: float | None = None) -> float:
    """σ̂ [rad] from fourth differences d of readings of quantum q [rad] (None: not on a
    lattice): the MAD estimate, or the clipped RMS where the quantum dominates it or the
    MAD is 0 (see the module docstring); never below ``NOISE_FLOOR``."""
    if d.size == 0:
        return NOISE_FLOOR
    mad = float(np.median(np.abs(d - np.median(d))))
    s = 1.4826 * mad / math.sqrt(_DELTA4_SQ)
    if s == 0.0 or (q is not None and q / math.sqrt(12.0) >= QUANTUM_SHARE * s):
        s = _clipped_rms(d) / math.sqrt(_DELTA4_SQ)
    return max(s, NOISE_FLOOR)


def _clipped_rms(d: np.ndarray) -> float:
    """The RMS of d without the values beyond ``CLIP`` times it (iterated to a fixed point)."""
    a = np.abs(d)
    rms = float(np.sqrt(np.mean(a**2)))
    for _ in range(50):
        kept = a[a <= CLIP * rms]
        new = float(np.sqrt(np.mean(kept**2))) if kept.size else 0.0
        if new == rms:
            break
        rms = new
    return rms


def run_differences(t: np.ndarray, theta: np.ndarray, outliers: np.ndarray = ()) -> np.ndarray:
    """:func:`fourth_differences` of one run without the windows that hold one of the
    ``outliers`` (sample indices), shape (≤ n − 4,)."""
    d = fourth_differences(t, theta)
    idx = np.asarray(outliers, dtype=int)
    if idx.size and d.size:
        hit = np.zeros(d.size, dtype=bool)
        for j in range(5):  # window i holds samples i … i + 4
            w = idx - j
            hit[w[(w >= 0) & (w < d.size)]] = True
        d = d[~hit]
    return d


def run_sigma(t: np.ndarray, theta: np.ndarray, outliers: np.ndarray = ()) -> float:
    """σ̂ [rad] of one run (:func:`sigma_of` of its :func:`run_differences`)."""
    return sigma_of(run_differences(t, theta, outliers), quantum(theta))


def estimate_noise(series: Sequence) -> NoiseEstimate:  # of runs.Series (runs.py imports this module)
    """The white-noise level of θ, per run and pooled (see the module docstring)."""
    d = [run_differences(s.t, s.theta, s.outliers) for s in series]
    q = [quantum(s.theta) for s in series]
    method = UNEVEN_METHOD if any(uneven_windows(s.t).any() for s in series) else NoiseEstimate.method
    # Pooled: on a lattice only if every run is, with the smallest quantum (the cautious
    # side: the MAD estimate is kept unless quantization dominates every run).
    pooled_q = None if None in q else min(q)
    pooled = np.concatenate(d)
    sigma = sigma_of(pooled, pooled_q)
    per_run = tuple(sigma_of(x, qk) for x, qk in zip(d, q))
    if pooled_q is not None and sigma != sigma_of(pooled):
        method = QUANTIZED_METHOD.format(quantum_deg=math.degrees(pooled_q))
    return NoiseEstimate(sigma, per_run, method)
