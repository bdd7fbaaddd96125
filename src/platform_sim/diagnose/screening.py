"""Screening: every candidate of a round scored cheaply against the current model, all
in batched rollouts; the best point found starts the candidate's fit, and the score says
whether the fit is worth making.

Two scores, both on the screening runs (the short horizon, see :mod:`.selection`):

- The **linear step** (:func:`linear_steps`): the Jacobian of the residuals at the
  current model with the candidate added at its neutral values (the current model's
  columns once per round, then ``LINEAR_STEP`` secants for each parameter of the
  candidate), the bounded Gauss–Newton step it gives (every θ(0), θ̇(0) and current
  effect refitted with it: a current effect fitted without the candidate compensates
  for it), the ΔBIC that step predicts (``Screen.predicted``), and the model at the
  step, simulated: what the step achieves. One Jacobian column per parameter: the score test of forward
  selection.
- The **grid** (:func:`screen_grid`), for the candidates whose linear step cannot be
  trusted (:func:`_trusted`): no response at neutral (an end stop out of reach), or a
  step that achieves less than ``TRUST`` of what it predicts (a payload or a spring,
  whose coordinates are singular at neutral).

The screening also picks the timestep of each candidate that is to be fitted
(:func:`choose_timesteps`): the coarsest of the ladder whose θ, at the screening point
that moves θ most, is within tolerance of the fine step's
(:func:`platform_sim.diagnose.timestep.tolerance`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple, Sequence

import mujoco
import numpy as np

from .. import effects as fx
from ..errors import InputError
from .candidates import Candidate, candidate_bounds, context, make_clipped
from .fit import FD_EPS, Fit
from .problem import Problem, bic, predict_many, residual
from .rollouts import Job, Simulator, measured, predict, true_start
from .runs import Series
from .start import first_samples_start
from .timestep import Choice, Timesteps, tolerance

LINEAR_STEP = 0.3
"""Secant step of a candidate's own coordinates in its linear step [its ``ParamInfo.scale``
s]: a finite step, so that a response that starts with a kink (dry friction) is seen."""
TRUST = 0.5
"""A linear step is trusted when the model at the step achieves at least this share of
the BIC it predicts (or it predicts no gain)."""
HALF_STEP_FACTOR = 2.0
"""The timestep error of a screening point is taken as at most this times its θ's RMS
difference from the run on the step half as long (exact for an error that falls as the
step; RK4's falls faster where the motion is smooth); above the tolerance, it is
measured against the fine step instead."""
SILENT = 1e-3
"""A candidate column whose secant moves the residuals by less than this [σ̂, RMS over
the samples times √n] sees nothing: the linear step is not trusted (an end stop out of
reach), and the grid is screened instead."""


def screen_grid(c: Candidate, series: Sequence[Series], dt: float) -> list[dict[str, float]]:
    """The parameter values tried for candidate c before its fit (dt: the fit's timestep
    [s]): its kind's grid (``EffectKind.screen_grid``; by default neutral ± 0.1 to 10
    scales, see :func:`platform_sim.effects.declare.default_grid`) within its fit bounds.
    The grid may be empty (an end stop with no room between the data and its bounds)."""
    return c.kind.screen_grid(c.where, candidate_bounds(c, series, dt), context(series, dt))


@dataclass
class Screen:
    """The best screening point of one candidate added to the current model.

    Attributes:
        cand: the candidate.
        values: its values there.
        rss: Σ r² there.
        delta_bic: BIC there minus the current model's (an upper bound on the fitted ΔBIC;
            where its linear step predicts no gain, that prediction: not simulated).
        dt: the timestep its fit runs on [s].
        dt_error: RMS of (θ on the fit timestep − θ on the fine one) at the screening
            point that moves θ most, in units of σ̂ (0 when the fine step is used anyway,
            or the timestep was not checked: the candidate was not to be fitted).
        theta0, theta_dot0: the initial state there, per run [rad, rad/s].
        predicted: the ΔBIC its linear step predicts (None: no linear step).
        trusted: its linear step stands for it (:func:`_trusted`): its grid is not needed.
        points: every point screened for it, and their predictions (for the timestep
            check).
        gridded: its grid has been screened (:func:`screen_grids`).
    """

    cand: Candidate
    values: dict
    rss: float
    delta_bic: float
    dt: float
    dt_error: float
    theta0: list[float] | None = None
    theta_dot0: list[float] | None = None
    predicted: float | None = None
    trusted: bool = False
    points: list = field(default_factory=list, repr=False)
    gridded: bool = False
    n: int = 0
    """The samples of the screening runs (``rss`` is over them)."""

    @property
    def rmse(self) -> float:
        """RMS residual at the best point [σ̂] over the screening runs."""
        return math.sqrt(self.rss / self.n) if self.n else math.inf

    @property
    def simulated(self) -> bool:
        """Its score is of a model simulated (else the prediction of its linear step)."""
        return bool(self.points)

    @property
    def promise(self) -> float:
        """The better of its screening score and its linear prediction: what a fit might
        reach (the selection fits the candidates whose promise may decide the round)."""
        return self.delta_bic if self.predicted is None else min(self.delta_bic, self.predicted)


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


def choose_timesteps(screens: Sequence[Screen], sim: Simulator, base: Fit, sigma: float,
                     steps: Timesteps) -> None:
    """The timestep of each screened candidate (to be fitted), in place: the coarsest step
    of the ladder (≤ base.dt) whose θ at the candidate's screening point that moves θ
    most is within tolerance of the fine step's (``steps.screened`` keeps each choice for
    later rounds); a candidate that needs a finer step than base.dt has its screening
    points simulated again there (its ``delta_bic`` and best point updated)."""
    if steps.is_fine(base.dt) or not screens:
        return
    base_pred = predict(sim, base.effects, base.theta0, base.dt, base.theta_dot0 or None)
    worst: dict[Candidate, tuple[GridPoint, list]] = {}
    for sc in screens:
        devs = [sum(float(np.nansum((p - b) ** 2)) for p, b in zip(pred, base_pred)) for _, pred in sc.points]
        worst[sc.cand] = sc.points[int(np.argmax(devs))]
    check = [c for c in worst if (c, base.dt) not in steps.screened]
    n = sum(s.n for s in sim.series)
    tol = tolerance(n)

    def rms(a, b) -> float:
        return math.sqrt(sum(float(np.nansum((x - y) ** 2)) for x, y in zip(a, b)) / n) / sigma

    half = base.dt / 2
    if check and not steps.is_fine(half):
        # The step half as long first: with an error falling at least as fast as the
        # step (RK4: as its fourth power where the motion is smooth, as the step itself
        # across the kinks of dry friction), the error of base.dt is at most twice its
        # difference from it, and ten times the steps of the fine one are spared.
        for c, pred in zip(check, _run(sim, [worst[c][0] for c in check], half)):
            est = HALF_STEP_FACTOR * rms(worst[c][1], pred)
            if est <= tol:
                steps.screened[(c, base.dt)] = Choice(base.dt, est)
        check = [c for c in check if (c, base.dt) not in steps.screened]
    if check:
        items = [worst[c][0] for c in check]
        ref = _run(sim, items, steps.fine)
        chosen = {c: Choice(steps.fine, 0.0) for c in check}
        pending = list(range(len(check)))
        for dt in [d for d in steps.ladder if d <= base.dt * (1 + 1e-9) and not steps.is_fine(d)]:
            got = (_run(sim, [items[j] for j in pending], dt) if dt != base.dt
                   else [worst[check[j]][1] for j in pending])
            still = []
            for j, pj in zip(pending, got):
                err = rms(pj, ref[j])
                if err <= tol:
                    chosen[check[j]] = Choice(dt, err)
                else:
                    still.append(j)
            pending = still
            if not pending:
                break
        for c in check:
            steps.screened[(c, base.dt)] = chosen[c]
    for sc in screens:
        dt, err = steps.screened[(sc.cand, base.dt)]
        sc.dt_error = err
        need = min(base.dt, steps.need(sc.cand, base.dt))
        if dt < need:
            steps.require(sc.cand, dt)
            need = dt
        if need < sc.dt:
            # Its best point scored again on the step it needs (the others only ranked it).
            sc.dt = need
            best = next(pt for pt, _ in sc.points if pt.values == sc.values and list(pt.theta0) == sc.theta0)
            sc.points = list(zip([best], _run(sim, [best], need)))
            _best_of(sc, base, sim, sigma)


def _score(pt_pred: list, sim: Simulator, sigma: float) -> float:
    """Σ r² of one point's predictions over the screening runs."""
    r = np.concatenate([residual(p[s.keep], s.theta[s.keep], sigma) for p, s in zip(pt_pred, sim.series)])
    return float(r @ r)


