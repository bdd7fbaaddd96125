"""Screening: every candidate of a round on a grid of magnitudes, added to the current
model, all in batched rollouts; the best grid point starts the candidate's fit.

The screening also picks each candidate's timestep: the coarsest of the ladder whose θ,
at the grid point that moves θ most, is within tolerance of the fine step's
(:func:`platform_sim.diagnose.timestep.tolerance`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from .. import effects as fx
from ..errors import InputError
from .candidates import Candidate, candidate_bounds, context, make_clipped
from .fit import Fit
from .problem import bic, residual
from .rollouts import Job, Simulator, measured, predict, true_start
from .runs import Series
from .start import first_samples_start
from .timestep import Choice, Timesteps, tolerance


def screen_grid(c: Candidate, series: Sequence[Series], dt: float) -> list[dict[str, float]]:
    """The parameter values tried for candidate c before its fit (dt: the fit's timestep
    [s]): its kind's grid (``EffectKind.screen_grid``; by default neutral ± 0.1 to 10
    scales, see :func:`platform_sim.effects.declare.default_grid`) within its fit bounds.
    The grid may be empty (an end stop with no room between the data and its bounds)."""
    return c.kind.screen_grid(c.where, candidate_bounds(c, series, dt), context(series, dt))


@dataclass
class Screen:
    """The best grid point of one candidate added to the current model.

    Attributes:
        cand: the candidate.
        values: its best grid values.
        rss: Σ r² there (θ0 and the current effects held).
        delta_bic: BIC there minus the current model's (an upper bound on the fitted ΔBIC).
        dt: the timestep its fit runs on [s].
        dt_error: RMS of (θ on the fit timestep − θ on the fine one) at the grid point
            that moves θ most, in units of σ̂ (0 when the fine step is used anyway).
        theta0, theta_dot0: the initial state of the best grid point, per run [rad,
            rad/s] (the current model's, or for runs that start moving their first
            samples', :func:`.start.first_samples_start`).
    """

    cand: Candidate
    values: dict
    rss: float
    delta_bic: float
    dt: float
    dt_error: float
    theta0: list[float] | None = None
    theta_dot0: list[float] | None = None


class GridPoint(NamedTuple):
    """One grid point of one candidate, as the model it makes."""

    cand: Candidate
    values: dict
    effects: list[fx.Effect]
    theta0: list[float]
    theta_dot0: list[float] | None = None


THETA0_NEAR = 5e-3
"""[rad] A model's θ0 farther than this from the first measured sample (sensor effects
undone) is not kept as the start of a candidate's fit."""


def theta0_for(effects: Sequence[fx.Effect], theta0: Sequence[float], series: Sequence[Series]) -> list[float]:
    """θ0 [rad] per run of ``series`` to start a model with ``effects`` from: the current
    model's θ0 where it is within ``THETA0_NEAR`` of the first measured sample with the
    sensor effects among ``effects`` undone, that value otherwise.

    A model without the right effect fits θ0 where it compensates (the frictionless
    baseline starts a slow push 3° away from its first sample), and a fit of the right
    effect started there can stay in a wrong basin (a platform stuck in the middle of
    the measured creep) that the measured θ(0) rules out.
    """
    out = []
    for th, s in zip(theta0, series):
        first = true_start(s, effects)
        out.append(th if abs(th - first) <= THETA0_NEAR else first)
    return out


def _run(sim: Simulator, items: Sequence[GridPoint], dt: float) -> list[list[np.ndarray]]:
    nrun = len(sim.series)
    jobs = [Job(it.effects, k, it.theta0[k], it.theta_dot0[k] if it.theta_dot0 else None)
            for it in items for k in range(nrun)]
    th = sim.true_theta(jobs, dt)
    return [[measured(th[i * nrun + k], sim.series[k], it.effects) for k in range(nrun)] for i, it in enumerate(items)]


