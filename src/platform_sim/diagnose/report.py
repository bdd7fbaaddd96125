"""Report: what ``platform-sim diagnose`` writes (docs/conventions.md §8) from a
:class:`~platform_sim.diagnose.result.Diagnosis`: diagnosis.json, report.md, PNG figures
and platform_updated.xml.

Figures are built without pyplot's global state (headless); each function returns a
``matplotlib.figure.Figure``. :func:`write` stages every file and moves them into the
output folder only when all of them were written (``outputs.staged_dir``); the files a
previous diagnosis left there that this one does not write are then removed
(:data:`OUR_FILES`), so that the folder never mixes two runs. Other files are kept.
"""

from __future__ import annotations

import fnmatch
import json
import math
import os
import re
from pathlib import Path
from typing import NamedTuple

import numpy as np
from matplotlib.figure import Figure

from .. import markdown
from ..errors import CheckFailed, InputError
from ..outputs import staged_dir
from . import discovery_report
from .candidates import Candidate, candidate_bounds, dynamic
from .checks import at_bound
from .design import MAX_DESIGNED
from .residuals import EXPLAINED_RATIO
from .result import Diagnosis
from .selection import SHORT_HORIZON

OUR_FILES = ("diagnosis.json", "report.md", "platform_updated.xml", "candidates.png", "experiment_*.png",
             "mechanism_*.png") + discovery_report.FILE_PATTERNS
"""The names a diagnosis writes into its folder (a previous one's are replaced)."""


class Figured(NamedTuple):
    """A figure and its caption."""

    figure: Figure
    caption: str


class Pictures(NamedTuple):
    """The pictures of the updated mechanism, or why there are none."""

    files: list[str]
    why_not: str | None


# ---------------------------------------------------------------------------------------
# figures


def _safe(name: str) -> str:
    # runs.MAX_NAME bounds the name; the cap keeps a file name within any file system's.
    return (re.sub(r"[^A-Za-z0-9_.-]+", "_", name) or "run")[:120]


def experiment_figure(d: Diagnosis, k: int) -> Figure:
    """One run: measured θ against the model before and after (top), residuals (bottom);
    the wild samples set aside are red crosses on top and left out below."""
    s = d.series[k]
    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    ax, axr = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    ax.plot(s.t, np.degrees(s.theta), ".", ms=2.5, color="0.35", label="measured")
    if len(s.outliers):
        ax.plot(s.t[s.outliers], np.degrees(s.theta[s.outliers]), "x", ms=6, color="red",
                label=f"wild samples set aside ({len(s.outliers)})")
    ax.plot(s.t, np.degrees(d.before[k]), color="tab:red", lw=1.4, label="model before (baseline)")
    label_after = "model after: " + (", ".join(str(e) for e in d.effects) or "no effect")
    ax.plot(s.t, np.degrees(d.after[k]), color="tab:blue", lw=1.4, ls="--", label=label_after)
    ax.set_ylabel("θ [°]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    rb, ra = (np.where(s.keep, x - s.theta, np.nan) for x in (d.before[k], d.after[k]))
    ax.set_title(f"{s.name}: RMSE {math.degrees(_rms(rb)):.4f}° before, "
                 f"{math.degrees(_rms(ra)):.4f}° after (noise {math.degrees(d.sigma):.4f}°)",
                 fontsize=9)
    sg = math.degrees(d.sigma)
    axr.axhspan(-sg, sg, color="0.85", label="±σ̂ (noise)")
    axr.plot(s.t, np.degrees(rb), color="tab:red", lw=0.8, label="before")
    axr.plot(s.t, np.degrees(ra), color="tab:blue", lw=0.8, label="after")
    axr.set_ylabel("model − measured [°]")
    axr.set_xlabel("t [s]")
    axr.grid(alpha=0.3)
    axr.legend(fontsize=7, loc="best")
    return fig


def candidates_figure(d: Diagnosis) -> Figure:
    """ΔBIC of every candidate in every round (symlog), the margin and the one accepted."""
    n = max(1, len(d.rounds))
    height = max(3.0, 0.22 * max((len(r.ranking) for r in d.rounds), default=10) + 1.2)
    fig = Figure(figsize=(5.4 * n, height), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    for ax, (i, rd) in zip(axes, enumerate(d.rounds)):
        names = [str(r.cand) + ("" if r.fit else " (screen)") for r in rd.ranking]
        vals = [r.delta_bic for r in rd.ranking]
        colors = ["tab:green" if rd.accepted is r else ("tab:orange" if r in rd.ambiguous else
                  ("tab:blue" if r.fit else "0.7")) for r in rd.ranking]
        y = np.arange(len(vals))[::-1]
        ax.barh(y, vals, color=colors)
        ax.set_yticks(y, names, fontsize=6.5)
        ax.set_xscale("symlog", linthresh=10)
        ax.axvline(-d.margin, color="k", ls="--", lw=0.8)
        ax.axvline(0, color="k", lw=0.5)
        acc = f"adds {rd.accepted.cand}" if rd.accepted else "nothing helps"
        ax.set_title(f"round {i + 1}: {acc}", fontsize=8)
        ax.set_xlabel("ΔBIC (dashed: −margin)")
        ax.grid(alpha=0.3, axis="x")
    return fig


def _rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.nanmean(x**2))) if x.size else 0.0


