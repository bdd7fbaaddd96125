"""Selection: stepwise forward selection with backward elimination.

Every candidate is fitted at every joint it applies to, jointly over all runs and within
its bounds, scored with BIC, and the best is added only if it lowers BIC by ``MARGIN``
(ΔBIC ≤ −10); after each addition any effect the others make unnecessary is dropped
(backward elimination); the selection stops when no candidate helps. Every candidate is
first fitted on each run's first ``SHORT_HORIZON`` seconds, then on the whole run.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from .. import effects as fx
from .. import simulation
from ..errors import InputError
from ..kinematics import LoopClosureError
from .candidates import LAG_MIN_STEPS, Candidate, catalogue, make_clipped
from .fit import Fit, evaluate, fit
from .noise import NOISE_FLOOR, estimate_noise
from .problem import Problem
from .rollouts import Simulator, fine_timestep, measured, predict
from .runs import Series
from .screening import Screen, screen, theta0_for
from .timestep import FIT_DT_MAX, Timesteps, tolerance

MARGIN = 10.0
"""A candidate is accepted when it lowers BIC by at least this much (ΔBIC ≤ −10);
candidates within this much of the best are reported as ambiguous with it."""
STAGE_A_ITERS = 8
"""Optimizer iterations every candidate gets in a round."""
POLISH_ITERS = 40
"""Further iterations for the contenders (see ``POLISH_WINDOW``)."""
POLISH_WINDOW = (3.0, 0.05)
"""A candidate not yet converged is fitted on when its ΔBIC is within
max(a · margin, b · |best ΔBIC|) of the round's best."""
SHORT_HORIZON = 0.2
"""[s] Every candidate is first fitted on each run's first 0.2 s, then on the whole run:
long runs that stick and slip depend so sharply on friction that a fit started from a
grid point on the whole run gets lost, while their first swing depends on it smoothly."""

log = logging.getLogger(__name__)


@dataclass
class Ranked:
    """One candidate's score in a round.

    Attributes:
        cand: the candidate.
        delta_bic: BIC of (current model + cand) minus the current model's.
        fit: its fit (None if it was not fitted: then delta_bic is the screen's).
        screen: its screening result.
    """

    cand: Candidate
    delta_bic: float
    fit: Fit | None
    screen: Screen


@dataclass
class Round:
    """One forward-selection step: the model it started from and every candidate's score,
    in ΔBIC order (fitted and screened together)."""

    base: Fit
    ranking: list[Ranked]
    accepted: Ranked | None
    ambiguous: list[Ranked] = field(default_factory=list)
    seconds: float = 0.0


@dataclass
class Found:
    """An effect in the final model and how it got there.

    Attributes:
        cand: the candidate.
        round: index of the round that added it.
        delta_bic: ΔBIC of that round (adding it to the model of the time).
        delta_bic_final: BIC of the final model minus that of the final model without
            it, refitted (> margin: it is needed). Set at the end.
        ambiguous: the candidates of its round within the margin of it.
    """

    cand: Candidate
    round: int
    delta_bic: float
    delta_bic_final: float | None = None
    ambiguous: list[Ranked] = field(default_factory=list)


@dataclass
class Selection:
    """What the selection ends with."""

    baseline: Fit
    final: Fit
    rounds: list[Round]
    found: list[Found]


def _allowed(c: Candidate, present: Sequence[Candidate]) -> bool:
    if c in present:
        return False
    # One lag and one pair of stops at most (the registry refuses a second).
    return not (c.name in ("actuator_lag", "end_stop") and any(p.name == c.name for p in present))


def _at_timestep_bound(f: Fit) -> bool:
    """An actuator_lag of f sits on its lower bound, ``LAG_MIN_STEPS`` timesteps."""
    return any(c.name == "actuator_lag" and e.values["tau"] <= LAG_MIN_STEPS * f.dt * (1 + 1e-6)
               for c, e in zip(f.cands, f.effects))


