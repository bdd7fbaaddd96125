"""Runs that start moving: which runs do, and θ̇(0) from their first samples.

A run cut from a longer log may be moving at t = 0. Such a run is fitted with its own
θ̇(0) (starting from the estimate here); every other run is simulated from rest,
θ̇(0) = 0 exactly, as before.

The test compares two local models of the first samples (at most ``WINDOW`` seconds,
and only while the command still holds its first value, since a change of force puts a
kink into θ̇ that no polynomial follows):

- *moving*: a cubic in t, θ = c0 + c1 t + c2 t² + c3 t³, whose c1 is the estimate;
- *from rest*: θ = c0 until some t_s, then c0 + c2 (t − t_s)² + c3 (t − t_s)³, with the
  start t_s searched over the sample times up to half the window. It has no slope at its
  start, whatever t_s: t_s > 0 is a run that starts late (an actuator lag, a sensor
  delay, static friction holding it for a while), which a cubic with a free slope would
  otherwise read as a run moving backwards.

The run starts moving when the best *from rest* fit leaves more than the cubic by
``Z_MOVING``² σ̂² (σ̂ the run's noise estimate): the slope is then ``Z_MOVING`` noise
standard deviations away from any start from rest. For a run from rest the cubic nests
the t_s = 0 model, so the excess is a χ²(1) variable at most (searching t_s only lowers
it): the false alarm is below 6e-7. At 1 kHz and σ̂ = 0.02° (runs cut from the paper's
fall, push and pull) a start at 10 °/s gives an excess of ~(6.3 σ̂)², at 20 °/s of
~(13 σ̂)²; runs from rest with a lag of 5-50 ms, a sensor delay of 2-20 ms or Stribeck
friction stay below (1.5 σ̂)².
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np

WINDOW = 0.05
"""Longest stretch of the first samples the test uses [s]."""
MIN_SAMPLES = 10
"""Fewer samples in the window: the run is taken to start from rest."""
Z_MOVING = 5.0
"""How far (in σ̂, as √(excess RSS)) the cubic must beat every start from rest."""


class StartSpeed(NamedTuple):
    """What the first samples say about θ̇(0).

    Attributes:
        theta0: the cubic at t = 0 [rad] (NaN when the window is too short).
        estimate: the cubic's slope at t = 0 [rad/s] (0 when the window is too short).
        stderr: its standard error from σ̂ [rad/s] (inf when the window is too short).
        z: √(RSS_from_rest − RSS_cubic) / σ̂, the evidence that the run is moving.
        window: the samples used [s] (0 when too few).
        guess: ``estimate`` when z > ``Z_MOVING``, else None (the run starts from rest).
    """

    theta0: float
    estimate: float
    stderr: float
    z: float
    window: float
    guess: float | None


AT_REST = StartSpeed(math.nan, 0.0, math.inf, 0.0, 0.0, None)
"""The verdict where the first samples are too few to tell."""


def _rss(A: np.ndarray, y: np.ndarray) -> tuple[float, np.ndarray]:
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = y - A @ coef
    return float(r @ r), coef


def start_speed(t: np.ndarray, theta: np.ndarray, force: np.ndarray, outliers: np.ndarray,
                sigma: float) -> StartSpeed:
    """The moving-start test of one run (see the module docstring).

    Args:
        t: sample times [s], shape (n,), t[0] = 0.
        theta: measured θ [rad], shape (n,).
        force: commanded force [N], shape (n,).
        outliers: indices of wild samples, left out.
        sigma: the run's noise estimate [rad].

    Returns:
        The :class:`StartSpeed`.
    """
    t, theta, force = (np.asarray(x, dtype=float) for x in (t, theta, force))
    end = t.size
    changed = np.flatnonzero(force != force[0])
    if changed.size:
        end = int(changed[0]) + 1  # θ at the first change's sample still follows force[0]
    use = np.zeros(t.size, dtype=bool)
    use[:end] = t[:end] <= WINDOW + 1e-12
    use[np.asarray(outliers, dtype=int)] = False
    if np.count_nonzero(use) < MIN_SAMPLES:
        return AT_REST
    T = float(t[use][-1])
    x, y = t[use] / T, theta[use]  # O(1) times for a well-conditioned fit
    one = np.ones_like(x)
    A = np.stack([one, x, x**2, x**3], axis=1)
    rss_moving, coef = _rss(A, y)
    stderr = sigma * math.sqrt(float(np.linalg.inv(A.T @ A)[1, 1])) / T
    rss_rest = math.inf
    for ts in np.concatenate([[0.0], x[x <= 0.5]]):
        u = np.maximum(x - ts, 0.0)
        rss_rest = min(rss_rest, _rss(np.stack([one, u**2, u**3], axis=1), y)[0])
    z = math.sqrt(max(rss_rest - rss_moving, 0.0)) / sigma
    estimate = float(coef[1]) / T
    return StartSpeed(float(coef[0]), estimate, stderr, z, T, estimate if z > Z_MOVING else None)


def first_samples_start(series: Sequence, theta0: Sequence[float],
                        theta_dot0: Sequence[float]) -> tuple[list[float], list[float]] | None:
    """A model's initial state per run with each moving run's replaced by its first
    samples' (the cubic's θ(0) and θ̇(0)); None when no run starts moving.

    A model that lacks the effect behind the data trades a moving run's start for it
    (within the bounds of :mod:`.problem`); a candidate added to such a model is tried
    from both starts (see :func:`.screening.screen`), so that the trade does not hide it.

    Args:
        series: the runs (:class:`~platform_sim.diagnose.runs.Series`).
        theta0: [rad] per run.
        theta_dot0: [rad/s] per run (empty: all 0).
    """
    moving = [k for k, s in enumerate(series) if s.start.guess is not None]
    if not moving:
        return None
    th0 = list(theta0)
    dot0 = list(theta_dot0) or [0.0] * len(series)
    for k in moving:
        th0[k], dot0[k] = series[k].start.theta0, series[k].start.guess
    return th0, dot0
