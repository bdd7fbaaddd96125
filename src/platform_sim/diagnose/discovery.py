"""Discovery: the generalized force that no named effect accounts for, estimated from the
data, fitted by a sparse model, and added to the updated model as an explicit term.

The flow (:func:`discover`), run only when the effects found leave the residual above the
noise or structured (:func:`needs_discovery`):

1. **Smoothing** (:func:`smooth`): each run's θ, the sensor effects found undone, is
   smoothed by a quintic smoothing spline (``scipy.interpolate.UnivariateSpline``, k = 5)
   whose smoothing is set by the noise estimate: Σ (θ − spline)² = n σ̂² (Reinsch's
   criterion). The spline takes the sample times as they are, so irregular times need
   nothing special; its derivatives give θ̇ and θ̈. The ends of a run (``EDGE_S``) are
   left out, where a spline's derivatives are poorly determined.
2. **Inverse dynamics** (:func:`missing_force`): τ_missing = M(θ) (θ̈ − θ̈_model(t, θ, θ̇)),
   the generalized force about the column pivot that the analytic three-body model with the
   effects found (:func:`platform_sim.analytic.rhs`: mass matrix, Coriolis, gravity,
   damping, the generalized force S'(θ) F of the motor, and every effect) lacks at the
   smoothed state. With dry friction in the model, samples slower than ``STICK_SPEED`` are
   left out (a stuck joint's force is not its sliding law).
3. **Sparse fit** (:func:`sparse_fit`): τ_missing on the library of
   :mod:`.discovery_library` by sequentially thresholded least squares (STLSQ), the
   threshold chosen by BIC. The residual of an equation-error fit on smoothed data is
   correlated over the spline's window, so BIC counts effective samples
   n_eff = n / τ_int (τ_int the integrated autocorrelation time of the full library's
   residual). A cogging pair's pitch is fitted first by a scan (``PITCHES``) and counts as
   one more number. We use numpy rather than pysindy: the library is a dozen functions,
   and we need each term's units, where it acts and its name, which pysindy's polynomial
   feature names do not carry.
4. **The gap** (:func:`simulate_term`): the MuJoCo model with the effects found plus the
   discovered term, simulated forward from each run's fitted θ(0) with the measured force:
   the affine part c0 + c1 θ + c2 θ̇ as a ``general`` actuator with an affine bias on
   ``column_pivot`` (exactly what platform_updated.xml carries), every other term as
   ``qfrc_applied`` on that joint, set from the state before each step. BIC of θ with the
   term against BIC without it gives each §8 entry's ``delta_bic``.

A discovered term is reported under ``discovered`` (docs/conventions.md §8), never under
``effects``, and it never makes the diagnosis ``explained``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Sequence

import numpy as np
from scipy.optimize import minimize_scalar

from .. import analytic
from .. import effects as fx
from .discovery_library import (BASE_TERMS, PITCHES, Term, Vars, cogging_terms, evaluate_vars, matrix, resemblance,
                                signatures)
from .budget import Budget
from .discovery_sim import refine, simulate_term
from .problem import bic
from .residuals import EXPLAINED_RATIO, disagreement
from .rollouts import true_start
from .runs import Series

if TYPE_CHECKING:
    from .result import Diagnosis

EDGE_S = 0.01
"""Left out at each end of a run [s]: a smoothing spline's θ̈ is poorly determined there."""
STICK_SPEED = 0.05
"""Samples slower than this [rad/s] are left out when the model has dry friction."""
STRUCTURED_LAG1 = 0.5
"""A run's residual is structured when its lag-1 autocorrelation exceeds this (white: ≈ 0)."""
THRESHOLDS = tuple(np.geomspace(1e-3, 2.0, 40))
"""STLSQ thresholds on the standardized coefficients (coefficient × column RMS / RMS of τ)."""
COLLINEAR_R2 = 0.99
"""A library column that the columns before it reproduce to this share is left out."""


# ---------------------------------------------------------------------------------------
# 1-2: smoothing and inverse dynamics


@dataclass
class Estimate:
    """τ_missing along one run.

    Attributes:
        name: the run.
        t: sample times kept [s], shape (m,).
        vars: θ, θ̇, S, S', F there (:class:`Vars`).
        ddtheta: θ̈ of the spline [rad/s²], shape (m,).
        tau: τ_missing [N m], shape (m,).
    """

    name: str
    t: np.ndarray
    vars: Vars
    ddtheta: np.ndarray
    tau: np.ndarray