class Workflow:
    """The state of one diagnosis: the runs, the noise, the simulators and the fits.

    Args:
        series: the measured runs.
        cands: the catalogue to try (default: :func:`catalogue`).
        margin: ΔBIC a candidate must beat, and the ambiguity window.
        fit_dt_max: largest fit timestep [s].
        max_effects: most effects forward selection adds.
        nthread: rollout threads.
        progress: called with one line of text per step (or None).
    """

    def __init__(
        self, series: Sequence[Series], *, cands: Sequence[Candidate] | None = None, margin: float = MARGIN,
        fit_dt_max: float = FIT_DT_MAX, max_effects: int = 4, nthread: int | None = None,
        progress: Callable[[str], None] | None = None,
    ):
        self.series = list(series)
        self.cands = list(catalogue() if cands is None else cands)
        self.margin = float(margin)
        self.max_effects = int(max_effects)
        self.noise = estimate_noise(self.series)
        self.sigma = self.noise.sigma
        if self.sigma <= NOISE_FLOOR:
            raise InputError(f"diagnose: theta shows no measurement noise (its estimate is at the floor, "
                             f"{NOISE_FLOOR:g} rad): the scores and the verdict are relative to the noise, so "
                             "noise-free data cannot be diagnosed (simulated data: give them --noise-deg)")
        self.sim = Simulator(self.series, nthread=nthread)
        short = [s.head(SHORT_HORIZON) for s in self.series]
        self.has_short = any(a.n < 0.8 * b.n for a, b in zip(short, self.series))
        self.sim_short = Simulator(short, nthread=nthread) if self.has_short else self.sim
        self.steps = Timesteps(self.series, fit_dt_max, fine_timestep())
        self.progress = progress or (lambda msg: None)

    @property
    def fit_dt(self) -> float:
        return self.steps.fit

    @property
    def fine_dt(self) -> float:
        return self.steps.fine

    def close(self) -> None:
        self.sim.close()
        if self.sim_short is not self.sim:
            self.sim_short.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- fits ------------------------------------------------------------------------

    def refit(self, cands: Sequence[Candidate], values: Sequence[Mapping], theta0: Sequence[float], dt: float,
              max_iters: int = POLISH_ITERS, sim: Simulator | None = None) -> Fit:
        pb = Problem(self.sim if sim is None else sim, cands, self.sigma, dt)
        return fit(pb, pb.to_z(values, theta0), max_iters=max_iters)

    def fit_baseline(self) -> Fit:
        """The model without effects, each run's θ0 fitted.

        Raises:
            InputError: a run on which the model diverges from its first sample under
                the measured force, on the fit timestep and on the fine one.
        """
        theta0 = [float(s.theta[0]) for s in self.series]
        for dt in (self.fit_dt, self.fine_dt):
            bad = [k for k, th in enumerate(predict(self.sim, [], theta0, dt)) if not np.all(np.isfinite(th))]
            if not bad:
                break
        else:
            s = self.series[bad[0]]
            raise InputError(f"{s.source}: the MuJoCo model diverges under the measured force (|force| up to "
                             f"{float(np.max(np.abs(s.force))):g} N): no model can be fitted to this run "
                             "(is the force in N?)")
        return self.refit([], [], theta0, self.fit_dt)

    def predictions(self, f: Fit, dt: float | None = None) -> list[np.ndarray]:
        """The model's measured θ per run [rad] (on the fit's timestep unless dt is given)."""
        return predict(self.sim, f.effects, f.theta0, f.dt if dt is None else dt)

    def dt_error(self, f: Fit, dt: float | None = None) -> float:
        """RMS of (θ on timestep dt (default f's) − θ on the fine one) for f, in units of σ̂."""
        a, b = self.predictions(f, dt), self.predictions(f, self.fine_dt)
        d = np.concatenate([x - y for x, y in zip(a, b)])
        return float(np.sqrt(np.nanmean(d**2))) / self.sigma

    def checked(self, f: Fit) -> Fit:
        """f on the coarsest timestep of the ladder whose error on the whole runs is within
        tolerance (refitted there if that is finer than f's)."""
        tol = tolerance(f.n)
        if self.steps.is_fine(f.dt) or self.dt_error(f) <= tol:
            return f
        dt = next((d for d in self.steps.ladder if d < f.dt and self.dt_error(f, d) <= tol), self.fine_dt)
        self.progress(f"  {f.label()}: timestep {f.dt:g} s is off by more than {tol:.3f} x noise; refitting on {dt:g} s")
        for c in f.cands:
            self.steps.require(c, dt)
        return self.refit(f.cands, f.values(), f.theta0, dt, POLISH_ITERS)

    def _fit_candidate(self, current: Fit, sc: Screen, max_iters: int) -> Fit | None:
        """The whole-run fit of current + the screened candidate (None if it fails)."""
        cands = [*current.cands, sc.cand]
        dt = min(current.dt, sc.dt)
        values = [*current.values(), sc.values]
        try:
            effs = [*current.effects, make_clipped(sc.cand, sc.values)]
            theta0 = theta0_for(effs, current.theta0, self.series)
            t0 = time.perf_counter()
            if self.has_short:
                fs = self.refit(cands, values, theta0, dt, max_iters=max_iters, sim=self.sim_short)
                values, theta0 = fs.values(), fs.theta0
            f = self.refit(cands, values, theta0, dt, max_iters=max_iters)
            # A lag pressed against its timestep bound that still helps wants a shorter
            # tau than this step allows: down the ladder with it.
            while f.bic < current.bic and _at_timestep_bound(f) and not self.steps.is_fine(f.dt):
                finer = self.steps.finer(f.dt)
                self.steps.require(sc.cand, finer)
                f = self.refit(cands, f.values(), f.theta0, finer, max_iters=max_iters)
            log.debug("fit %s on %g s: %.2f s, %d evaluations, dBIC %.1f%s", sc.cand, f.dt, time.perf_counter() - t0,
                      f.nfev, f.bic - current.bic, "" if f.converged else " (not converged)")
            return f
        except (InputError, simulation.SimulationError, LoopClosureError) as exc:
            log.info("fit of %s failed: %s", sc.cand, exc)
            return None

    def _window(self, best: float) -> float:
        return max(POLISH_WINDOW[0] * self.margin, POLISH_WINDOW[1] * abs(best))

    # -- one round -------------------------------------------------------------------

    def round(self, current: Fit, number: int) -> Round | None:
        """One forward-selection step from ``current`` (None when no candidate is left)."""
        t0 = time.perf_counter()
        pool = [c for c in self.cands if _allowed(c, current.cands)]
        if not pool or len(current.cands) >= self.max_effects:
            return None
        base = evaluate(current, self.sim_short, self.sigma) if self.has_short else current
        screens = screen(pool, base, self.series, self.sim_short, self.sigma, self.steps)
        if not screens:
            return None
        log.debug("screening: %.2f s", time.perf_counter() - t0)
        # Every candidate on the fit timestep is fitted. One that needs a finer step (up
        # to 10x dearer) is fitted only when its screening score comes within the window
        # of the best screening score of the round (grid points against grid points).
        best_screen = min(sc.delta_bic for sc in screens)
        ranking = []
        for sc in screens:
            dear = sc.dt < self.fit_dt * (1 - 1e-9)
            if dear and sc.delta_bic > best_screen + self._window(best_screen):
                ranking.append(Ranked(sc.cand, sc.delta_bic, None, sc))
                continue
            f = self._fit_candidate(current, sc, STAGE_A_ITERS)
            ranking.append(Ranked(sc.cand, sc.delta_bic if f is None else f.bic - current.bic, f, sc))
        fitted = [r for r in ranking if r.fit is not None]
        if fitted:
            best = min(r.delta_bic for r in fitted)
            window = self._window(best)
            for r in fitted:
                if not r.fit.converged and r.delta_bic <= best + window:
                    t1 = time.perf_counter()
                    f = self.refit(r.fit.cands, r.fit.values(), r.fit.theta0, r.fit.dt, POLISH_ITERS)
                    log.debug("polish %s: %.2f s, %d evaluations, dBIC %.1f", r.cand, time.perf_counter() - t1,
                              f.nfev, f.bic - current.bic)
                    if f.bic <= r.fit.bic:
                        r.fit, r.delta_bic = f, f.bic - current.bic
            # The fits that decide the round, checked for their timestep on the whole runs.
            lead = min(r.delta_bic for r in fitted)
            for r in sorted(fitted, key=lambda r: r.delta_bic):
                if r.delta_bic - lead < self.margin:
                    g = self.checked(r.fit)
                    if g is not r.fit:
                        r.fit, r.delta_bic = g, g.bic - current.bic
        # The ranking in ΔBIC order; the screened-only scores (upper bounds) among them.
        ranking.sort(key=lambda r: r.delta_bic)
        fitted = [r for r in ranking if r.fit is not None]
        top = fitted[0] if fitted else None
        accepted = top if top is not None and top.delta_bic <= -self.margin else None
        rd = Round(current, ranking, accepted)
        if accepted is not None:
            rd.ambiguous = [r for r in fitted[1:] if r.delta_bic - accepted.delta_bic < self.margin]
        rd.seconds = time.perf_counter() - t0
        shown = ", ".join(f"{r.cand} {r.delta_bic:+.1f}" for r in ranking[:3])
        self.progress(f"round {number} ({rd.seconds:.1f} s): {shown}"
                      + (f" -> add {accepted.cand}" if accepted else " -> nothing helps"))
        return rd

    # -- elimination and the whole selection ------------------------------------------

    def without(self, f: Fit, i: int) -> Fit:
        """f refitted without its i-th effect."""
        cands = [c for j, c in enumerate(f.cands) if j != i]
        values = [v for j, v in enumerate(f.values()) if j != i]
        # Undo the removed sensor effect's share of θ0 (see theta0_for).
        theta0 = [float(measured(np.array([th]), s, [f.effects[i]])[0]) for th, s in zip(f.theta0, self.series)]
        return self.refit(cands, values, theta0, self.steps.for_cands(cands), POLISH_ITERS)

    def prune(self, f: Fit, found: list[Found]) -> Fit:
        """Backward elimination: drops every effect whose removal costs less than the margin
        (an effect added early that later ones make unnecessary)."""
        while len(f.cands) > 1:
            trials = [(self.without(f, i), i) for i in range(len(f.cands))]
            g, i = min(trials, key=lambda t: t[0].bic)
            if g.bic - f.bic >= self.margin:
                break
            self.progress(f"drop {f.cands[i]}: without it dBIC {g.bic - f.bic:+.1f} (the others explain it)")
            found[:] = [x for x in found if x.cand != f.cands[i]]
            f = g
        return f

    def select(self) -> Selection:
        """Stepwise selection from the baseline."""
        baseline = current = self.fit_baseline()
        self.progress(f"baseline: RMSE {math.degrees(current.rmse * self.sigma):.4f} deg, "
                      f"noise {math.degrees(self.sigma):.4f} deg")
        rounds: list[Round] = []
        found: list[Found] = []
        tried: set[tuple] = set()
        while len(rounds) < 2 * self.max_effects + 1:
            rd = self.round(current, len(rounds) + 1)
            if rd is None:
                break
            rounds.append(rd)
            if rd.accepted is None:
                break
            key = tuple(sorted(map(str, rd.accepted.fit.cands)))
            if key in tried:  # a set we have been at before: stop cycling
                break
            tried.add(key)
            found.append(Found(rd.accepted.cand, len(rounds) - 1, rd.accepted.delta_bic, ambiguous=rd.ambiguous))
            current = self.prune(rd.accepted.fit, found)
        self.finalize(current, found)
        return Selection(baseline, current, rounds, found)

    def finalize(self, final: Fit, found: Sequence[Found]) -> None:
        """Sets each found effect's ΔBIC in the final model (the final model without it)."""
        for x in found:
            x.delta_bic_final = self.without(final, final.cands.index(x.cand)).bic - final.bic