def figures(d: Diagnosis) -> dict[str, Figured]:
    """File name → figure and caption."""
    out = {}
    for k, s in enumerate(d.series):
        out[f"experiment_{_safe(s.name)}.png"] = Figured(
            experiment_figure(d, k), f"{s.name}: measured against the model before and after, and the residuals")
    if d.rounds:
        out["candidates.png"] = Figured(candidates_figure(d), "Candidate ranking, every round (ΔBIC; green: added, "
                                        "orange: ambiguous with it, grey: ranked by its screening only)")
    out.update({k: Figured(*v) for k, v in discovery_report.figures(d, _safe).items()})
    return out


# ---------------------------------------------------------------------------------------
# the picture of the updated mechanism


def _render(d: Diagnosis, folder: Path) -> Pictures:
    """The updated mechanism (with the effects found, e.g. a payload) at the start and
    end of each measured run (or why no picture could be drawn)."""
    try:
        from .. import render
    except Exception as exc:  # noqa: BLE001 - rendering is optional here
        return Pictures([], f"rendering unavailable ({type(exc).__name__}: {exc})".splitlines()[0])
    try:
        ok, why = render.available()
        if not ok:
            return Pictures([], f"rendering unavailable ({why})")
        dyn = dynamic(d.effects)
        names = []
        for k, s in enumerate(d.series):
            name = f"mechanism_{_safe(s.name)}.png"
            render.snapshot_pair(float(d.final.theta0[k]), float(d.after[k][-1]), folder / name, [*s.known, *dyn],
                                 params=s.params, width=320, height=240,
                                 titles=(f"{s.name} start", f"{s.name} end"), times=(0.0, float(s.t[-1])))
            names.append(name)
    except Exception as exc:  # noqa: BLE001 - a picture must never fail the diagnosis
        return Pictures([], f"rendering failed ({type(exc).__name__}: {exc})".splitlines()[0])
    return Pictures(names, None)


# ---------------------------------------------------------------------------------------
# report.md


def _fmt(x, unit: str = "") -> str:
    if x is None:
        return "—"
    return f"{x:.4g}{(' ' + unit) if unit else ''}"


def _units(e) -> dict[str, str]:
    return {pi.name: pi.unit for pi in Candidate(e.name, e.where).params}


def _checks_section(d: Diagnosis) -> list[str]:
    """The verdict's tests (diagnose/checks.py) as a table, and why it is not explained."""
    rows = [(c.name, c.subject or "all", "pass" if c.passed and c.tested else "not tested" if c.passed else "**FAIL**",
             c.detail) for c in d.all_checks()]
    out = ["## Verdict checks", ""] + markdown.table(("test", "of", "result", "detail"), rows) + [""]
    out += [f"`at_noise`: the run's RMSE ≤ {EXPLAINED_RATIO:g} σ̂; `white`: Ljung–Box test of the run's residual (level "
            "Bonferroni-corrected over the runs); `needed`: removing the effect costs ≥ the margin in BIC; "
            "`determined`: its magnitude's 95 % interval excludes neutral; `plausible`: every value in the "
            "registry's plausible range (`platform-sim effects`); `off_bounds`: no value at a fit bound; "
            "`consistent`: refitted leaving each run out, the parameters agree within their intervals or the "
            "left-out run is predicted at the noise.", ""]
    extra = [f.text for f in d.failures() if f.check is None]
    if extra:
        out += [f"Also not explained because {', and '.join(extra)}.", ""]
    return out


