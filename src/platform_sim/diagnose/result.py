"""The result: a :class:`Diagnosis`, its verdict and its ``diagnosis.json`` (docs/conventions.md §8)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple, Sequence

import numpy as np

from .. import effects as fx
from ..params import PAPER, Params
from . import checks as ck
from .checks import Check
from .fit import Fit
from .noise import NoiseEstimate
from .residuals import EXPLAINED_RATIO, disagreement
from .runs import Series
from .selection import BUDGET, NESTED, SCREENED, Found, Ranked, Round


class Failure(NamedTuple):
    """One reason the data are not explained.

    Attributes:
        cause: ``budget_cut`` (the budget cut the selection short), ``pick_unfinished``
            (an effect was picked while the budget left candidates of its round
            unfitted), ``unfinished`` (the budget cut something else short) or
            ``check`` (a verdict test failed).
        text: the phrase the verdict writes.
        check: the failed :class:`~.checks.Check` (``check`` only).
    """

    cause: str
    text: str
    check: Check | None = None


@dataclass
class Diagnosis:
    """Everything ``diagnose`` found, ready to be written out.

    Attributes:
        series: the measured runs.
        noise: the noise estimate.
        baseline: the baseline fit (θ0 only).
        final: the fit with the effects found.
        rounds: the forward-selection rounds.
        found: the effects of the final model, in the order they were found.
        before, after: per run, the model's measured θ [rad] on the full-accuracy timestep
            (baseline, and with the effects found).
        dt_error_before, dt_error_after: RMS of (fit timestep − fine timestep) θ of the
            baseline and final models, in units of σ̂.
        ambiguity: per found effect, the ambiguous alternatives with the experiment that
            tells each apart.
        margin: the ΔBIC margin.
        fit_dt, fine_dt: the fits' and the full-accuracy timesteps [s].
        elapsed_s: wall time of the diagnosis [s] (reported only: nothing reads it).
        work: the work done (:meth:`Workflow.work`: MuJoCo steps, rollouts, fits,
            optimizer iterations, parameter sets), the same on any machine.
        base_params: the mechanism parameters the model starts from.
        max_effects: the most effects the selection could add (0: no candidate tried).
        not_fitted: candidates that were only screened, never fitted, each
            ``{"candidate": str, "reason": str, "cause": str, "round": int}`` (a verdict
            resting on them says so; ``cause`` is one of selection's NESTED, BUDGET,
            NO_START, FAILED, SCREENED).
        budget_s: the time budget [s] (None: unbounded).
        budget_ran_out: the first thing the budget cut short (None: it did not run out).
        budget_cuts: everything it cut short, in order (empty: nothing; where only
            ``budget_ran_out`` is set, that one).
        discovered: terms found from the data when no named effect accounts for the
            residual (docs/conventions.md §8 ``discovered``), never effects.
        outliers: per run, the sample indices set aside as wild samples.
        theta_dot0: per run, θ̇(0) [rad/s] of the final model (0 for a run from rest).
        checks: the verdict tests (:mod:`.checks`), set by ``diagnose``; where empty, the
            ones that need no refit are made from the fields above (``consistent`` is then
            not tested).
        discovery: the :class:`~platform_sim.diagnose.discovery.Discovery` behind
            ``discovered`` (its arrays, for the figures and the updated model), or None.
        replay: platform_updated.xml and its replay on the runs
            (:class:`~platform_sim.diagnose.updated_model.Replay`), set by ``diagnose``
            once everything else is decided; None before.
    """

    series: list[Series]
    noise: NoiseEstimate
    baseline: Fit
    final: Fit
    rounds: list[Round]
    found: list[Found]
    before: list[np.ndarray]
    after: list[np.ndarray]
    dt_error_before: float
    dt_error_after: float
    ambiguity: list[list[dict]]
    margin: float
    fit_dt: float
    fine_dt: float
    elapsed_s: float = 0.0
    base_params: Params = PAPER
    max_effects: int = 4
    not_fitted: list[dict] = field(default_factory=list)
    budget_s: float | None = None
    budget_ran_out: str | None = None
    budget_cuts: list[str] = field(default_factory=list)
    discovered: list[dict] = field(default_factory=list)
    outliers: list[list[int]] = field(default_factory=list)
    theta_dot0: list[float] = field(default_factory=list)
    checks: list[Check] = field(default_factory=list)
    discovery: object | None = None
    replay: object | None = None
    work: dict = field(default_factory=dict)

    @property
    def sigma(self) -> float:
        return self.noise.sigma

    def _rmse(self, preds) -> float:
        r = np.concatenate([(p - s.theta)[s.keep] for p, s in zip(preds, self.series)])
        return float(np.sqrt(np.nanmean(r**2)))

    @property
    def rmse_before(self) -> float:
        """[rad] over all samples but the outliers."""
        return self._rmse(self.before)

    @property
    def rmse_after(self) -> float:
        """[rad] over all samples but the outliers."""
        return self._rmse(self.after)

    def all_checks(self) -> list[Check]:
        """The verdict tests: ``checks``, or (where ``diagnose`` set none) those that need
        no refit, made from this diagnosis's runs, predictions and final fit."""
        if self.checks:
            return list(self.checks)
        return (ck.run_checks(self.series, self.after, self.sigma, self.outliers)
                + ck.effect_checks(self.final, self.found, self.series, self.margin))

    @property
    def complete(self) -> bool:
        """The diagnosis did all its work: no time budget cut anything short (with no
        ``--time-budget`` it is always complete). An unfinished one is never explained."""
        return self.budget_ran_out is None and not any(
            nf.get("cause") == BUDGET for nf in self.not_fitted)

    def not_done(self) -> list[str]:
        """What the time budget cut short, in order (empty when complete)."""
        cuts = list(self.budget_cuts) or ([self.budget_ran_out] if self.budget_ran_out else [])
        if not cuts and not self.complete:
            cuts = ["candidates left unfitted (see not_fitted)"]
        return cuts

    def selection_cut(self) -> bool:
        """The time budget ran out before the selection ended on its own (its last round
        still added an effect and more were allowed, or no round ran)."""
        if self.budget_ran_out is None:
            return False
        if not self.rounds:
            return self.max_effects > 0
        return self.rounds[-1].accepted is not None and len(self.final.cands) < self.max_effects

    def failures(self) -> list[Failure]:
        """Why the data are not explained (empty: explained): the budget cutting the
        selection short, an effect picked while the budget left candidates of its round
        unfitted, then every failed verdict test (``discovered`` terms play no part:
        explained is about named effects)."""
        out = []
        if self.selection_cut():
            out.append(Failure("budget_cut",
                               f"the time budget ran out before the selection ended ({self.budget_ran_out})"))
        if self.pick_unfinished():
            names = _some([x["candidate"] for x in self.not_fitted if x.get("cause") == BUDGET])
            out.append(Failure("pick_unfinished",
                               f"the time budget left candidates unfitted where an effect was picked: {names}"))
        if not self.complete and not out:
            out.append(Failure("unfinished", "the time budget ran out before the diagnosis was complete "
                                             f"({self.not_done()[0]})"))
        out += [Failure("check", f"{c.label()}: {c.detail}", c) for c in self.all_checks() if not c.passed]
        return out

    @property
    def explained(self) -> bool:
        """Every verdict test passes (:mod:`.checks`: each run at the noise and white, each
        effect needed, determined, plausible and off its fit bounds, the effects consistent
        across runs), and the diagnosis is complete (no time budget cut anything short)."""
        return not self.failures()

    def pick_unfinished(self) -> bool:
        """A round that added an effect (or one not known) left candidates unfitted for
        lack of time."""
        def picked(nf):
            k = nf.get("round")
            return not (isinstance(k, int) and 1 <= k <= len(self.rounds)) or self.rounds[k - 1].accepted is not None
        return any(nf.get("cause") == BUDGET and picked(nf) for nf in self.not_fitted)

    def budget_clause(self) -> str:
        """The verdict's last sentence on what was not fitted and why ('' if all were, or
        their special cases or the screening decided them: causes ``selection.NESTED``,
        ``selection.SCREENED``; what the budget cut short opens an unfinished verdict
        instead)."""
        out = ""
        # Those whose special case was fitted and did not help are decided by that fit.
        unfit = [nf for nf in self.not_fitted if nf.get("cause") not in (NESTED, SCREENED)]
        if unfit:
            n = len(unfit)
            out += (f" {n} candidate fit{' was' if n == 1 else 's were'} not made (see not_fitted for why): "
                    + _some([nf["candidate"] for nf in unfit]))
            out += ("; an effect was picked without them, so the data are not called explained." if
                    self.pick_unfinished() else ".")
        return out

    @property
    def effects(self) -> list[fx.Effect]:
        return list(self.final.effects)

    def excess_left(self) -> float:
        """Share of the RMS residual above the noise that the effects found leave:
        sqrt(max(RMSE_after² − σ², 0)) / sqrt(max(RMSE_before² − σ², 0))."""
        s2 = self.sigma**2
        before = math.sqrt(max(self.rmse_before**2 - s2, 0.0))
        after = math.sqrt(max(self.rmse_after**2 - s2, 0.0))
        return after / before if before > 0 else 0.0

    def last_ranking(self) -> list[Ranked]:
        return self.rounds[-1].ranking if self.rounds else []

    def best_candidate(self) -> Ranked | None:
        """The best-scoring candidate of the last round (what would come next): the best
        fitted one, or where none was fitted the best screened."""
        ranked = [r for r in self.last_ranking() if r.fit is not None] or self.last_ranking()
        return min(ranked, key=lambda r: r.delta_bic) if ranked else None

    def verdict(self) -> str:
        """One paragraph: what was found and whether it explains the data; when it does
        not, which test failed and why; when a time budget cut the work short, that the
        diagnosis is unfinished, the best so far and what was not done."""
        head = self._verdict() if self.complete else self._unfinished()
        return head + self.discovered_clause() + self.budget_clause()

    def _unfinished(self) -> str:
        """The verdict of a diagnosis the time budget cut short: never a negative claim
        about a candidate it had no time to settle."""
        deg = math.degrees
        nb, na, sg = deg(self.rmse_before), deg(self.rmse_after), deg(self.sigma)
        budget = f" ({self.budget_s:g} s)" if self.budget_s is not None else ""
        head = (f"Unfinished: the time budget{budget} ran out before the diagnosis was complete, so the data "
                "are not called explained. Best so far: ")
        best = self.best_candidate()
        lead = best is not None and (self.rounds[-1].accepted is None or best is not self.rounds[-1].accepted)
        if self.effects:
            head += (f"{', '.join(str(e) for e in self.effects)}, which brings the RMSE from {nb:.4f} deg to "
                     f"{na:.4f} deg, {na / sg:.2f} x the noise ({sg:.4f} deg)")
        elif not lead:
            head += (f"nothing fitted; the baseline leaves the RMSE at {nb:.4f} deg, {nb / sg:.1f} x the noise "
                     f"({sg:.4f} deg)")
        if lead:
            rm = deg((best.fit.rmse if best.fit else best.screen.rmse) * self.sigma)
            how = ("settled on its accurate timestep" if best.settled else
                   f"fitted on the {best.fit.dt:g} s step only, not settled on its accurate timestep" if best.fit
                   else "at its best screening point, not fitted")
            head += ("; next, " if self.effects else "the leading candidate, ")
            head += (f"{best.cand} (dBIC {best.delta_bic:+.1f}, {how}), would bring the RMSE "
                     f"{'' if self.effects else f'from {nb:.4f} deg '}to {rm:.4f} deg, {rm / sg:.2f} x the noise"
                     f"{'' if self.effects else f' ({sg:.4f} deg)'}")
        return head + ". Not done: " + "; ".join(self.not_done()) + "."

    def discovered_clause(self) -> str:
        """The verdict's sentence on the terms found from the data ('' if none)."""
        if not self.discovered:
            return ""
        e = self.discovered[0]
        like = f", resembling {e['resembles']}," if e.get("resembles") else ""
        dbic = f" (dBIC {e['delta_bic']:+.1f})" if e.get("delta_bic") is not None else ""
        more = f" and {len(self.discovered) - 1} more" if len(self.discovered) > 1 else ""
        return (f" A term found from the data, not a named effect{like} acts on {e['acts_on']}: "
                f"{e['expression']}{dbic}{more}; see discovered.")

    def _verdict(self) -> str:
        deg = math.degrees
        nb, na, sg = deg(self.rmse_before), deg(self.rmse_after), deg(self.sigma)
        found = ", ".join(str(e) for e in self.effects)
        fails = self.failures()
        if not fails and not self.effects:
            return (f"The baseline model explains the data to within the noise (RMSE {nb:.4f} deg, noise {sg:.4f} deg): "
                    "no effect is needed.")
        if not fails:
            return (f"Found {found}. The RMSE drops from {nb:.4f} deg to {na:.4f} deg, "
                    f"{na / sg:.2f} x the noise ({sg:.4f} deg): the updated model explains the data.")
        # Not explained: what the RMSE says, then the other tests that failed.
        if not self.rounds:
            head = (f"No candidate was tried (at most {self.max_effects} effects asked for): the baseline leaves "
                    f"the RMSE at {nb:.4f} deg, {nb / sg:.1f} x the noise ({sg:.4f} deg); "
                    f"{100 * self.excess_left():.0f} % of the residual above the noise is left unexplained.")
        elif self.rmse_after > EXPLAINED_RATIO * self.sigma:
            best = self.best_candidate()
            if self.effects:
                head = (f"No set of catalogue effects explains the data. The best, {found}, brings the RMSE from "
                        f"{nb:.4f} deg to {na:.4f} deg, still {na / sg:.1f} x the noise ({sg:.4f} deg)")
            else:
                head = (f"No candidate of the catalogue explains the data: the RMSE stays at {nb:.4f} deg, "
                        f"{nb / sg:.1f} x the noise ({sg:.4f} deg)")
            if best is not None and not self.effects:
                rm = deg((best.fit.rmse if best.fit else best.screen.rmse) * self.sigma)
                why = f"short of the -{self.margin:g} needed" if best.delta_bic > -self.margin else "not added"
                how = "" if best.fit else " at its best screening point, not worth a fit"
                head += (f". The best candidate, {best.cand} (dBIC {best.delta_bic:+.1f}{how}, {why}), "
                         f"would bring it to {rm:.4f} deg")
            head += f"; {100 * self.excess_left():.0f} % of the residual above the noise is left unexplained."
        else:
            # At the noise overall, yet a test fails: say which, and never that it explains.
            what = f"With {found}" if self.effects else "With no effect"
            more = (f" ({len(fails) - 2} more {'test' if len(fails) == 3 else 'tests'} failed: see checks)"
                    if len(fails) > 2 else "")
            return (f"{what} the RMSE is {na:.4f} deg, {na / sg:.2f} x the noise ({sg:.4f} deg), but the data are "
                    f"not explained: {'; '.join(f.text for f in fails[:2])}{more}.")
        extra = [f.text for f in fails if f.check is None or f.check.name != "at_noise"]
        more = f" ({len(extra) - 1} more: see checks)" if len(extra) > 1 else ""
        return head + (f" Also: {extra[0]}{more}." if extra else "")

    def runs_json(self) -> list[dict]:
        """diagnosis.json's ``runs`` (docs/conventions.md §8): per run its initial state
        in the final model [rad, rad/s], its RMSE before and after [°] and its outliers."""
        out = []
        for k, s in enumerate(self.series):
            out.append({
                "name": s.name, "theta0": float(self.final.theta0[k]),
                "theta_dot0": float(self.theta_dot0[k]) if k < len(self.theta_dot0) else 0.0,
                "rmse_before_deg": math.degrees(_rms((self.before[k] - s.theta)[s.keep])),
                "rmse_after_deg": math.degrees(_rms((self.after[k] - s.theta)[s.keep])),
                "outliers": [int(i) for i in self.outliers[k]] if k < len(self.outliers) else [],
                "payload": [dict(e.values) for e in s.known], "gravity": s.params.g,
            })
        return out

    def to_json(self) -> dict:
        """diagnosis.json (docs/conventions.md §8), with extra keys that explain it."""
        deg = math.degrees
        effects = []
        checks = self.all_checks()
        failed = {(c.name, c.subject) for c in checks if not c.passed}
        for i, (e, x) in enumerate(zip(self.final.effects, self.found)):
            entry = {
                "name": e.name, "where": e.where, "params": dict(e.values),
                "stderr": dict(self.final.stderr[i]), "ci95": dict(self.final.ci95[i]),
                "delta_bic": x.delta_bic, "delta_bic_final": -x.delta_bic_final if x.delta_bic_final is not None else None,
                "round": x.round + 1, "spec": str(e),
                "needed": ("needed", str(x.cand)) not in failed,
                "determined": ("determined", str(x.cand)) not in failed,
                "plausible": ("plausible", str(x.cand)) not in failed,
                "at_bound": ("off_bounds", str(x.cand)) in failed,
                "ci95_past_bounds": [pi.name for pi in e.param_infos if self.final.ci95[i].get(pi.name) is not None
                                     and not pi.lower <= e.values[pi.name] - self.final.ci95[i][pi.name]
                                     <= e.values[pi.name] + self.final.ci95[i][pi.name] <= pi.upper],
            }
            amb = self.ambiguity[i] if i < len(self.ambiguity) else []
            if amb:
                entry["ambiguous_with"] = amb
            effects.append(entry)
        candidates = []
        for rank, r in enumerate(self.last_ranking(), 1):
            f = r.fit
            candidates.append({
                "rank": rank, "name": r.cand.name, "where": r.cand.where, "delta_bic": r.delta_bic,
                "params": dict(f.effects[-1].values) if f else dict(r.screen.values),
                "rmse_deg": deg(f.rmse * self.sigma) if f else None,
                "scored_by": r.scored_by,
            })
        return {
            "effects": effects,
            "rmse_before_deg": deg(self.rmse_before),
            "rmse_after_deg": deg(self.rmse_after),
            "noise_deg": deg(self.sigma),
            "candidates": candidates,
            "explained": self.explained,
            "complete": self.complete,
            "verdict": self.verdict(),
            "checks": [c.to_json() for c in checks],
            "excess_residual_left": self.excess_left(),
            "criterion": {"score": "BIC = n ln(RSS/n) + k ln n", "margin": self.margin,
                          "accept": f"dBIC <= -{self.margin:g}",
                          "explained": (f"every check passes: per run, rmse_after <= {EXPLAINED_RATIO:g} x noise "
                                        f"and a white residual (Ljung-Box over min({ck.WHITE_LAGS}, n/5) lags, "
                                        f"p >= {ck.WHITE_ALPHA:g} / runs); per effect, needed (removing it costs "
                                        f"dBIC >= {self.margin:g}), determined (95 % interval of its magnitude "
                                        "excludes neutral), plausible (in the registry's plausible range) and no "
                                        "value at a fit bound; consistent leaving each run out (parameters agree "
                                        "within their intervals or the run is predicted at the noise); no "
                                        "candidate it rests on left unfitted; the time budget did not cut the "
                                        "selection short")},
            "noise_estimator": self.noise.method,
            "experiments": [
                {"name": s.name, "source": s.source, "n": s.n,
                 "theta0_measured_deg": deg(float(s.theta[0])),
                 "theta0_before_deg": deg(self.baseline.theta0[k]), "theta0_after_deg": deg(self.final.theta0[k]),
                 "before": disagreement(s, self.before[k], self.sigma, ck.WHITE_ALPHA / len(self.series)),
                 "after": disagreement(s, self.after[k], self.sigma, ck.WHITE_ALPHA / len(self.series))}
                for k, s in enumerate(self.series)
            ],
            "rounds": [
                {"base": rd.base.label(), "seconds": rd.seconds,
                 "accepted": str(rd.accepted.cand) if rd.accepted else None,
                 "ranking": [{"candidate": str(r.cand), "delta_bic": r.delta_bic,
                              "scored_by": r.scored_by} for r in rd.ranking]}
                for rd in self.rounds
            ],
            "timestep": {"fit_s": self.fit_dt, "fine_s": self.fine_dt,
                         "fit_vs_fine_rms_over_noise": {"before": self.dt_error_before, "after": self.dt_error_after},
                         "final_fit_s": self.final.dt},
            "runs": self.runs_json(),
            "discovered": list(self.discovered),
            "not_fitted": list(self.not_fitted),
            "budget": {"time_budget_s": self.budget_s, "ran_out": self.budget_ran_out, "not_done": self.not_done()},
            "elapsed_s": self.elapsed_s,
            "work": dict(self.work),
            "updated_model": "platform_updated.xml",
            **({} if self.replay is None else {"updated_model_replay": self.replay.to_json(),
                                               "updated_model_replay_max_abs_rad": self.replay.max_abs_rad}),
        }


def _rms(r: np.ndarray) -> float:
    """RMS over the finite samples of r (inf when none is finite)."""
    r = r[np.isfinite(r)]
    return float(np.sqrt(np.mean(r**2))) if r.size else float("inf")


def _some(names: Sequence[str], most: int = 4) -> str:
    """The distinct names, the first ``most`` of them written out: a verdict stays a
    paragraph when the budget leaves the whole catalogue unfitted (diagnosis.json's
    ``not_fitted`` lists them all)."""
    names = list(dict.fromkeys(names))
    return ", ".join(names[:most]) + (f" and {len(names) - most} more" if len(names) > most else "")
