"""Selection: stepwise forward selection with backward elimination.

Every candidate is fitted at every joint it applies to, jointly over all runs and within
its bounds, scored with BIC, and the best is added only if it lowers BIC by ``MARGIN``
(ΔBIC ≤ −10); after each addition any effect the others make unnecessary is dropped
(backward elimination); the selection stops when no candidate helps. Every candidate is
first fitted on each run's first ``SHORT_HORIZON`` seconds, then on the whole run.

Every candidate of a round is fitted, in screening order, while the time budget lasts
(:mod:`.budget`): the screening score comes from the first ``SHORT_HORIZON`` seconds on
a grid, and says little about a fit on the whole runs (dry friction that sticks at every
velocity reversal of a square-wave force scores badly on the grid and best once
fitted), so it only orders the fits. A candidate left unfitted (the budget ran out, its
fit failed, no grid value was admissible) is listed in ``Round.not_fitted`` with why.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from .. import simulation
from ..errors import InputError
from ..kinematics import LoopClosureError
from .budget import Budget
from .candidates import Candidate, catalogue, make_clipped
from .fit import Fit, evaluate, fit
from .noise import NOISE_FLOOR, estimate_noise
from .problem import Problem
from .rollouts import Simulator, fine_timestep, measured, predict
from .runs import Series
from .screening import HALF_STEP_FACTOR, Screen, choose_timesteps, screen, screen_grids, theta0_for
from .timestep import FIT_DT_MAX, Timesteps, tolerance

MARGIN = 10.0
"""A candidate is accepted when it lowers BIC by at least this much (ΔBIC ≤ −10);
candidates within this much of the best are reported as ambiguous with it."""
STAGE_A_ITERS = 8
"""Optimizer iterations every candidate gets in a round."""
POLISH_ITERS = 40
"""Further iterations for the contenders (see ``POLISH_WINDOW``)."""
POLISH_WINDOW = (3.0, 0.05)
"""The contenders of a round: the leader and the candidates whose ΔBIC is within
max((a − 1) · margin, b · |best ΔBIC|) of what decides the round (−margin, or the leader's
ΔBIC + margin once it passes the margin). They are settled: refitted on their accurate
timestep, or fitted on (``POLISH_ITERS``) when not yet converged."""
NESTED_REASON = "nested"
"""How a ``not_fitted`` reason begins when the special case decided it."""
SCREENED_REASON = "screened out"
"""How a ``not_fitted`` reason begins when the screening decided it (see ``FIT_SHARE``)."""
FIT_SHARE = 0.5
"""A candidate is fitted when its promise (:attr:`Screen.promise`: the better of its best
screening score and the ΔBIC its linear step predicts) reaches this share of the best
screening score of its round (of a model simulated), or of −margin while none reaches
the margin; the others are listed in ``not_fitted`` as screened out. A candidate short
of half the best would have to gain more than twice its promise, and more than twice
what the leader gains over its own, to matter. That is a margin, not a bound: most
fits gain less than twice their promise (dry friction at the motor pivot under square
waves: 1.96), but on the benchmark's sets the load friction at the motor pivot gained
a little more (two-effect set, round 1) and the true Stribeck law at the shaft pin
several times its promise (the Stribeck set, where that promise was the round's best
and set the bar)."""
BUDGET_REASON = "time budget"
"""How a ``not_fitted`` reason begins when the time budget left the fit undone."""
NESTED, BUDGET, NO_START, FAILED, SCREENED = "nested", "budget", "no_start", "failed", "screened"
"""A ``not_fitted`` entry's ``cause`` (what the verdict reads; ``reason`` is for people):
its special case decided it, the time budget left it undone, no admissible start, its
fit failed, the screening found its promise short of the bar (``FIT_SHARE``)."""
SHORT_HORIZON = 0.2
"""[s] Every candidate is first fitted on each run's first 0.2 s, then on the whole run:
long runs that stick and slip depend so sharply on friction that a fit started from a
grid point on the whole run gets lost, while their first swing depends on it smoothly."""

SHORT_SHARE = 0.6
"""The short-horizon stage (screening and first fits on the first ``SHORT_HORIZON`` s)
is used only where those hold at most this share of the samples."""

log = logging.getLogger(__name__)


@dataclass
class Ranked:
    """One candidate's score in a round.

    Attributes:
        cand: the candidate.
        delta_bic: BIC of (current model + cand) minus the current model's.
        fit: its fit (None if it was not fitted: then delta_bic is the screen's).
        screen: its screening result.
        settled: see below.
    """

    cand: Candidate
    delta_bic: float
    fit: Fit | None
    screen: Screen
    settled: bool = False
    """Its fit is on its accurate timestep and polished (a contender of its round);
    otherwise it is the first fit on the fit timestep, scored against the current model
    there."""

    @property
    def scored_by(self) -> str:
        """How its ΔBIC was had: ``fit`` (settled), ``fit on DT s, not settled``, ``fit on
        the first H s`` (fitted on the short horizon, scored on the whole runs),
        ``screen`` (its best screening point) or ``linear prediction`` (what its linear
        step predicts: no gain worth simulating)."""
        if self.fit is None:
            return "screen" if self.screen.simulated else "linear prediction"
        if self.fit.scored_only:
            return f"fit on the first {SHORT_HORIZON:g} s"
        return "fit" if self.settled else f"fit on {self.fit.dt:g} s, not settled"


@dataclass
class Round:
    """One forward-selection step: the model it started from and every candidate's score,
    in ΔBIC order (fitted and screened together)."""

    base: Fit
    ranking: list[Ranked]
    accepted: Ranked | None
    ambiguous: list[Ranked] = field(default_factory=list)
    seconds: float = 0.0
    not_fitted: list[dict] = field(default_factory=list)
    """The candidates of the round never fitted: ``{"candidate", "reason", "round"}``."""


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
    not_fitted: list[dict] = field(default_factory=list)
    """Every candidate of every round (started or not) never fitted, with why."""


def _allowed(c: Candidate, present: Sequence[Candidate]) -> bool:
    if c in present:
        return False
    # A kind a model may hold once (a lag, a pair of stops): the registry refuses a second.
    return not (c.kind.once and any(p.name == c.name for p in present))


def _inner(c: Candidate) -> Candidate | None:
    """The candidate at c's joint that is c's special case (``EffectKind.nests``), if any."""
    return Candidate(c.kind.nests.inner, c.where) if c.kind.nests else None


def _nested_first(screens: Sequence[Screen]) -> list[Screen]:
    """The screening order, with each special case moved just before the candidate that
    nests it (:func:`_inner`), so that its fit is known when that one's turn comes."""
    out = list(screens)
    for sc in list(out):
        inner = _inner(sc.cand)
        j = next((k for k, x in enumerate(out) if x.cand == inner), None) if inner else None
        i = out.index(sc)
        if j is not None and j > i:
            out.insert(i, out.pop(j))
    return out


def _at_timestep_bound(f: Fit) -> bool:
    """An effect of f sits on a bound set by the timestep (``EffectKind.min_steps``: an
    actuator lag of half a step)."""
    return any(c.kind.at_step_bound(e.values, f.dt) for c, e in zip(f.cands, f.effects))


class Workflow:
    """The state of one diagnosis: the runs, the noise, the simulators and the fits.

    Args:
        series: the measured runs.
        cands: the catalogue to try (default: :func:`catalogue`).
        margin: ΔBIC a candidate must beat, and the ambiguity window.
        fit_dt_max: largest fit timestep [s].
        max_effects: most effects forward selection adds.
        nthread: rollout threads (:class:`.rollouts.Simulator`).
        progress: called with one line of text per step (or None).
        budget: the time budget the selection checks between fits (default: unbounded).
    """

    def __init__(
        self, series: Sequence[Series], *, cands: Sequence[Candidate] | None = None, margin: float = MARGIN,
        fit_dt_max: float = FIT_DT_MAX, max_effects: int = 4, nthread: int | None = None,
        progress: Callable[[str], None] | None = None, budget: Budget | None = None,
    ):
        self.series = list(series)
        self.cands = list(catalogue() if cands is None else cands)
        self.margin = float(margin)
        self.max_effects = int(max_effects)
        self.nthread = nthread
        self.noise = estimate_noise(self.series)
        self.sigma = self.noise.sigma
        if self.sigma <= NOISE_FLOOR:
            raise InputError(f"diagnose: theta shows no measurement noise (its estimate is at the floor, "
                             f"{NOISE_FLOOR:g} rad): the scores and the verdict are relative to the noise, so "
                             "noise-free data cannot be diagnosed (simulated data: give them --noise-deg)")
        self._sims: list[Simulator] = []
        self.fits = self.iterations = self.parameter_sets = 0
        self.sim = self.simulator(self.series)
        short = [s.head(SHORT_HORIZON) for s in self.series]
        # Only where it spares work: runs that end within about the horizon are fitted whole.
        self.has_short = sum(a.n for a in short) <= SHORT_SHARE * sum(b.n for b in self.series)
        self.sim_short = self.simulator(short) if self.has_short else self.sim
        self.steps = Timesteps(self.series, fit_dt_max, fine_timestep())
        self.progress = progress or (lambda msg: None)
        self.budget = Budget() if budget is None else budget

    @property
    def fit_dt(self) -> float:
        return self.steps.fit

    @property
    def fine_dt(self) -> float:
        return self.steps.fine

    def simulator(self, series: Sequence[Series]) -> Simulator:
        """A simulator of some runs, counted in :meth:`work` (close it after use)."""
        sim = Simulator(series, nthread=self.nthread)
        self._sims.append(sim)
        return sim

    def work(self) -> dict[str, int]:
        """The work done so far, the same on any machine at any load: MuJoCo steps and
        trajectories simulated by diagnose's simulators (discovery's own runs aside),
        fits, optimizer iterations, parameter sets evaluated by the fits."""
        return {"mujoco_steps": sum(s.n_steps for s in self._sims), "rollouts": sum(s.n_rollouts for s in self._sims),
                "fits": self.fits, "optimizer_iterations": self.iterations, "parameter_sets": self.parameter_sets}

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
              max_iters: int = POLISH_ITERS, sim: Simulator | None = None,
              theta_dot0: Sequence[float] | None = None, stop: Callable[[], bool] | None = None) -> Fit:
        pb = Problem(self.sim if sim is None else sim, cands, self.sigma, dt)
        f = fit(pb, pb.to_z(values, theta0, theta_dot0 or None), max_iters=max_iters, stop=stop)
        self.fits += 1
        self.iterations += f.iterations
        self.parameter_sets += f.nfev
        return f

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
        # The one fit that can be cut inside: every later stage waits for it, and on many
        # long runs it alone can outlast a user's budget.
        f = self.refit([], [], theta0, self.fit_dt, stop=self.budget.expired)
        if f.cut:
            n = f"{f.iterations} iteration{'s' if f.iterations != 1 else ''}"
            self.budget.cut(f"the baseline fit: stopped after {n}, not converged")
            self.progress(f"time budget ({self.budget.seconds:g} s) spent: the baseline fit stopped after {n}")
        return f

    def predictions(self, f: Fit, dt: float | None = None) -> list[np.ndarray]:
        """The model's measured θ per run [rad] (on the fit's timestep unless dt is given)."""
        return predict(self.sim, f.effects, f.theta0, f.dt if dt is None else dt, f.theta_dot0 or None)

    def dt_error(self, f: Fit, dt: float | None = None, ref: float | None = None) -> float:
        """RMS of (θ on timestep dt (default f's) − θ on timestep ref (default the fine
        one)) for f, in units of σ̂."""
        a, b = self.predictions(f, dt), self.predictions(f, self.fine_dt if ref is None else ref)
        d = np.concatenate([x - y for x, y in zip(a, b)])
        return float(np.sqrt(np.nanmean(d**2))) / self.sigma

    def checked(self, f: Fit) -> Fit:
        """f on the coarsest timestep of the ladder whose error on the whole runs is within
        tolerance (refitted there if that is finer than f's). The error is first bounded
        by the step half as long (``screening.HALF_STEP_FACTOR``), then measured against
        the fine step."""
        tol = tolerance(f.n)
        if self.steps.is_fine(f.dt):
            return f
        half = f.dt / 2
        if not self.steps.is_fine(half) and HALF_STEP_FACTOR * self.dt_error(f, f.dt, half) <= tol:
            return f
        if self.dt_error(f) <= tol:
            return f
        dt = next((d for d in self.steps.ladder if d < f.dt and self.dt_error(f, d) <= tol), self.fine_dt)
        self.progress(f"  {f.label()}: timestep {f.dt:g} s is off by more than {tol:.3f} x noise; refitting on {dt:g} s")
        for c in f.cands:
            self.steps.require(c, dt)
        return self.refit(f.cands, f.values(), f.theta0, dt, POLISH_ITERS, theta_dot0=f.theta_dot0)

    def _fit_candidate(self, current: Fit, sc: Screen, max_iters: int, screened: Fit,
                       bar: float = -math.inf) -> tuple[Fit | str, float]:
        """The whole-run fit of current + the screened candidate on current's timestep
        (if it fails: why), and its ΔBIC on the screening runs (against ``screened``,
        current scored there: the short-horizon fit's where there is one). A candidate
        whose short-horizon fit does not reach ``bar`` there is not fitted on the whole
        runs: its Fit is that fit's values scored on them (not converged)."""
        cands = [*current.cands, sc.cand]
        dt = current.dt
        # The current effects as fitted (a linear step that moved them with the candidate
        # overshoots along the directions the data determine least) and, from the
        # screening point, the candidate's values and the initial states.
        values = [*current.values(), sc.values]
        try:
            effs = [*current.effects, make_clipped(sc.cand, sc.values)]
            theta0, theta_dot0 = sc.theta0 or theta0_for(effs, current.theta0, self.series), sc.theta_dot0 or current.theta_dot0
            t0 = time.perf_counter()
            if self.has_short:
                fs = self.refit(cands, values, theta0, dt, max_iters=max_iters, sim=self.sim_short,
                                theta_dot0=theta_dot0)
                if fs.bic - screened.bic > bar:
                    return evaluate(fs, self.sim, self.sigma), fs.bic - screened.bic
                values, theta0, theta_dot0 = fs.values(), fs.theta0, fs.theta_dot0
            f = self.refit(cands, values, theta0, dt, max_iters=max_iters, theta_dot0=theta_dot0)
            # A lag pressed against its timestep bound that still helps wants a shorter
            # tau than this step allows: down the ladder with it.
            while f.bic < current.bic and _at_timestep_bound(f) and not self.steps.is_fine(f.dt):
                finer = self.steps.finer(f.dt)
                self.steps.require(sc.cand, finer)
                f = self.refit(cands, f.values(), f.theta0, finer, max_iters=max_iters, theta_dot0=f.theta_dot0)
            log.debug("fit %s on %g s: %.2f s, %d evaluations, dBIC %.1f%s", sc.cand, f.dt, time.perf_counter() - t0,
                      f.nfev, f.bic - current.bic, "" if f.converged else " (not converged)")
            return f, (fs.bic if self.has_short else f.bic) - screened.bic
        except (InputError, simulation.SimulationError, LoopClosureError) as exc:
            log.info("fit of %s failed: %s", sc.cand, exc)
            return f"its fit failed: {exc}", math.inf

    def _nested_does_not_help(self, sc: Screen, done: Mapping[Candidate, Ranked]) -> str | None:
        """Why a candidate is not fitted because the special case it nests was fitted and
        does not help (None: fit it). ``stribeck_friction@J`` nests ``coulomb_friction@J``
        (static = kinetic): where that gains less than the margin, and Stribeck's own
        screening grid (every point with static > kinetic) does not reach it either, the
        rest of the law cannot matter (its fits there are the round's costliest, stepped
        in Python). (The linear step cannot stand in for the grid here: at neutral, with no
        kinetic level, Stribeck's excess acts as Coulomb friction does, and its step
        predicted no more than Coulomb's on data made with the law at the shaft pin.)"""
        inner = _inner(sc.cand)
        r = done.get(inner) if inner else None
        if r is None or r.fit is None or r.delta_bic <= -self.margin or sc.delta_bic <= -self.margin:
            return None
        return (f"{NESTED_REASON}: {r.cand}, its special case, does not help (dBIC {r.delta_bic:+.1f}), "
                f"nor does its screening grid (dBIC {sc.delta_bic:+.1f})")

    def _contends(self, r: Ranked, fitted: Sequence[Ranked]) -> bool:
        """r could decide its round: it leads, or it comes within ``POLISH_WINDOW`` of the
        score that matters (the margin when nothing reaches it; else the leader's score
        plus the margin, the ambiguity bound)."""
        lead = min(x.delta_bic for x in fitted)
        bar = -self.margin if lead > -self.margin else lead + self.margin
        window = max((POLISH_WINDOW[0] - 1) * self.margin, POLISH_WINDOW[1] * abs(lead))
        return r.delta_bic <= max(lead, bar + window)


    def settle(self, r: Ranked, current: Fit) -> None:
        """A contender's fit on its accurate timestep (refitted down the ladder if the fit
        timestep is off for it, else polished if not converged), scored against current."""
        g = self.checked(r.fit)
        if g is r.fit and not g.converged:
            t1 = time.perf_counter()
            g = self.refit(g.cands, g.values(), g.theta0, g.dt, POLISH_ITERS, theta_dot0=g.theta_dot0)
            log.debug("polish %s: %.2f s, %d evaluations, dBIC %.1f", r.cand, time.perf_counter() - t1,
                      g.nfev, g.bic - current.bic)
            if g.bic > r.fit.bic:
                g = r.fit
        r.fit, r.delta_bic, r.settled = g, g.bic - current.bic, True

    def out_of_time(self, what: str) -> bool:
        """The budget has run out (recording ``what`` it cuts short)."""
        return self.budget.spent(what)

    # -- one round -------------------------------------------------------------------

    def round(self, current: Fit, number: int) -> Round | None:
        """One forward-selection step from ``current`` (None when no candidate is left).

        Every candidate is fitted on the fit timestep (``current`` refitted there if it
        needs a finer one), most promising screening score first, until the budget runs
        out; the rest are ranked by their screening score and listed in ``not_fitted``.
        Then the contenders, those within the window of the best, are settled on their
        accurate timestep, again and again as the lead changes, while the budget lasts.
        """
        t0 = time.perf_counter()
        pool = self.pool(current)
        if not pool:
            return None
        # The round runs on current's timestep: the fit step, or the finer one current was
        # settled on because the fit step is off for it (an end stop's impacts: refitted on
        # the fit step, its BIC rose by thousands, and every candidate that absorbed a
        # share of that error looked like an effect).
        base = evaluate(current, self.sim_short, self.sigma) if self.has_short else current
        screens = screen(pool, base, self.series, self.sim_short, self.sigma, self.steps, FIT_SHARE * self.margin)
        if not screens:
            return None
        log.debug("screening: %.2f s", time.perf_counter() - t0)
        screened = {sc.cand for sc in screens}
        not_fitted = [{"candidate": str(c), "reason": "no admissible value to start its fit from", "round": number,
                       "cause": NO_START} for c in pool if c not in screened]
        ranking = []
        done: dict[Candidate, Ranked] = {}
        screens = _nested_first(screens)
        # The best ΔBIC of a model simulated in the screening (not a fit's: a fit gains
        # up to twice its screening score, so its score would raise the bar for the
        # others' screening scores by as much; seen: dry friction at the shaft slide fitted
        # first, at twice its screen, left the true Stribeck law at the shaft pin below it).
        best = min((sc.delta_bic for sc in screens if sc.simulated), default=math.inf)

        def bar() -> float:
            return FIT_SHARE * min(best, -self.margin)

        for i, sc in enumerate(screens):
            f = None
            nested = self._nested_does_not_help(sc, done)
            if nested is None and sc.promise <= bar():
                # To be fitted: its grid where the linear step does not stand for it, and
                # its timestep (each may improve its start, and the best).
                if not sc.trusted:
                    screen_grids([sc], base, self.series, self.sim_short, self.sigma)
                choose_timesteps([sc], self.sim_short, base, self.sigma, self.steps)
                best = min(best, sc.delta_bic)
            if nested is not None:
                not_fitted.append({"candidate": str(sc.cand), "reason": nested, "round": number, "cause": NESTED})
            elif sc.promise > bar():
                not_fitted.append({"candidate": str(sc.cand), "round": number, "cause": SCREENED, "reason": (
                    f"{SCREENED_REASON}: its promise (dBIC {sc.promise:+.1f} on the screening runs) is short of "
                    f"{FIT_SHARE:g} x the best there (dBIC {min(best, -self.margin):+.1f})")})
            elif self.out_of_time(f"round {number}: {len(screens) - i} of {len(screens)} candidates not fitted"):
                not_fitted.append({"candidate": str(sc.cand), "reason": BUDGET_REASON, "round": number,
                                   "cause": BUDGET})
            else:
                f, _ = self._fit_candidate(current, sc, STAGE_A_ITERS, base, bar())
                if isinstance(f, str):
                    not_fitted.append({"candidate": str(sc.cand), "reason": f, "round": number, "cause": FAILED})
                    f = None
            ranking.append(Ranked(sc.cand, sc.delta_bic if f is None else f.bic - current.bic, f, sc))
            done[sc.cand] = ranking[-1]
        fitted = [r for r in ranking if r.fit is not None]
        while fitted:
            todo = sorted((r for r in fitted if not r.settled and self._contends(r, fitted)), key=lambda r: r.delta_bic)
            if not todo:
                break
            if self.out_of_time(f"round {number}: {len(todo)} contenders not settled on their accurate timestep"):
                not_fitted += [{"candidate": str(r.cand), "round": number, "cause": BUDGET,
                                "reason": f"{BUDGET_REASON} (fitted on the {r.fit.dt:g} s step only, not settled)"}
                               for r in todo]
                break
            self.settle(todo[0], current)
        # The ranking in ΔBIC order; the screened-only scores among them.
        ranking.sort(key=lambda r: r.delta_bic)
        fitted = [r for r in ranking if r.fit is not None]
        top = fitted[0] if fitted else None
        # Only a settled fit is added: an unsettled one (the budget ran out) may owe its
        # score to the fit timestep's error.
        accepted = top if top is not None and top.settled and top.delta_bic <= -self.margin else None
        rd = Round(current, ranking, accepted, not_fitted=not_fitted)
        if accepted is not None:
            rd.ambiguous = [r for r in fitted[1:] if r.delta_bic - accepted.delta_bic < self.margin]
        rd.seconds = time.perf_counter() - t0
        shown = ", ".join(f"{r.cand} {r.delta_bic:+.1f}" for r in fitted[:3])
        if len(fitted) < 3:  # and the best screened out, by their screening score
            shown = ", ".join([shown] * bool(shown) + [f"{r.cand} {r.delta_bic:+.1f} (screened)"
                                                       for r in ranking if r.fit is None][:3 - len(fitted)])
        # (candidates decided by their special case or by the screening are not counted)
        n_unfit = len(ranking) - len(fitted) - sum(nf["cause"] in (NESTED, SCREENED) for nf in not_fitted)
        unfit = f", {n_unfit} of {len(ranking)} not fitted" if n_unfit > 0 else ""
        self.progress(f"round {number} ({rd.seconds:.1f} s): {shown}{unfit}"
                      + (f" -> add {accepted.cand}" if accepted else " -> nothing helps"))
        return rd

    def pool(self, current: Fit) -> list[Candidate]:
        """The candidates a round from ``current`` tries (none once it has the most effects)."""
        if len(current.cands) >= self.max_effects:
            return []
        return [c for c in self.cands if _allowed(c, current.cands)]

    # -- elimination and the whole selection ------------------------------------------

    def without(self, f: Fit, i: int, stop: Callable[[], bool] | None = None) -> Fit:
        """f refitted without its i-th effect (``stop``: as for :func:`.fit.fit`)."""
        cands = [c for j, c in enumerate(f.cands) if j != i]
        values = [v for j, v in enumerate(f.values()) if j != i]
        # Undo the removed sensor effect's share of θ0 (see theta0_for).
        theta0 = [float(measured(np.array([th]), s, [f.effects[i]])[0]) for th, s in zip(f.theta0, self.series)]
        return self.refit(cands, values, theta0, self.steps.for_cands(cands), POLISH_ITERS,
                          theta_dot0=f.theta_dot0, stop=stop)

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
        not_fitted: list[dict] = []
        tried: set[tuple] = set()
        while len(rounds) < 2 * self.max_effects + 1:
            number = len(rounds) + 1
            if self.budget.expired():
                # The round that would come next is not started: its candidates are not
                # reached (none when the model has the most effects it may have).
                pool = self.pool(current)
                if pool:
                    self.budget.cut(f"round {number} not started: its {len(pool)} candidates not fitted")
                    not_fitted += [{"candidate": str(c), "reason": BUDGET_REASON, "round": number, "cause": BUDGET}
                                   for c in pool]
                    self.progress(f"time budget ({self.budget.seconds:g} s) spent: round {number} not started")
                break
            rd = self.round(current, number)
            if rd is None:
                break
            rounds.append(rd)
            not_fitted += rd.not_fitted
            if rd.accepted is None:
                break
            key = tuple(sorted(map(str, rd.accepted.fit.cands)))
            if key in tried:  # a set we have been at before: stop cycling
                break
            tried.add(key)
            found.append(Found(rd.accepted.cand, len(rounds) - 1, rd.accepted.delta_bic, ambiguous=rd.ambiguous))
            current = rd.accepted.fit
            # With one effect there is nothing to eliminate (prune would not refit):
            # only a model of two or more can have the elimination cut by the budget.
            if len(current.cands) > 1 and not self.out_of_time(f"round {number}: backward elimination not done"):
                current = self.prune(current, found)
        self.finalize(current, found)
        return Selection(baseline, current, rounds, found, not_fitted)

    def finalize(self, final: Fit, found: Sequence[Found]) -> None:
        """Sets each found effect's ΔBIC in the final model (the final model without it).
        Done even when the budget has run out, since the verdict rests on these refits
        (one per effect found), but each then stops after its first iteration: its ΔBIC is
        an upper bound, the diagnosis unfinished, and the cut recorded."""
        for x in found:
            g = self.without(final, final.cands.index(x.cand), stop=self.budget.expired)
            if g.cut:
                self.budget.cut("each effect's need: the final model without it not refitted to convergence "
                                "(its dBIC an upper bound)")
            x.delta_bic_final = g.bic - final.bic