def _inputs_lines(d: Diagnosis) -> list[str]:
    """report.md's lines on the wild samples set aside and the runs that start moving
    (none when there are neither)."""
    out = []
    wild = [(s.name, s.outliers) for s in d.series if len(s.outliers)]
    if wild:
        out += ["Wild samples set aside (each off the straight lines through its neighbours on both sides by more "
                "than 5 robust standard deviations; left out of the noise estimate, the fits, the RMSEs and the "
                "verdict; red crosses in the figures): "
                + "; ".join(f"{name}: {len(idx)} (samples {', '.join(map(str, idx))})" for name, idx in wild) + ".", ""]
    moving = [k for k, s in enumerate(d.series) if s.theta_dot0_guess is not None]
    if moving:
        parts = []
        for k in moving:
            se = d.final.theta_dot0_stderr[k] if k < len(d.final.theta_dot0_stderr) else None
            parts.append(f"{d.series[k].name}: {math.degrees(d.series[k].theta_dot0_guess):.2f} °/s from its first "
                         f"{1e3 * d.series[k].start.window:.0f} ms, fitted {math.degrees(d.theta_dot0[k]):.3f}"
                         + (f" ± {math.degrees(se):.2g}" if se is not None else "") + " °/s")
        out += ["Runs that start moving (their first samples rule out a start from rest), each fitted with its "
                "own θ̇(0); the others start from rest, θ̇(0) = 0: " + "; ".join(parts) + ".", ""]
    return out