def _choose_timesteps(sim: Simulator, points: list[GridPoint], preds: list, base: Fit, base_pred: list,
                      sigma: float, steps: Timesteps) -> None:
    """Fills ``steps.screened`` for the candidates of ``points`` not yet checked at
    base.dt: the coarsest step of the ladder (≤ base.dt) whose θ at the candidate's
    grid point that moves θ most is within tolerance of the fine step's."""
    worst: dict[Candidate, tuple[int, float]] = {}
    for i, pt in enumerate(points):
        dev = sum(float(np.nansum((p - b) ** 2)) for p, b in zip(preds[i], base_pred))
        if pt.cand not in worst or dev > worst[pt.cand][1]:
            worst[pt.cand] = (i, dev)
    check = [c for c in worst if (c, base.dt) not in steps.screened]
    if not check:
        return
    n = sum(s.n for s in sim.series)
    tol = tolerance(n)
    items = [points[worst[c][0]] for c in check]
    ref = _run(sim, items, steps.fine)
    chosen = {c: Choice(steps.fine, 0.0) for c in check}
    pending = list(range(len(check)))
    for dt in [d for d in steps.ladder if d <= base.dt * (1 + 1e-9) and not steps.is_fine(d)]:
        got = _run(sim, [items[j] for j in pending], dt) if dt != base.dt else [preds[worst[check[j]][0]] for j in pending]
        still = []
        for j, pj in zip(pending, got):
            err = math.sqrt(sum(float(np.nansum((a - b) ** 2)) for a, b in zip(pj, ref[j])) / n) / sigma
            if err <= tol:
                chosen[check[j]] = Choice(dt, err)
            else:
                still.append(j)
        pending = still
        if not pending:
            break
    for c in check:
        steps.screened[(c, base.dt)] = chosen[c]


def screen(pool: Sequence[Candidate], base: Fit, series: Sequence[Series], sim: Simulator, sigma: float,
           steps: Timesteps) -> list[Screen]:
    """Every candidate of ``pool`` on its grid, added to ``base``: batched rollouts.

    Args:
        pool: the candidates.
        base: the current model, scored on ``sim``'s runs.
        series: the whole runs (the grids are drawn from them).
        sim: the simulator of the runs to screen on (the short-horizon runs).
        sigma: σ̂ [rad].
        steps: the diagnosis's timesteps (updated with what each candidate needs).

    Returns:
        One :class:`Screen` per candidate that has a grid point, best ΔBIC first.
    """
    base_pred = predict(sim, base.effects, base.theta0, base.dt, base.theta_dot0 or None)
    points = []
    other = first_samples_start(sim.series, base.theta0, base.theta_dot0)
    for c in pool:
        for vals in screen_grid(c, series, base.dt):
            try:
                e = make_clipped(c, vals)
            except InputError:
                continue
            effs = [*base.effects, e]
            points.append(GridPoint(c, vals, effs, theta0_for(effs, base.theta0, series), base.theta_dot0))
            if other is not None:  # moving runs also from their first samples
                points.append(GridPoint(c, vals, effs, theta0_for(effs, other[0], series), other[1]))
    pool = list(dict.fromkeys(pt.cand for pt in points))  # those with a grid point
    preds = _run(sim, points, base.dt)
    dt_of = {c: min(base.dt, steps.need(c, base.dt)) for c in pool}
    err_of = {c: 0.0 for c in pool}
    if not steps.is_fine(base.dt):
        _choose_timesteps(sim, points, preds, base, base_pred, sigma, steps)
        for c in pool:
            dt, err = steps.screened[(c, base.dt)]
            if dt < dt_of[c]:
                dt_of[c] = dt
                steps.require(c, dt)
            err_of[c] = err
        by_dt: dict[float, list[int]] = {}
        for i, pt in enumerate(points):
            if dt_of[pt.cand] != base.dt:
                by_dt.setdefault(dt_of[pt.cand], []).append(i)
        for dt, idx in by_dt.items():
            for i, pf in zip(idx, _run(sim, [points[i] for i in idx], dt)):
                preds[i] = pf
    best: dict[Candidate, Screen] = {}
    for i, pt in enumerate(points):
        r = np.concatenate([residual(p[s.keep], s.theta[s.keep], sigma) for p, s in zip(preds[i], sim.series)])
        rss = float(r @ r)
        d = bic(rss, base.n, base.k + len(pt.cand.params)) - base.bic
        if pt.cand not in best or d < best[pt.cand].delta_bic:
            best[pt.cand] = Screen(pt.cand, dict(pt.values), rss, d, dt_of[pt.cand], err_of[pt.cand], pt.theta0,
                                   pt.theta_dot0)
    return sorted(best.values(), key=lambda s: s.delta_bic)