def _best_of(sc: Screen, base: Fit, sim: Simulator, sigma: float) -> None:
    """Sets sc's best point (values, rss, delta_bic, θ0, θ̇0) from its points."""
    k = base.k + len(sc.cand.params)
    best = None
    for pt, pred in sc.points:
        rss = _score(pred, sim, sigma)
        if best is None or rss < best[0]:
            best = (rss, pt)
    rss, pt = best
    sc.values, sc.rss, sc.delta_bic, sc.n = dict(pt.values), rss, bic(rss, base.n, k) - base.bic, base.n
    sc.theta0, sc.theta_dot0 = list(pt.theta0), (list(pt.theta_dot0) if pt.theta_dot0 else None)


class Linear(NamedTuple):
    """One candidate's linear step (see the module docstring)."""

    point: GridPoint
    """The model at the step."""
    predicted: float
    """The ΔBIC the linear model predicts there."""
    rss: float
    """The Σ r² it predicts there."""
    silent: int
    """How many of the candidate's columns see nothing."""
    size: int
    """The candidate's columns."""


def linear_steps(pool: Sequence[Candidate], base: Fit, sim: Simulator, sigma: float) -> dict[Candidate, Linear]:
    """The linear step of every candidate of ``pool`` added to ``base`` on ``sim``'s runs
    (see the module docstring), in one batched rollout call: the current model's columns
    and every candidate's secants, each from the current model (a candidate at its
    neutral values is the current model, or within a step of it: an actuator lag of
    ``LAG_MIN_STEPS`` timesteps)."""
    pb0 = Problem(sim, base.cands, sigma, base.dt)
    z0 = pb0.to_z(base.values(), base.theta0, base.theta_dot0 or None)
    lo0, hi0 = pb0.bounds_z()
    p0 = pb0.n_effect
    h0 = np.where(z0 + FD_EPS <= hi0, FD_EPS, -FD_EPS)
    probs, Zs = [], []
    for c in pool:
        pc = Problem(sim, [*base.cands, c], sigma, base.dt)
        try:
            zc = pc.to_z([*base.values(), c.neutral()], base.theta0, base.theta_dot0 or None)
            pc.unpack(zc)
        except InputError:
            continue
        p = pc.codecs[-1].size
        _, hi = pc.bounds_z()
        cols = []
        for j in range(p0, p0 + p):
            z = zc.copy()
            z[j] += LINEAR_STEP if zc[j] + LINEAR_STEP <= hi[j] else -LINEAR_STEP
            cols.append(z)
        probs.append(pc)
        Zs.append((zc, cols))
    Z0 = np.concatenate([z0[:, None], z0[:, None] + np.diag(h0)], axis=1)
    preds = predict_many([(pb0, Z0)] + [(pc, np.stack(cols, axis=1)) for pc, (_, cols) in zip(probs, Zs)])
    R0 = np.concatenate(pb0.blocks_of(preds[0]))
    r = R0[:, 0]
    J0 = (R0[:, 1:] - r[:, None]) / h0[None, :]
    out: dict[Candidate, Linear] = {}
    for pc, (zc, cols), pred in zip(probs, Zs, preds[1:]):
        R = np.concatenate(pc.blocks_of(pred))
        p = pc.codecs[-1].size
        steps_c = np.array([z[p0 + j] - zc[p0 + j] for j, z in enumerate(cols)])
        Jc = (R - r[:, None]) / steps_c[None, :]
        silent = int(np.count_nonzero(np.linalg.norm(R - r[:, None], axis=0) < SILENT))
        J = np.concatenate([J0[:, :p0], Jc, J0[:, p0:]], axis=1)
        lo, hi = pc.bounds_z()
        dz = _box_gauss_newton(J, r, lo - zc, hi - zc)
        effs, th0, dot0 = pc.unpack(np.clip(zc + dz, lo, hi))
        c = pc.cands[-1]
        pt = GridPoint(c, dict(effs[-1].values), effs, th0, dot0 if pc.moving else None)
        rss = float(np.sum((r + J @ dz) ** 2))
        out[c] = Linear(pt, bic(rss, pc.n, pc.k) - base.bic, rss, silent, p)
    return out