def report_markdown(d: Diagnosis, j: dict, figs: dict[str, Figured], picture: Pictures, replay_err: float) -> str:
    """report.md: the verdict, the data, where the model and the data disagree, the
    effects found, the RMSE before and after, the candidate ranking, the figures, the
    updated model and the method."""
    deg = math.degrees
    status = "Explained." if d.explained else "Not explained." if d.complete else "Unfinished (time budget)."
    out = ["# platform-sim diagnose", "", "**" + status + "** " + d.verdict(), ""]
    out += [f"RMSE over all {sum(s.n for s in d.series)} samples: **{j['rmse_before_deg']:.4f}° before, "
            f"{j['rmse_after_deg']:.4f}° after**; noise σ̂ = {j['noise_deg']:.4f}° "
            f"(explained needs every check below to pass; one of them: each run's RMSE ≤ {EXPLAINED_RATIO:g} σ̂ = "
            f"{EXPLAINED_RATIO * j['noise_deg']:.4f}°). {d.elapsed_s:.1f} s of computation.", ""]
    out += _checks_section(d)

    rows = []
    for k, s in enumerate(d.series):
        f = np.unique(s.force)
        force = f"{f[0]:g}" if f.size == 1 else f"{f.min():g} … {f.max():g}"
        rows.append((s.name, s.source, s.n, f"{s.t[-1]:.3f}", force, f"{deg(s.theta[0]):.4f}",
                     f"{deg(d.noise.per_series[k]):.4f}"))
    out += ["## Data", ""] + markdown.table(
        ("run", "file", "samples", "duration [s]", "force [N]", "θ(0) measured [°]", "σ̂ [°]"), rows)
    out += ["", f"Noise: {d.noise.method}: σ̂ = {deg(d.sigma):.4f}°. The fourth (divided) difference of a smooth "
            "run sampled at 1 kHz is far below the noise, so it is noise with variance 70 σ².", ""]
    # What each run's own model holds beyond the common one, and logs whose time was shifted.
    own = [f"- {s.name}: known load{'s' if len(s.known) > 1 else ''} (`# payload:`) "
           + "; ".join(f"`{e}`" for e in s.known) for s in d.series if s.known]
    own += [f"- {s.name}: gravity {s.params.g:g} m/s² (`# gravity:`)" for s in d.series
            if s.params.g != d.base_params.g]
    own += [f"- {s.time_note}." for s in d.series if s.time_note]
    if own:
        out += ["Per run (part of that run's model under the effects fitted to all; the log's time):", *own, ""]
    out += _inputs_lines(d)

    out += ["## Where the model and the data disagree (baseline model)", "",
            "The MuJoCo baseline (Table 1, no effect), each run's θ(0) fitted (a nuisance parameter: the "
            "first sample is measured like the others, with its noise and any bias; a θ(0) fitted far from it "
            "is itself a sign that the model is off).", ""]
    out += markdown.table(
        ("run", "θ(0) fitted − measured [°]", "RMSE [°]", "× noise", "max [°]", "lag-1 autocorr.", "where and how"),
        [(e["name"], f"{e['theta0_before_deg'] - e['theta0_measured_deg']:+.4f}", f"{e['before']['rmse_deg']:.4f}",
          f"{e['before']['rmse_over_noise']:.1f}", f"{e['before']['max_abs_deg']:.4f}",
          f"{e['before']['lag1_autocorr']:.2f}", e["before"]["description"]) for e in j["experiments"]])
    out += ["", "Shares of each run's residual mean square carried by a constant offset, a drift linear in t, and "
            "a term in θ̇ (least squares on 1, t and the model's θ̇); lag-1 autocorrelation ≈ 0 means white "
            "noise, → 1 a systematic residual.", ""]

    out += ["## Effects found", ""]
    if not j["effects"]:
        out += ["None: " + ("the baseline explains the data." if d.explained else
                            "no candidate beat the unchanged model by the margin."), ""]
    else:
        rows = []
        for i, (e, ent) in enumerate(zip(d.effects, j["effects"]), 1):
            units = _units(e)
            for pn, v in e.values.items():
                se, ci = ent["stderr"].get(pn), ent["ci95"].get(pn)
                interval = "not determined by the data" if ci is None else f"{v - ci:.4g} … {v + ci:.4g}"
                if pn in ent["ci95_past_bounds"]:
                    interval += " (runs past the parameter's bounds)"
                rows.append((i, ent["name"] + ("@" + ent["where"] if ent["where"] else ""), pn,
                             _fmt(v, units.get(pn, "")), _fmt(se), interval, f"{ent['delta_bic']:+.1f}",
                             _fmt(ent["delta_bic_final"])))
        out += markdown.table(("#", "effect", "parameter", "value", "std. error", "95 % interval", "ΔBIC when added",
                               "ΔBIC in the final model"), rows)
        out += ["", "Spec strings: " + ", ".join(f"`{ent['spec']}`" for ent in j["effects"]), ""]
        for ent in j["effects"]:
            for i, a in enumerate(ent.get("ambiguous_with", [])):
                label = a["name"] + ("@" + a["where"] if a["where"] else "")
                ta = a.get("tell_apart")
                line = (f"- **Ambiguous**: `{label}` explains the data almost as well as `{ent['spec']}` "
                        f"(ΔBIC {a['delta_bic']:+.1f} against {ent['delta_bic']:+.1f}; margin {d.margin:g}).")
                if ta:
                    line += (f" The standard experiment `{ta['experiment']}` tells them apart: the two fitted models "
                             f"differ there by {ta['rms_diff_deg']:.4f}° RMS (max {ta['max_diff_deg']:.4f}°, "
                             f"{ta['over_noise']:.1f} × noise).")
                    pr = ta.get("profile")
                    if pr:
                        line += (f" Of the force profiles, `{pr['force_profile']}` from {pr['theta0_deg']:g}° splits "
                                 f"them best: {pr['rms_diff_deg']:.4f}° RMS over {pr['t_end_s']:g} s "
                                 f"({pr['over_noise']:.1f} × noise); run it on the rig, or simulate it with "
                                 f"`{pr['simulate']}`.")
                elif i >= MAX_DESIGNED:
                    line += (f" No run is proposed for it: only the {MAX_DESIGNED} closest alternatives get one "
                             "(so many alternatives mean runs that determine little).")
                elif d.budget_ran_out:
                    line += " The time budget ran out before a run to tell them apart was proposed."
                else:
                    line += " No standard experiment could be run on both to tell them apart."
                out.append(line)
        out.append("")

    out += discovery_report.section(d)

    rows = [(e["name"], f"{e['before']['rmse_deg']:.4f}", f"{e['after']['rmse_deg']:.4f}",
             f"{e['after']['rmse_over_noise']:.2f}", f"{e['theta0_after_deg'] - e['theta0_measured_deg']:+.4f}",
             e["after"]["description"]) for e in j["experiments"]]
    rows.append(("**all**", f"**{j['rmse_before_deg']:.4f}**", f"**{j['rmse_after_deg']:.4f}**",
                 f"**{j['rmse_after_deg'] / j['noise_deg']:.2f}**", "", ""))
    out += ["## RMSE before and after", ""] + markdown.table(
        ("run", "before [°]", "after [°]", "after / noise", "θ(0) fitted − measured, after [°]",
         "after: where and how"), rows) + [""]

    out += ["## Candidate ranking", ""]
    for i, rd in enumerate(d.rounds):
        acc = f"added **{rd.accepted.cand}**" if rd.accepted else "nothing helps: selection ends"
        rows = []
        for r, rk in enumerate(rd.ranking, 1):
            vals = rk.fit.effects[-1].values if rk.fit else rk.screen.values
            bounds = candidate_bounds(rk.cand, d.series, rk.fit.dt if rk.fit else d.fit_dt)
            txt = ", ".join(f"{k}={v:.4g}" + (" (at its bound)" if at_bound(v, b, pi.scale) else "")
                            for (k, v), b, pi in zip(vals.items(), bounds, rk.cand.params))
            rm = f"{deg(rk.fit.rmse * d.sigma):.4f}" if rk.fit else "—"
            rows.append((r, rk.cand, f"{rk.delta_bic:+.1f}", rk.scored_by, txt, rm))
        out += [f"### Round {i + 1}: from {rd.base.label()}, {acc} ({rd.seconds:.1f} s)", ""] + markdown.table(
            ("rank", "candidate", "ΔBIC", "scored by", "fitted values", "RMSE [°]"), rows) + [""]
    out += ["ΔBIC is BIC with the candidate added (all effects refitted) minus BIC without it. Every candidate "
            "is screened (its linear step, and where that cannot stand for it its grid); those whose promise "
            "reaches half the best score of the round are fitted on the round's timestep, and the contenders "
            "are then settled (refitted on the timestep accurate for them, or fitted on): `fit` is a settled "
            "fit, `fit on ... s, not settled` one scored on the fit timestep only, `fit on the first ... s` "
            "one fitted on the runs' first part (short of the bar there) and scored on the whole runs. "
            "`screen`: not fitted (see below), ranked by its best screening point; `linear prediction`: by "
            "what its linear step predicts (no gain worth simulating).", ""]
    if d.not_fitted or d.budget_ran_out:
        out += ["## Not fitted", ""]
        if d.budget_ran_out:
            out += [f"The time budget ({d.budget_s:g} s) ran out; not done: {'; '.join(d.not_done())}.", ""]
        if d.not_fitted:
            out += markdown.table(("round", "candidate", "why"),
                                  [(nf.get("round", "—"), nf["candidate"], nf["reason"]) for nf in d.not_fitted])
            out += [""]

    out += ["## Figures", ""]
    for name, (_fig, caption) in figs.items():
        out += markdown.image(caption, name)
    pictures, why_not = picture
    if pictures:
        out += markdown.image("The updated mechanism (with the effects found) at the start and end of each run",
                              *pictures, alt=pictures)
    else:
        out += [f"(No picture of the mechanism: {why_not}.)", ""]

    out += ["## Updated model", "",
            f"`platform_updated.xml`: the MJCF model with the effects found (timestep {d.fine_dt:g} s). Compiled from "
            f"its text and run on every measured run with the fitted θ(0) (and the run's known loads and gravity, "
            f"listed in its custom text `platform_sim_runs` where any differ), it reproduces the fitted runs to "
            f"{replay_err:.2g} rad (tolerance {d.replay.tolerance_rad:g} rad)."]
    sensors = [e for e in d.effects if e.kind.is_sensor]
    if sensors:
        out.append("Sensor effects change the measurement, not the mechanism: "
                   + ", ".join(f"`{str(e)}`" for e in sensors)
                   + " must be applied to its θ (they are recorded in its custom text `platform_sim_effects`).")
    out.append("")

    ts = j["timestep"]
    out += ["## Method", "",
            "- **Simulation**: each run on the MuJoCo model (RK4), from rest at its fitted θ(0)"
            + (" (a run that starts moving: at its fitted θ̇(0) too)" if any(d.theta_dot0) else "") + ", with the measured "
            "force held from each sample to the next; all runs of all parameter sets of an optimizer step in one "
            "`mujoco.rollout` call per model structure.",
            f"- **Fits**: every candidate's parameters, the effects already found and every run's θ(0) jointly, "
            "within bounds, by `mujoco.minimize.least_squares` (bounded Levenberg-Marquardt), first on "
            f"each run's first {SHORT_HORIZON:g} s, then on the whole run; standard errors from s² (JᵀJ)⁻¹ at "
            "the optimum (J the residuals' Jacobian, s² = RSS/(n − k)), 95 % intervals with the Student-t "
            "quantile.",
            f"- **Score**: BIC = n ln(RSS/n) + k ln n over all n samples, k the fitted numbers (θ(0)s included). "
            f"A candidate is added when it lowers BIC by ≥ {d.margin:g}; after each addition, an effect whose "
            f"removal costs < {d.margin:g} is dropped; the selection stops when no candidate helps. Candidates "
            f"within {d.margin:g} of the one added are reported as ambiguous with it.",
            f"- **Timestep**: fits on {ts['fit_s']:g} s (final fit on {ts['final_fit_s']:g} s), checked against "
            f"{ts['fine_s']:g} s: RMS difference {ts['fit_vs_fine_rms_over_noise']['before']:.2g} (before) and "
            f"{ts['fit_vs_fine_rms_over_noise']['after']:.2g} (after) × noise. The curves and RMSEs above are on "
            f"{ts['fine_s']:g} s.", ""]
    return "\n".join(out)


