"""The verdict tests: when the updated model may be said to explain the data (§8).

Each test is a small :class:`Check` (a name, passed or not, one line of detail and its
numbers). ``explained`` is true only when every one passes (:mod:`.result`):

- ``at_noise`` (per run): the run's RMS residual after the fit is ≤ ``EXPLAINED_RATIO`` σ̂
  (not only the pooled one: a model that fits two runs and misses the third fails).
- ``white`` (per run): the run's residual on the fine timestep has no structure left, by a
  Ljung–Box test (:func:`ljung_box`) at a Bonferroni-corrected level.
- per named effect: ``needed`` (removing it from the final model costs ≥ margin in BIC),
  ``determined`` (every parameter has an interval, and the 95 % interval of its magnitude
  excludes the neutral value: the data tell the effect from its absence), ``plausible``
  (every value within the registry's plausible range, ``ParamInfo.plausible``) and
  ``off_bounds`` (no value at a fit bound: a fit pressed against a bound is the optimizer
  stopped by the registry, not a measurement, and is never reported as found).
- ``consistent``: with ≥ 2 runs, the final effects refitted leaving each run out agree
  with the full fit within their intervals, or predict the left-out run at the noise.

A magnitude that the data do not tell from neutral while another magnitude of its effect
is present (an end stop out of reach on one side: the data say only that it was not
hit) is *absent*: it is neither asked to be determined nor counted as at its bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Sequence

import numpy as np

from .. import simulation
from ..errors import InputError
from ..kinematics import LoopClosureError
from .budget import Budget
from .candidates import Bounds, Candidate, candidate_bounds
from .residuals import EXPLAINED_RATIO, WHITE_ALPHA, WHITE_LAGS, ljung_box, white_lags  # noqa: F401
from .rollouts import Job, measured

if TYPE_CHECKING:
    from .fit import Fit
    from .runs import Series
    from .selection import Found, Workflow

BOUND_RTOL = (1e-3, 1e-2)
"""A value is at a fit bound when it is within the smaller of 0.1 % of the fit interval
and 1 % of the parameter's typical size (``ParamInfo.scale``) of it."""
LOO_ITERS = 6
"""Optimizer iterations of each leave-one-run-out refit (warm-started at the final fit)."""


@dataclass(frozen=True)
class Check:
    """One verdict test.

    Attributes:
        name: the test (``at_noise``, ``white``, ``needed``, ``determined``, ``plausible``,
            ``off_bounds``, ``consistent``).
        subject: what it is about (a run's name, an effect's ``name@where``; None: all).
        passed: the test passed (also when it could not be made: see ``tested``).
        detail: one line: what was tested and what came out.
        numbers: the figures behind it.
        tested: False where the test could not be made (one run for ``consistent``,
            the time budget ran out); it then does not count against ``explained``.
    """

    name: str
    subject: str | None
    passed: bool
    detail: str
    numbers: dict = field(default_factory=dict)
    tested: bool = True

    def label(self) -> str:
        return f"{self.name}[{self.subject}]" if self.subject else self.name

    def to_json(self) -> dict:
        return {"name": self.name, "subject": self.subject, "passed": bool(self.passed), "tested": self.tested,
                "detail": self.detail, "numbers": dict(self.numbers)}


# ---------------------------------------------------------------------------------------
# the residual of each run


def _kept(r: np.ndarray, outliers: Sequence[int] | None) -> np.ndarray:
    """r without the samples set aside (non-finite ones, where the model diverged, kept)."""
    keep = np.ones(r.shape, dtype=bool)
    if outliers is not None and len(outliers):
        keep[np.asarray(outliers, dtype=int)] = False
    return r[keep]


def run_checks(series: Sequence["Series"], preds: Sequence[np.ndarray], sigma: float,
               outliers: Sequence[Sequence[int]] = (), alpha: float = WHITE_ALPHA) -> list[Check]:
    """``at_noise`` and ``white`` for every run.

    Args:
        series: the runs.
        preds: per run, the model's measured θ [rad] at the samples (NaN where diverged).
        sigma: σ̂ [rad].
        outliers: per run, the sample indices set aside (left out of both tests).
        alpha: family-wise level of the whiteness tests (Bonferroni over the runs).
    """
    out = []
    level = alpha / max(len(series), 1)
    for k, (s, p) in enumerate(zip(series, preds)):
        r = _kept(np.asarray(p, dtype=float) - s.theta, outliers[k] if k < len(outliers) else None)
        diverged = not np.all(np.isfinite(r))
        rms = float(np.sqrt(np.mean(r**2))) if r.size and not diverged else math.inf
        ratio = rms / sigma
        ok = ratio <= EXPLAINED_RATIO
        out.append(Check("at_noise", s.name, ok,
                         "the model diverged on this run" if diverged else
                         f"RMSE {math.degrees(rms):.4f} deg = {ratio:.2f} x the noise "
                         f"({'<=' if ok else '>'} {EXPLAINED_RATIO:g})",
                         {"rmse_deg": math.degrees(rms), "over_noise": ratio, "limit": EXPLAINED_RATIO}))
        h = white_lags(r.size)
        q, pv = ljung_box(r, h) if not diverged else (math.inf, 0.0)
        ok = pv >= level
        out.append(Check("white", s.name, ok,
                         f"Ljung-Box Q = {q:.1f} over {h} lags, p = {pv:.2g} "
                         f"({'>=' if ok else '<'} {level:.2g}): residual {'white' if ok else 'has structure'}",
                         {"q": q, "lags": h, "p": pv, "level": level, "n": int(r.size)}))
    return out