def smooth(t: np.ndarray, theta: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ, θ̇, θ̈ of the quintic smoothing spline with Σ residual² = n σ² at the times t.

    Args:
        t: sample times [s], shape (n,), increasing (any spacing).
        theta: θ [rad], shape (n,).
        sigma: the noise [rad].

    Returns:
        θ [rad], θ̇ [rad/s], θ̈ [rad/s²], each shape (n,).
    """
    # Imported here: scipy.interpolate adds 0.3 s to every command's start, and
    # discovery runs only where the vocabulary falls short.
    from scipy.interpolate import UnivariateSpline

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # FITPACK warns when it meets s only approximately
        sp = UnivariateSpline(t, theta, k=5, s=len(t) * sigma**2)
    return sp(t), sp.derivative(1)(t), sp.derivative(2)(t)


def _held(s: Series):
    """The measured force as a zero-order hold, a function of t [s] → [N]."""
    return lambda tt: float(s.force[max(int(np.searchsorted(s.t, tt, side="right")) - 1, 0)])


def _lag_state(t: np.ndarray, s: Series, tau: float) -> np.ndarray:
    """The actuator filter state u at times t [N]: the exact response of 1/(τ s + 1) from
    u(0) = 0 to the held force."""
    grid = np.union1d(s.t, t)
    F = np.array([_held(s)(x) for x in grid])
    u = np.zeros_like(grid)
    for i in range(1, grid.size):
        u[i] = F[i - 1] + (u[i - 1] - F[i - 1]) * math.exp(-(grid[i] - grid[i - 1]) / tau)
    return np.interp(t, grid, u)


def missing_force(s: Series, effects: Sequence[fx.Effect], sigma: float, outliers: Sequence[int] = ()) -> Estimate:
    """τ_missing along run s: the generalized force about the column pivot that the analytic
    model with ``effects`` lacks at the smoothed measured state (see the module doc).

    Args:
        s: the run.
        effects: the effects found (sensor effects are undone on θ first).
        sigma: the noise of θ [rad].
        outliers: sample indices to leave out.
    """
    a, b, delay = fx.sensor_affine(effects)
    keep = np.ones(s.n, bool)
    keep[np.asarray(list(outliers), dtype=int)] = False
    t, theta = s.t[keep] - delay, (s.theta[keep] - b) / a
    th, dth, ddth = smooth(t, theta, sigma / abs(a))
    inner = (t >= max(t[0], 0.0) + EDGE_S) & (t <= t[-1] - EDGE_S)
    model = fx.on_analytic(analytic.Model(params=s.params), [*s.known, *effects])
    if model.dry:  # dry friction (Stribeck's and load friction too) sticks: its rest is no sample of the law
        inner &= np.abs(dth) > STICK_SPEED
    t, th, dth, ddth = t[inner], th[inner], dth[inner], ddth[inner]
    force = _held(s)
    u = _lag_state(t, s, model.actuator_tau) if model.has_lag else None
    acc = np.empty_like(t)
    for i in range(t.size):
        y = (th[i], dth[i]) if u is None else (th[i], dth[i], u[i])
        acc[i] = analytic.rhs(float(t[i]), y, model, force)[1]
    M = analytic.terms(th, model).M
    F = np.array([force(x) for x in t])
    return Estimate(s.name, t, evaluate_vars(th, dth, F, s.params), ddth, M * (ddth - acc))


# ---------------------------------------------------------------------------------------
# 3: the sparse fit


@dataclass
class SparseFit:
    """The selected terms and their coefficients.

    Attributes:
        terms: the library the fit chose from.
        support: indices of the selected terms.
        coef: their coefficients, in each term's unit.
        bic: BIC on the effective samples.
        n_eff: effective samples.
        pitch_fitted: a cogging pair is selected (its pitch counts as a number).
        path: (threshold, support) of every distinct support on the STLSQ path.
    """

    terms: list[Term]
    support: list[int]
    coef: np.ndarray
    bic: float
    n_eff: float
    pitch_fitted: bool
    path: list[tuple[float, tuple[int, ...]]] = field(default_factory=list)

    @property
    def selected(self) -> list[tuple[Term, float]]:
        return [(self.terms[i], float(c)) for i, c in zip(self.support, self.coef)]


def _stlsq(Xn: np.ndarray, y: np.ndarray, lam: float, group: np.ndarray) -> tuple[int, ...]:
    """STLSQ on standardized columns: least squares, drop the terms whose |coefficient| is
    < lam, repeat. Columns of one group (a cogging pair: amplitude and phase) stay or go
    together, by the norm of their coefficients."""
    active = np.arange(Xn.shape[1])
    for _ in range(Xn.shape[1] + 1):
        c, *_ = np.linalg.lstsq(Xn[:, active], y, rcond=None)
        size = np.array([math.hypot(*c[group[active] == group[a]]) for a in active])
        small = size < lam
        if not np.any(small):
            break
        active = active[~small]
        if active.size == 0:
            break
    return tuple(int(i) for i in active)


def _tau_int(r: np.ndarray) -> float:
    """Integrated autocorrelation time [samples] of r: 1 + 2 Σ ρ_k up to the first ρ_k ≤ 0."""
    r = r - r.mean()
    denom = float(r @ r)
    if denom <= 0:
        return 1.0
    total = 1.0
    for k in range(1, min(r.size // 2, 500)):
        rho = float(r[k:] @ r[:-k]) / denom
        if rho <= 0:
            break
        total += 2 * rho
    return total


def sparse_fit(X: np.ndarray, y: np.ndarray, terms: Sequence[Term]) -> SparseFit:
    """STLSQ of y on the columns of X over ``THRESHOLDS``; the support with the lowest BIC
    (n_eff samples; the empty model included) wins.

    Args:
        X: library matrix, shape (n, m).  y: τ_missing, shape (n,).  terms: the m terms.
    """
    n = y.size
    scale = np.sqrt(np.mean(X**2, axis=0))
    scale[scale == 0] = 1.0
    ys = math.sqrt(float(np.mean(y**2))) or 1.0
    Xn, yn = X / scale, y / ys
    c_all, *_ = np.linalg.lstsq(Xn, yn, rcond=None)
    n_eff = max(n / _tau_int(yn - Xn @ c_all), 2.0)
    path: list[tuple[float, tuple[int, ...]]] = []
    group = np.array([j if t.pitch is None else -1 for j, t in enumerate(terms)])
    for lam in THRESHOLDS:
        sup = _stlsq(Xn, yn, lam, group)
        if not path or path[-1][1] != sup:
            path.append((float(lam), sup))
    best = None
    for sup in {()} | {p[1] for p in path}:
        if sup:
            c, *_ = np.linalg.lstsq(X[:, sup], y, rcond=None)
            r = y - X[:, sup] @ c
        else:
            c, r = np.zeros(0), y
        pitch = any(terms[i].pitch is not None for i in sup)
        score = bic(float(r @ r) * n_eff / n, int(round(n_eff)), len(sup) + pitch)
        if best is None or score < best.bic:
            best = SparseFit(list(terms), list(sup), c, score, n_eff, pitch, path)
    return best


def library(est: Sequence[Estimate]) -> tuple[list[Term], np.ndarray, np.ndarray]:
    """The library with the best cogging pitch (a scan of ``PITCHES`` with every other term
    present), its matrix over all runs and τ_missing: (terms, X, y)."""
    y = np.concatenate([e.tau for e in est])
    Xb = np.vstack([matrix(BASE_TERMS, e.vars) for e in est])

    def rss(log_p: float) -> float:
        X = np.hstack([Xb, np.vstack([matrix(cogging_terms(math.exp(log_p)), e.vars) for e in est])])
        c, *_ = np.linalg.lstsq(X, y, rcond=None)
        return float(np.sum((y - X @ c) ** 2))

    grid = np.log(PITCHES)
    i = int(np.argmin([rss(x) for x in grid]))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    best = cogging_terms(math.exp(minimize_scalar(rss, bounds=(lo, hi), method="bounded",
                                                  options={"xatol": 1e-5}).x))
    terms = list(BASE_TERMS) + list(best)
    X = np.hstack([Xb, np.vstack([matrix(best, e.vars) for e in est])])
    keep = independent(X)
    return [terms[i] for i in keep], X[:, keep], y


def independent(X: np.ndarray) -> list[int]:
    """The columns of X, in library order, that the ones kept before do not already
    reproduce (uncentered R² ≤ ``COLLINEAR_R2``): over ±25° cos θ is 1 to within 10 %, so
    a least-squares fit could trade one for the other with large cancelling coefficients;
    the simpler term, listed first, is kept."""
    keep: list[int] = []
    for j in range(X.shape[1]):
        x = X[:, j]
        xx = float(x @ x)
        if xx <= 0:
            continue
        if keep:
            c, *_ = np.linalg.lstsq(X[:, keep], x, rcond=None)
            r = x - X[:, keep] @ c
            if 1.0 - float(r @ r) / xx > COLLINEAR_R2:
                continue
        keep.append(j)
    return keep


# ---------------------------------------------------------------------------------------
# the entry point


@dataclass
class Discovery:
    """What discovery found, with the arrays its figures and checks need.

    Attributes:
        reason: why it ran (the residual left by the effects found).
        base_effects: the named effects the term is found on top of: the effects found, or
            none (the baseline) where the baseline with a term fits the data better (the
            effects found were then standing in for the missing force).
        estimates: τ_missing per run.
        fit: the sparse fit.
        entries: the §8 ``discovered`` entries.
        fitted: per run, the fitted term along ``estimates[k].t`` [N m].
        theta0: per run, θ(0) of the model with the term [rad] (refitted).
        dtheta0: per run, θ̇(0) [rad/s] (the diagnosis's; None: from rest).
        before_term: per run, measured θ of the base model without the term [rad].
        groups: per entry, the indices of its terms in ``selected``.
        after_term: per run, measured θ of the base model with the term [rad] (None: not simulated).
        xml_after: per run, the same with only the part the MJCF carries [rad].
        bic_named: BIC of θ with the effects found (the diagnosis's final model).
        bic_without, bic_with: BIC of θ of the base model without and with the term.
        stopped: what the time budget cut short (None: nothing).
    """

    reason: str
    base_effects: list[fx.Effect]
    estimates: list[Estimate]
    fit: SparseFit
    entries: list[dict]
    fitted: list[np.ndarray]
    theta0: list[float]
    before_term: list[np.ndarray]
    groups: list[list[int]]
    dtheta0: list[float] | None = None
    after_term: list[np.ndarray] | None = None
    xml_after: list[np.ndarray] | None = None
    bic_named: float | None = None
    bic_without: float | None = None
    bic_with: float | None = None
    stopped: str | None = None

    @property
    def selected(self) -> list[tuple[Term, float]]:
        return self.fit.selected


def needs_discovery(d: "Diagnosis") -> str | None:
    """Why discovery should run (the pooled RMSE above ``EXPLAINED_RATIO`` × σ̂, or a run
    whose residual is above it and structured, or a run that fails the verdict's
    ``at_noise`` or ``white`` check), or None."""
    for c in d.checks:
        if c.name in ("at_noise", "white") and c.tested and not c.passed:
            return f"run {c.subject} fails the {c.name} check: {c.detail}"
    ratio = d.rmse_after / d.sigma
    if ratio > EXPLAINED_RATIO:
        return f"the effects found leave the RMSE at {ratio:.2f} x the noise (> {EXPLAINED_RATIO:g})"
    for s, pred in zip(d.series, d.after):
        dis = disagreement(s, pred, d.sigma)
        if dis["rmse_over_noise"] > EXPLAINED_RATIO and dis["lag1_autocorr"] > STRUCTURED_LAG1:
            return (f"run {s.name}: the residual is {dis['rmse_over_noise']:.2f} x the noise and structured "
                    f"(lag-1 autocorrelation {dis['lag1_autocorr']:.2f})")
    return None


def _theta_bic(preds: Sequence[np.ndarray], series: Sequence[Series], sigma: float, k: int) -> float:
    """BIC of measured θ (residuals in units of σ̂) over all samples but the wild ones, as
    the fits score it."""
    r = np.concatenate([((p - s.theta) / sigma)[s.keep] for p, s in zip(preds, series)])
    return bic(float(r @ r), r.size, k) if np.all(np.isfinite(r)) else math.inf


def _expression(selected: Sequence[tuple[Term, float]]) -> str:
    return " + ".join(f"({c:.4g} {t.unit}) * {t.expression}" for t, c in selected) or "0"


def _n_numbers(selected: Sequence[tuple[Term, float]]) -> int:
    """The numbers a term fits: its coefficients, and a cogging pair's pitch."""
    return len(selected) + any(t.pitch is not None for t, _ in selected)


def _candidate(d: "Diagnosis", reason: str, base: list[fx.Effect], before, k0: int, outl, dtheta0,
               budget: Budget | None) -> Discovery | None:
    """Discovery on top of the named effects ``base`` (``before``: that model's θ)."""
    est = [missing_force(s, base, d.sigma, o) for s, o in zip(d.series, outl)]
    est = [e for e in est if e.t.size >= 10]
    if not est:
        return None
    terms, X, y = library(est)
    fit = sparse_fit(X, y, terms)
    if not fit.support:
        return None
    start = [true_start(s, base) for s in d.series]
    sel, theta0 = refine(d.series, base, start, d.fine_dt, fit.selected, d.sigma, dtheta0=dtheta0, budget=budget)
    for i, (t, _) in zip(fit.support, sel):
        fit.terms[i] = t
    fit.coef = np.array([c for _, c in sel])
    v_all = Vars(*(np.concatenate([getattr(e.vars, f) for e in est]) if f != "S0" else est[0].vars.S0
                   for f in Vars._fields))
    sig = signatures(d.series[0].params, v_all)
    groups: dict[str, list[int]] = {}
    for j, (t, _) in enumerate(sel):
        groups.setdefault(t.acts_on, []).append(j)
    entries = []
    for g in groups.values():
        part = [sel[j] for j in g]
        like, r2 = resemblance(matrix([t for t, _ in part], v_all) @ np.array([c for _, c in part]), sig)
        entries.append({"expression": _expression(part), "acts_on": part[0][0].acts_on,
                        "coefficients": {t.name: float(c) for t, c in part}, "units": {t.name: t.unit for t, _ in part},
                        "resembles": like, "resemblance_r2": float(r2), "delta_bic": None,
                        "on_top_of": [str(e) for e in base]})
    fitted = [matrix([t for t, _ in sel], e.vars) @ fit.coef for e in est]
    disc = Discovery(reason, base, est, fit, entries, fitted, theta0, before, list(groups.values()))
    disc.bic_without = _theta_bic(before, d.series, d.sigma, k0)
    disc.dtheta0 = dtheta0
    disc.after_term = simulate_term(d.series, base, theta0, d.fine_dt, sel, dtheta0=dtheta0)
    disc.bic_with = _theta_bic(disc.after_term, d.series, d.sigma, k0 + _n_numbers(sel))
    return disc


def _finish(d: "Diagnosis", disc: Discovery, k0: int) -> None:
    """Each entry's ΔBIC (the model with every term minus the model without this entry's)
    and the run of the part the MJCF carries."""
    sel = disc.selected

    def run(subset, affine_only=False):
        return simulate_term(d.series, disc.base_effects, disc.theta0, d.fine_dt, subset, affine_only,
                             dtheta0=disc.dtheta0)

    for entry, g in zip(disc.entries, disc.groups):
        others = [sel[j] for j in range(len(sel)) if j not in g]
        without = (_theta_bic(run(others), d.series, d.sigma, k0 + _n_numbers(others)) if others
                   else disc.bic_without)
        entry["delta_bic"] = disc.bic_with - without
    disc.xml_after = disc.after_term if all(t.affine is not None for t, _ in sel) else run(sel, True)


def discover(d: "Diagnosis", budget: Budget | None = None) -> Discovery | None:
    """Runs discovery on a diagnosis when it needs it (:func:`needs_discovery`), leaving
    ``d`` as it is: its result goes into the diagnosis as ``discovery`` (and its
    ``entries`` as ``discovered``, §8), which ``diagnose`` assembles.

    The term is found on top of the effects found and, when there are any, also on top of
    the baseline; the one whose model with the term scores the lower BIC on θ (simulated
    forward, every fitted number counted) is kept (``on_top_of`` in each entry).

    Args:
        d: the diagnosis, with the effects found.
        budget: once it has run out, discovery stops at the next stage (``stopped``
            says where; None: unbounded).

    Returns:
        The :class:`Discovery`, or None when the residual needs none, or no term helps
        (its model scores no better than the one without it).
    """
    reason = needs_discovery(d)
    if reason is None:
        return None
    outl = d.outliers if len(d.outliers) == len(d.series) else [()] * len(d.series)
    bases = [(list(d.effects), d.after, d.final)]
    if d.effects:
        bases.append(([], d.before, d.baseline))
    best, stopped = None, None
    for base, before, f in bases:
        k0, dtheta0 = f.k, [float(x) for x in f.theta_dot0] or None
        what = "discovery on top of " + (", ".join(map(str, base)) or "the baseline")
        if budget is not None and budget.spent(what):
            stopped = what + " (time budget)"
            break
        cand = _candidate(d, reason, base, before, k0, outl, dtheta0, budget)
        if cand is not None and (best is None or cand.bic_with < best[0].bic_with):
            best = (cand, k0)
    if best is None or not best[0].bic_with < best[0].bic_without:
        return None
    disc, k0 = best
    disc.stopped = stopped
    disc.bic_named = _theta_bic(d.after, d.series, d.sigma, d.final.k)
    _finish(d, disc, k0)
    for entry in disc.entries:
        entry["delta_bic_vs_effects_found"] = disc.bic_with - disc.bic_named
    return disc