def _box_gauss_newton(J: np.ndarray, r: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """argmin ‖r + J dz‖² within lower ≤ dz ≤ upper (columns scaled to unit norm; a
    column that is zero gets no step), by MuJoCo's box QP."""
    norms = np.linalg.norm(J, axis=0)
    live = norms > 0
    dz = np.zeros(J.shape[1])
    if not np.any(live):
        return dz
    D = 1.0 / norms[live]
    Js = J[:, live] * D[None, :]
    n = Js.shape[1]
    H = Js.T @ Js
    H += 1e-12 * np.trace(H) / n * np.eye(n)
    g = Js.T @ r
    res = np.zeros(n)
    scratch = np.zeros(n * (n + 7))
    if mujoco.mju_boxQP(res, scratch, None, np.ascontiguousarray(H), g, lower[live] / D, upper[live] / D) < 0:
        return dz
    dz[live] = res * D
    return dz


def _trusted(lin: Linear, achieved: float, min_gain: float) -> bool:
    """Whether a linear step stands for the candidate (else its grid is screened too):
    not when none of its columns sees anything (an end stop out of reach); when it
    predicts a gain of less than ``min_gain`` (a column that sees nothing, the speed of a
    Stribeck law without an excess, a payload's mass at the pivot, matters only with the
    others); otherwise only when every column sees something and the step achieves at
    least ``TRUST`` of the gain it predicts (``achieved``: its ΔBIC, simulated)."""
    if lin.silent == lin.size:
        return False
    if lin.predicted > -min_gain:
        return True
    return lin.silent == 0 and achieved <= TRUST * lin.predicted


def screen(pool: Sequence[Candidate], base: Fit, series: Sequence[Series], sim: Simulator, sigma: float,
           steps: Timesteps, min_gain: float = 5.0) -> list[Screen]:
    """Every candidate of ``pool`` added to ``base``, scored by its linear step and, where
    that is not to be trusted, its grid: batched rollouts (see the module docstring).

    Args:
        pool: the candidates.
        base: the current model, scored on ``sim``'s runs.
        series: the whole runs (the grids are drawn from them).
        sim: the simulator of the runs to screen on (the short-horizon runs).
        sigma: σ̂ [rad].
        steps: the diagnosis's timesteps (what each candidate is known to need).
        min_gain: a linear step that predicts a smaller gain in BIC stands for its
            candidate (:func:`_trusted`; the selection's least bar for a fit).

    Returns:
        One :class:`Screen` per candidate that has a screening point, best promise first
        (their timesteps are not checked: :func:`choose_timesteps`).
    """
    lin = {c: x for c, x in linear_steps(pool, base, sim, sigma).items() if x.silent < x.size}
    # Only the steps that predict a gain are simulated: a step that does not is trusted
    # (its promise cannot reach the selection's bar), and scored by its prediction.
    pts = [lin[c].point for c in pool if c in lin and lin[c].predicted <= -min_gain]
    got = {pt.cand: [(pt, pred)] for pt, pred in zip(pts, _run(sim, pts, base.dt))}

    def achieved(c):
        return bic(_score(got[c][0][1], sim, sigma), base.n, base.k + len(c.params)) - base.bic

    out = []
    for c in pool:
        if c not in lin:
            continue
        x = lin[c]
        sc = Screen(c, {}, math.inf, math.inf, min(base.dt, steps.need(c, base.dt)), 0.0, predicted=x.predicted,
                    trusted=c not in got or _trusted(x, achieved(c), min_gain), points=got.get(c, []))
        if c not in got:  # scored by its prediction
            pt = x.point
            sc.values, sc.rss, sc.delta_bic, sc.n = dict(pt.values), x.rss, x.predicted, base.n
            sc.theta0, sc.theta_dot0 = list(pt.theta0), (list(pt.theta_dot0) if pt.theta_dot0 else None)
        out.append(sc)
    # Those the linear step does not see at all are screened on their grid now; the
    # others it does not stand for, when they are to be fitted (screen_grids).
    out += screen_grids([Screen(c, {}, math.inf, math.inf, min(base.dt, steps.need(c, base.dt)), 0.0)
                         for c in pool if c not in lin], base, series, sim)
    for sc in out:
        if sc.points:
            _best_of(sc, base, sim, sigma)
    out = [sc for sc in out if sc.values]
    return sorted(out, key=lambda sc: sc.promise)


def screen_grids(screens: Sequence[Screen], base: Fit, series: Sequence[Series], sim: Simulator,
                 sigma: float | None = None) -> list[Screen]:
    """Each screen's grid (:func:`screen_grid`) added to its points, all in one batched
    rollout; marks them gridded (``trusted`` is then moot) and, given σ̂, sets their
    best points. Returns ``screens``."""
    points = []
    other = first_samples_start(sim.series, base.theta0, base.theta_dot0)
    todo = [sc for sc in screens if not sc.gridded]
    for sc in todo:
        c = sc.cand
        sc.gridded = True
        for vals in screen_grid(c, series, base.dt):
            try:
                e = make_clipped(c, vals)
            except InputError:
                continue
            effs = [*base.effects, e]
            points.append(GridPoint(c, vals, effs, theta0_for(effs, base.theta0, series), base.theta_dot0))
            if other is not None:  # moving runs also from their first samples
                points.append(GridPoint(c, vals, effs, theta0_for(effs, other[0], series), other[1]))
    by = {sc.cand: sc for sc in todo}
    for pt, pred in zip(points, _run(sim, points, base.dt)):
        by[pt.cand].points.append((pt, pred))
    if sigma is not None:
        for sc in todo:
            if sc.points:
                _best_of(sc, base, sim, sigma)
    return list(screens)
