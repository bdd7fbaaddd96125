"""The noise level of the measured θ, from the data alone.

The fourth difference of a smooth signal sampled at 1 kHz is far below the noise, so
Δ⁴θ is noise with variance 70 σ² (1² + 4² + 6² + 4² + 1² = 70), and
σ̂ = 1.4826 · MAD(Δ⁴θ) / √70, pooled over all runs. The MAD keeps impacts (end stops),
stick-slip kinks and single wild samples from inflating it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .runs import Series

NOISE_FLOOR = 1e-7
"""Smallest noise estimate [rad] (noise-free synthetic data)."""


@dataclass(frozen=True)
class NoiseEstimate:
    """σ̂ of the measured θ [rad], pooled and per run, with the estimator's name."""

    sigma: float
    per_series: tuple[float, ...]
    method: str = "1.4826 * MAD(4th difference of theta) / sqrt(70), pooled over runs"


def delta4(theta: np.ndarray) -> np.ndarray:
    """The fourth difference of θ, shape (n − 4,)."""
    return theta[4:] - 4 * theta[3:-1] + 6 * theta[2:-2] - 4 * theta[1:-3] + theta[:-4]


def sigma_of(d: np.ndarray) -> float:
    """σ̂ [rad] from fourth differences d: the MAD estimate, the RMS where the MAD is 0
    (coarsely quantized, noise-free data), never below ``NOISE_FLOOR``."""
    if d.size == 0:
        return NOISE_FLOOR
    mad = float(np.median(np.abs(d - np.median(d))))
    s = 1.4826 * mad / math.sqrt(70.0)
    if s == 0.0:
        s = float(np.sqrt(np.mean(d**2)) / math.sqrt(70.0))
    return max(s, NOISE_FLOOR)


def estimate_noise(series: Sequence[Series]) -> NoiseEstimate:
    """The white-noise level of θ, per run and pooled (see the module docstring)."""
    per = tuple(sigma_of(delta4(s.theta)) for s in series)
    pooled = sigma_of(np.concatenate([delta4(s.theta) for s in series]))
    return NoiseEstimate(pooled, per)