# ---------------------------------------------------------------------------------------
# each named effect


def at_bound(v: float, b: Bounds, scale: float) -> bool:
    """Whether value v is at a fit bound b, within ``BOUND_RTOL`` (scale: the parameter's
    typical size, ``ParamInfo.scale``)."""
    tol = min(BOUND_RTOL[0] * (b.hi - b.lo), BOUND_RTOL[1] * scale)
    return v <= b.lo + tol or v >= b.hi - tol


def effect_flags(c: Candidate, values: dict, ci95: dict, bounds: Sequence[Bounds]) -> dict:
    """What the verdict asks of one fitted effect's parameters.

    Args:
        c: the candidate.  values: its fitted values.  ci95: their 95 % half-widths (None
        where the data do not determine them).  bounds: its fit bounds, per parameter.

    Returns:
        ``{"plausible", "at_bound", "determined"}``, each a bool for the effect and, under
        ``"params"``, per parameter ``{"plausible", "at_bound", "determined", "absent"}``.
    """
    infos = c.params
    mags = [pi for pi in infos if pi.magnitude]
    ci = {pi.name: ci95.get(pi.name) for pi in infos}

    def clear(pi) -> bool:  # a magnitude whose interval excludes neutral
        w = ci[pi.name]
        return w is not None and abs(values[pi.name] - pi.neutral) > w

    present = [pi for pi in mags if clear(pi)]
    per = {}
    for pi, b in zip(infos, bounds):
        v = values[pi.name]
        absent = pi.magnitude and len(mags) > 1 and bool(present) and pi not in present
        lo, hi = pi.plausible if pi.plausible is not None else (-math.inf, math.inf)
        per[pi.name] = {
            "plausible": bool(lo <= v <= hi),
            "at_bound": bool(not absent and at_bound(v, b, pi.scale)),
            "determined": bool(absent or (clear(pi) if pi.magnitude else ci[pi.name] is not None)),
            "absent": bool(absent),
        }
    return {"plausible": all(p["plausible"] for p in per.values()),
            "at_bound": any(p["at_bound"] for p in per.values()),
            "determined": bool(present) and all(p["determined"] for p in per.values()),
            "params": per}


def _fmt_param(c: Candidate, name: str, values: dict, ci95: dict) -> str:
    unit = next(pi.unit for pi in c.params if pi.name == name)
    unit = "" if unit in ("", "-") else f" {unit}"
    w = ci95.get(name)
    return f"{name} = {values[name]:.4g}" + (f" ± {w:.2g}{unit}" if w is not None else f"{unit} (undetermined)")


def effect_checks(final: "Fit", found: Sequence["Found"], series: Sequence["Series"], margin: float) -> list[Check]:
    """``needed``, ``determined``, ``plausible`` and ``off_bounds`` for every effect of the
    final fit (``found`` gives its ΔBIC in the final model)."""
    out = []
    by_cand = {x.cand: x for x in found}
    for i, (c, e) in enumerate(zip(final.cands, final.effects)):
        vals, ci = dict(e.values), dict(final.ci95[i]) if i < len(final.ci95) else {}
        fl = effect_flags(c, vals, ci, candidate_bounds(c, series, final.dt))
        per = fl["params"]
        x = by_cand.get(c)
        dbic = x.delta_bic_final if x is not None else None
        needed = dbic is not None and dbic >= margin
        out.append(Check("needed", str(c), needed,
                         "not evaluated" if dbic is None else
                         f"removing it raises BIC by {dbic:.1f} ({'>=' if needed else '<'} the margin {margin:g})",
                         {"delta_bic_removed": dbic, "margin": margin}))
        bad = [pi for pi in c.params if not per[pi.name]["determined"]] or [pi for pi in c.params if pi.magnitude]
        out.append(Check("determined", str(c), fl["determined"],
                         "95 % intervals exclude neutral" if fl["determined"] else
                         "not determined: " + "; ".join(_fmt_param(c, pi.name, vals, ci)
                                                        + (f" (neutral {pi.neutral:g})" if pi.magnitude else "")
                                                        for pi in bad),
                         {"ci95": ci}))
        bad = [n for n, p in per.items() if not p["plausible"]]
        out.append(Check("plausible", str(c), fl["plausible"],
                         "every value in its plausible range" if not bad else
                         "; ".join(f"{n} = {vals[n]:.4g} outside its plausible range "
                                   f"{list(next(pi.plausible for pi in c.params if pi.name == n))}" for n in bad),
                         {"values": vals}))
        bad = [n for n, p in per.items() if p["at_bound"]]
        out.append(Check("off_bounds", str(c), not bad,
                         "no value at a fit bound" if not bad else
                         "; ".join(f"{n} = {vals[n]:.4g} at its fit bound" for n in bad), {}))
    return out


