"""The discrepancy workflow of ``platform-sim diagnose``: which effects explain measured runs.

The flow, one module each:

1. :mod:`.runs` — CSV → runs: measurements checked by :func:`platform_sim.data.check` and
   turned into :class:`Series`, with the wild samples set aside (:mod:`.outliers`) and
   the runs that start moving told apart (:mod:`.start`); :mod:`.noise` — σ̂ from the
   data alone.
2. :mod:`.candidates` — the effect registry at every joint, with fit bounds;
   :mod:`.codecs` — their parameters in the optimizer's coordinates.
3. :mod:`.rollouts` — model → rollouts: every run on MuJoCo models with any effects,
   batched, through :mod:`platform_sim.simulation`.
4. :mod:`.problem` — residuals and BIC; :mod:`.fit` — bounded Levenberg-Marquardt
   (``mujoco.minimize.least_squares``) and the intervals.
5. :mod:`.screening`, :mod:`.timestep`, :mod:`.selection` — every candidate screened,
   fitted and scored; stepwise selection with backward elimination.
6. :mod:`.residuals` — where and how model and data disagree; :mod:`.design` — the
   standard experiment and the force profile that tell ambiguous candidates apart;
   :mod:`.checks` — the verdict tests (each run at the noise and white, each effect
   needed, determined, plausible and off its bounds, the effects consistent across
   runs); :mod:`.budget` — the time budget every step checks.
7. :mod:`.result` — the :class:`Diagnosis` and its diagnosis.json; :mod:`.updated_model`
   — platform_updated.xml; :mod:`.report` — report.md, figures, and writing it all.

Nothing here compiles a MuJoCo model at import time.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable, Sequence

from ..params import PAPER, Params
from .budget import Budget, check_time_budget
from .candidates import Candidate, candidate_bounds, catalogue
from .checks import Check, verdict_checks
from .design import MAX_DESIGNED, Runs, over_noise, tell_apart
from .discovery import discover
from .fit import Fit, covariance, fit
from .noise import NoiseEstimate, estimate_noise
from .problem import Problem, bic
from .residuals import EXPLAINED_RATIO, disagreement
from .result import Diagnosis
from .rollouts import Job, Simulator, build_spec, fine_timestep
from .runs import MAX_SAMPLES, Series, prepare
from .screening import screen_grid
from .selection import MARGIN, Workflow
from .timestep import FIT_DT_MAX
from . import updated_model

__all__ = [
    "Candidate", "Check", "Diagnosis", "EXPLAINED_RATIO", "FIT_DT_MAX", "Fit", "Job", "MARGIN", "MAX_SAMPLES", "NoiseEstimate",
    "Problem", "Series", "Simulator", "bic", "build_spec", "candidate_bounds", "catalogue", "covariance", "diagnose",
    "disagreement", "estimate_noise", "fine_timestep", "fit", "prepare", "screen_grid", "tell_apart", "verdict_checks",
    "Budget", "check_time_budget",
]


def _ambiguity(wf: Workflow, sel, series: Sequence[Series]) -> list[list[dict]]:
    """Per found effect, the ambiguous alternatives with the standard experiment and the
    force profile that tell each apart (while the budget lasts)."""
    out = []
    for x in sel.found:
        rd = sel.rounds[x.round]
        alts = []
        runs = Runs()
        for i, r in enumerate(x.ambiguous):
            alt = {"name": r.cand.name, "where": r.cand.where, "delta_bic": r.delta_bic,
                   "params": dict(r.fit.effects[-1].values)}
            ta = None
            if i < MAX_DESIGNED and not wf.out_of_time("the ambiguities: no run proposed to tell some apart"):
                ta = tell_apart(rd.accepted.fit.effects, r.fit.effects, series[0].params, wf.budget, runs)
                over_noise(ta, wf.sigma)
            alt["tell_apart"] = ta
            alts.append(alt)
        out.append(alts)
    return out


def diagnose(measurements: Sequence, *, base: Params = PAPER, cands: Sequence[Candidate] | None = None,
             margin: float = MARGIN, fit_dt_max: float = FIT_DT_MAX, max_effects: int = 4,
             nthread: int | None = None, progress: Callable[[str], None] | None = None,
             time_budget: float | None = None, clock: Callable[[], float] | None = None) -> Diagnosis:
    """The discrepancy workflow on measured runs (see the package docstring).

    Args:
        measurements: :class:`platform_sim.data.Measurement` s (or objects with ``t``
            [s], ``theta`` [rad], ``force`` [N] and ``metadata``).
        base: the mechanism's parameters.
        cands: the candidates to try (default: the whole catalogue).
        margin: ΔBIC margin.
        fit_dt_max: largest fit timestep [s].
        max_effects: most effects to add (0: none is tried).
        nthread: rollout threads (default: the CPU count; with two or more, a second
            process shares the batches stepped in Python, :class:`.rollouts.Simulator`;
            1: one thread, one process). The results do not depend on it.
        progress: called with a line of text per step.
        time_budget: seconds the work may take (None, the default, here and on the
            command line: unbounded, so that the same inputs give the same diagnosis
            however busy the machine). It is checked between fits (:mod:`.budget`): once
            spent, the selection stops where it is, the diagnosis is finished from what
            was fitted, ``complete`` is False, and ``budget_ran_out`` and ``not_fitted``
            say what was cut short.
        clock: the clock the budget reads [s] (default ``time.perf_counter``; only read
            with a ``time_budget``).

    Returns:
        The :class:`Diagnosis`.

    Raises:
        InputError: measurements that cannot be diagnosed (see :func:`prepare`), or a
            run on which the baseline model itself diverges.
    """
    t0 = time.perf_counter()  # elapsed_s is reported, never read to decide anything
    budget = Budget(time_budget, clock)
    series = prepare(measurements, base)
    with Workflow(series, cands=cands, margin=margin, fit_dt_max=fit_dt_max, max_effects=max_effects,
                  nthread=nthread, progress=progress, budget=budget) as wf:
        sel = wf.select()
        final = sel.final
        if not wf.out_of_time("the final model: not refitted on its accurate timestep"):
            final = wf.checked(sel.final)
            if final is not sel.final:
                wf.finalize(final, sel.found)
        err_after = wf.dt_error(final)
        err_before = wf.dt_error(sel.baseline)
        before = wf.predictions(sel.baseline, wf.fine_dt)
        after = wf.predictions(final, wf.fine_dt)
        d = Diagnosis(series, wf.noise, sel.baseline, final, sel.rounds, sel.found, before, after, err_before,
                      err_after, _ambiguity(wf, sel, series), margin, wf.fit_dt, wf.fine_dt,
                      base_params=series[0].params, max_effects=max_effects, not_fitted=sel.not_fitted,
                      budget_s=budget.seconds, budget_ran_out=budget.ran_out,
                      outliers=[s.outliers.tolist() for s in series],
                      theta_dot0=list(final.theta_dot0) or [0.0] * len(series))
        # Each later stage reads the diagnosis and returns its own output; none changes
        # what an earlier one decided. Discovery asks the verdict's checks.
        d = dataclasses.replace(d, checks=verdict_checks(wf, d, budget=budget), work=wf.work())
    disc = discover(d, budget=budget)
    d = dataclasses.replace(d, discovered=disc.entries if disc is not None else [], discovery=disc,
                            budget_ran_out=budget.ran_out, budget_cuts=list(budget.cuts))
    # Last, once the model is decided: platform_updated.xml and its replay on every run.
    return dataclasses.replace(d, replay=updated_model.check(d), elapsed_s=time.perf_counter() - t0)
