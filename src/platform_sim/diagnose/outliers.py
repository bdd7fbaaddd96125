"""Wild samples: single samples of θ that no motion of the platform can have made.

A sample i is wild when it departs, by more than ``THRESHOLD`` robust standard deviations
and in the same direction, from *both* one-sided straight lines through its neighbours:
the least-squares line through the ``SIDE`` nearest samples before it, extrapolated to
t_i, and the one through the ``SIDE`` nearest after it (the sample times as given, so
jitter and dropped samples are no matter). The scale of each side's departures
e = θ_i − line(t_i) is 1.4826 · MAD(e) over the run (the RMS where the MAD is 0, as in
:mod:`.noise`).

Why both sides. Real dynamics are continuous in θ: an impact at an end stop or a
stick-slip transition is at worst a kink (a jump in θ̇), and a sample at or next to
a kink lies on the straight continuation of the side it belongs to, so one of its two
departures is at the noise and it is kept, however sharp the kink. A spike departs from
both. Curvature moves both departures the same way, by 2.5 θ̈ h² for a line through
4 samples of step h: at 1 kHz and σ̂ = 0.02° that is 0.36 σ̂ at |θ̈| = 50 rad/s², and it
takes |θ̈| > 1,100 rad/s² held over the 9 samples around one (a contact so soft that
it lasts several samples) to reach the threshold, ~8 σ̂. At lower rates the bias grows
as h²: this criterion assumes runs sampled finely enough that θ̈ h² is below the noise.

Threshold. For Gaussian noise each departure has √2.5 σ ≈ 1.6 σ of spread (the line's
own error, σ² (1/4 + 2.5²/5), and the sample's) and the two are correlated by 1/2.5 =
0.4. ``THRESHOLD`` = 5 robust standard deviations on both sides, same sign, is passed by
clean noise with a probability of 4e-10 per sample (bivariate normal), 6e-7 for the
4 samples at each end that one side decides: none expected in a diagnosis, which takes
at most 5·10⁴ samples. Any single sample off by more than ~8 σ̂ passes it.

Wild samples set aside are excluded from the lines of the next pass (a sample between two
spikes would otherwise be pulled off by both); passes repeat until the set no longer
changes. At the two ends of a run, where one side has fewer than ``SIDE`` samples, the
other side decides alone.
"""

from __future__ import annotations

import numpy as np

SIDE = 4
"""Samples in each one-sided line."""
THRESHOLD = 5.0
"""Departure, in robust standard deviations of its side, that both sides must exceed."""
MAX_PASSES = 5
"""Most passes (each excludes the previous pass's wild samples from the lines)."""
MAX_SHARE = 0.05
"""A run where more than this share of the samples would be set aside is not spiky but
not what the criterion assumes (heavy-tailed noise, a rate too low for its dynamics):
nothing is set aside there, and the residuals speak for themselves."""


def robust_scale(e: np.ndarray) -> float:
    """1.4826 · MAD of the finite entries of e (their RMS where the MAD is 0; inf if none)."""
    e = e[np.isfinite(e)]
    if e.size == 0:
        return np.inf
    s = 1.4826 * float(np.median(np.abs(e - np.median(e))))
    return s if s > 0 else float(np.sqrt(np.mean(e**2)))


def _standardized(e: np.ndarray) -> np.ndarray:
    """e over its robust scale; 0 where the scale is 0 (a run without any noise, where no
    sample can be told wild)."""
    s = robust_scale(e)
    return e / s if s > 0 else np.where(np.isfinite(e), 0.0, np.nan)


def departures(t: np.ndarray, theta: np.ndarray, wild: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """θ_i minus the one-sided lines through the ``SIDE`` nearest samples that are not
    ``wild`` before and after it (NaN where a side has fewer).

    Args:
        t: sample times [s], shape (n,), increasing.
        theta: θ [rad], shape (n,).
        wild: samples excluded from the lines, bool, shape (n,).

    Returns:
        (e_before, e_after) [rad], each shape (n,).
    """
    n = t.size
    good = np.flatnonzero(~wild)
    idx = np.arange(n)
    out = []
    for before in (True, False):
        pos = np.searchsorted(good, idx, side="left" if before else "right")
        first = pos - SIDE if before else pos
        ok = (first >= 0) & (first + SIDE <= good.size)
        e = np.full(n, np.nan)
        if np.any(ok):
            nb = good[first[ok, None] + np.arange(SIDE)]  # (m, SIDE) neighbour indices
            x = t[nb] - t[idx[ok], None]
            y = theta[nb]
            xm, ym = x.mean(axis=1), y.mean(axis=1)
            sxx = ((x - xm[:, None]) ** 2).sum(axis=1)
            slope = ((x - xm[:, None]) * (y - ym[:, None])).sum(axis=1) / sxx
            e[ok] = theta[idx[ok]] - (ym - slope * xm)  # the line at x = 0, i.e. t_i
        out.append(e)
    return out[0], out[1]


def find_outliers(t: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """The wild samples of one run (see the module docstring).

    Args:
        t: sample times [s], shape (n,), strictly increasing.
        theta: measured θ [rad], shape (n,).

    Returns:
        Their indices, increasing, dtype int (empty for clean data).
    """
    t = np.asarray(t, dtype=float)
    theta = np.asarray(theta, dtype=float)
    wild = np.zeros(t.size, dtype=bool)
    if t.size < 2 * SIDE + 1:
        return np.zeros(0, dtype=int)
    for _ in range(MAX_PASSES):
        eb, ea = departures(t, theta, wild)
        zb, za = _standardized(eb), _standardized(ea)
        both = np.isfinite(zb) & np.isfinite(za)
        hit = np.where(both, (np.minimum(np.abs(zb), np.abs(za)) > THRESHOLD) & (np.sign(zb) == np.sign(za)),
                       np.abs(np.where(np.isfinite(zb), zb, za)) > THRESHOLD)
        if np.array_equal(hit, wild):
            break
        wild = hit
    if np.count_nonzero(wild) > MAX_SHARE * t.size:
        return np.zeros(0, dtype=int)
    return np.flatnonzero(wild)