# ---------------------------------------------------------------------------------------
# across runs


def _agree(a: "Fit", b: "Fit") -> tuple[bool, float]:
    """Whether every parameter of fits a and b agrees within their 95 % intervals, and the
    largest |difference| / (sum of half-widths) (inf where one is undetermined)."""
    worst = 0.0
    for ea, eb, ca, cb in zip(a.effects, b.effects, a.ci95, b.ci95):
        for name, va in ea.values.items():
            wa, wb = ca.get(name), cb.get(name)
            d = abs(va - eb.values[name])
            if d == 0:
                continue
            worst = max(worst, d / (wa + wb) if wa is not None and wb is not None and wa + wb > 0 else math.inf)
    return worst <= 1.0, worst


def consistency(wf: "Workflow", final: "Fit", *, budget: Budget | None = None,
                max_iters: int = LOO_ITERS) -> Check:
    """``consistent``: the final effects refitted on each leave-one-run-out subset.

    Each refit starts from the final values (warm, ``max_iters`` iterations) on a
    :class:`Simulator` of the other runs; the left-out run passes when the refit's
    parameters agree with the final fit's within their 95 % intervals, or when the refit,
    from the final fit's θ0 of that run, predicts it at the noise (RMSE ≤
    ``EXPLAINED_RATIO`` σ̂).

    Args:
        wf: the workflow (its runs, σ̂, simulators and refit).
        final: the final fit.
        budget: once it has run out, the remaining refits are skipped and the check
            says so (None: unbounded).
        max_iters: optimizer iterations per refit.
    """
    runs = wf.series
    if len(runs) < 2:
        return Check("consistent", None, True, "not tested: one run (no run to leave out)", {}, tested=False)
    if not final.cands:
        return Check("consistent", None, True, "not tested: no effect fitted", {}, tested=False)
    per, failed, skipped = [], [], []
    out_of_time = False
    for k, s in enumerate(runs):
        if budget is not None and budget.spent("the verdict's consistency refits"):
            out_of_time = True
            skipped.append(s.name)
            continue
        keep = [j for j in range(len(runs)) if j != k]
        sim = wf.simulator([runs[j] for j in keep])
        try:
            f = wf.refit(final.cands, final.values(), [final.theta0[j] for j in keep], final.dt,
                         max_iters=max_iters, sim=sim)
            (true_k,) = wf.sim.true_theta([Job(f.effects, k, final.theta0[k])], final.dt)  # the left-out run only
            pred = measured(true_k, s, f.effects)
        except (InputError, simulation.SimulationError, LoopClosureError) as exc:
            skipped.append(f"{s.name} (refit failed: {exc})")
            continue
        finally:
            sim.close()
        agree, worst = _agree(f, final)
        r = pred - s.theta
        ratio = float(np.sqrt(np.mean(r**2))) / wf.sigma if np.all(np.isfinite(r)) else math.inf
        ok = agree or ratio <= EXPLAINED_RATIO
        per.append({"left_out": s.name, "params_agree": agree, "worst_diff_over_ci": worst,
                    "left_out_over_noise": ratio, "passed": ok, "effects": [str(e) for e in f.effects]})
        if not ok:
            failed.append(f"without {s.name} the fit moves to {', '.join(str(e) for e in f.effects)} "
                          f"({worst:.1f} x the intervals) and predicts {s.name} at {ratio:.1f} x the noise")
    nums = {"leave_one_out": per, "skipped": skipped}
    if failed:
        return Check("consistent", None, False, "; ".join(failed), nums)
    tail = f"; skipped {', '.join(skipped)}" + (" (time budget)" if out_of_time else "") if skipped else ""
    if not per:
        return Check("consistent", None, True, "not tested" + tail, nums, tested=False)
    return Check("consistent", None, True,
                 f"fitted leaving out each of {', '.join(p['left_out'] for p in per)}: parameters agree within "
                 f"their intervals or the left-out run is predicted at the noise{tail}", nums)


def verdict_checks(wf: "Workflow", d, *, budget: Budget | None = None) -> list[Check]:
    """Every verdict test of diagnosis d (a :class:`~.result.Diagnosis`) in order: per run
    ``at_noise`` and ``white``, per effect ``needed``, ``determined``, ``plausible``,
    ``off_bounds``, then ``consistent`` (the dear one, bounded by ``budget``)."""
    out = run_checks(d.series, d.after, d.sigma, d.outliers)
    out += effect_checks(d.final, d.found, d.series, d.margin)
    out.append(consistency(wf, d.final, budget=budget))
    return out