# ---------------------------------------------------------------------------------------
# writing


def _stale(folder: Path, written: set[str]) -> list[Path]:
    """The files of an earlier diagnosis in ``folder`` that this one did not write."""
    if not folder.is_dir():
        return []
    return [p for p in folder.iterdir() if p.is_file() and p.name not in written
            and any(fnmatch.fnmatchcase(p.name, pat) for pat in OUR_FILES)]


def write(d: Diagnosis, out_dir: str | Path, *, render: bool = True) -> dict:
    """Writes diagnosis.json, report.md, the figures and platform_updated.xml into out_dir
    (staged: all or nothing), then removes an earlier diagnosis's files it did not write.

    Nothing is simulated here: the updated MJCF and its replay are ``d.replay``, made by
    ``diagnose`` (:func:`.updated_model.check`).

    Raises:
        CheckFailed: the updated MJCF does not reproduce the fitted run (``d.replay``);
            then nothing is written.
        ValueError: ``d`` has no replay (it was not made by ``diagnose``).

    Returns:
        The diagnosis.json content.
    """
    rep = d.replay
    if rep is None:
        raise ValueError("report.write needs the diagnosis's replay check (diagnose() makes it)")
    if not rep.passed:
        raise CheckFailed(f"platform_updated.xml does not reproduce the fitted run: off by {rep.max_abs_rad:.3g} rad "
                          f"(tolerance {rep.tolerance_rad:g} rad)")
    err = rep.max_abs_rad
    j = d.to_json()
    figs = figures(d)
    out_dir = Path(out_dir)
    with staged_dir(out_dir) as stage:
        (stage / "platform_updated.xml").write_text(rep.xml)
        for name, fg in figs.items():
            fg.figure.savefig(stage / name, dpi=110)
        picture = _render(d, stage) if render else Pictures([], "not asked for (--no-render)")
        j["figures"] = list(figs) + picture.files
        (stage / "report.md").write_text(report_markdown(d, j, figs, picture, err) + "\n")
        (stage / "diagnosis.json").write_text(json.dumps(_finite(j), indent=2) + "\n")
        written = {p.name for p in stage.iterdir()}
    for p in _stale(out_dir, written):
        p.unlink(missing_ok=True)
    return j


def _finite(x):
    """JSON has no inf/NaN: they become null."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, np.generic):
        return _finite(x.item())
    return x


def summary_lines(d: Diagnosis) -> list[str]:
    """What the command prints."""
    deg = math.degrees
    lines = [d.verdict(), ""]
    for i, (e, x) in enumerate(zip(d.effects, d.found)):
        se = d.final.stderr[i]
        vals = ", ".join(f"{k}={v:.4g}" + (f" ± {se[k]:.2g}" if se.get(k) is not None else "")
                         for k, v in e.values.items())
        lines.append(f"  effect {i + 1}: {e.name}{'@' + e.where if e.where else ''}: {vals} (dBIC {x.delta_bic:+.1f})")
        for a in x.ambiguous:
            lines.append(f"    ambiguous with {a.cand} (dBIC {a.delta_bic:+.1f})")
    lines.append(f"  RMSE {deg(d.rmse_before):.4f} deg -> {deg(d.rmse_after):.4f} deg, noise {deg(d.sigma):.4f} deg")
    return lines
