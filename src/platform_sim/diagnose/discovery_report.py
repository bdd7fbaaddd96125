"""The discovered term in the report: its figures (each function returns a Figure, drawn
without pyplot's state) and its section of report.md."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from .. import markdown
from .discovery import Discovery
from .discovery_sim import ACTUATOR

FILE_PATTERNS = ("discovered_force.png", "discovered_gap_*.png")
"""The files of this module (report.py's OUR_FILES lists them)."""


def force_figure(disc: Discovery) -> Figure:
    """τ_missing against θ, θ̇, S and F (every run), with the fitted term at the same samples."""
    fig = Figure(figsize=(10.0, 7.0), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    panels = (("θ [°]", lambda v: np.degrees(v.theta)), ("θ̇ [°/s]", lambda v: np.degrees(v.dtheta)),
              ("S − S0 [mm]", lambda v: 1e3 * (v.S - v.S0)), ("F [N]", lambda v: v.F))
    for ax, (label, x) in zip(axes, panels):
        for k, (e, f) in enumerate(zip(disc.estimates, disc.fitted)):
            ax.plot(x(e.vars), 1e3 * e.tau, ".", ms=2, color=f"C{k}", alpha=0.5, label=f"{e.name}: τ_missing")
            ax.plot(x(e.vars), 1e3 * f, "x", ms=2.5, color="k", alpha=0.6,
                    label="fitted term" if k == 0 else None)
        ax.set_xlabel(label)
        ax.set_ylabel("generalized force [mN m]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle("Missing generalized force about the column pivot (inverse dynamics on the smoothed data) and the "
                 "discovered term", fontsize=9)
    return fig


def gap_figure(d, disc: Discovery, k: int) -> Figure:
    """One run: measured θ, the model without and with the discovered term (top), residuals (bottom)."""
    s = d.series[k]
    rb = np.where(s.keep, disc.before_term[k] - s.theta, np.nan)  # the wild samples set aside are left out
    ra = None if disc.after_term is None else np.where(s.keep, disc.after_term[k] - s.theta, np.nan)
    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    ax, axr = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    ax.plot(s.t, np.degrees(s.theta), ".", ms=2.5, color="0.35", label="measured")
    ax.plot(s.t, np.degrees(disc.before_term[k]), color="tab:red", lw=1.3, label="model")
    if disc.after_term is not None:
        ax.plot(s.t, np.degrees(disc.after_term[k]), color="tab:green", lw=1.3, ls="--", label="model + term")
    ax.set_ylabel("θ [°]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"{s.name}: RMSE {math.degrees(_rms(rb)):.4f}° without the term"
                 + (f", {math.degrees(_rms(ra)):.4f}° with it" if ra is not None else "")
                 + f" (noise {math.degrees(d.sigma):.4f}°)", fontsize=9)
    sg = math.degrees(d.sigma)
    axr.axhspan(-sg, sg, color="0.85", label="±σ̂")
    axr.plot(s.t, np.degrees(rb), color="tab:red", lw=0.8, label="model")
    if ra is not None:
        axr.plot(s.t, np.degrees(ra), color="tab:green", lw=0.8, label="model + term")
    axr.set_ylabel("model − measured [°]")
    axr.set_xlabel("t [s]")
    axr.grid(alpha=0.3)
    axr.legend(fontsize=7)
    return fig


def _rms(x) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if x.size else math.inf


def figures(d, safe) -> dict[str, tuple[Figure, str]]:
    """File name → (figure, caption); empty without a discovered term. ``safe`` makes a
    run name a file name."""
    disc = d.discovery
    if disc is None:
        return {}
    out = {"discovered_force.png": (force_figure(disc), "The missing generalized force against θ, θ̇, S and F, "
                                    "with the discovered term")}
    for k, s in enumerate(d.series):
        out[f"discovered_gap_{safe(s.name)}.png"] = (
            gap_figure(d, disc, k), f"{s.name}: measured against the model without and with the discovered term")
    return out


def section(d) -> list[str]:
    """The report.md section ``Discovered term`` (empty without one)."""
    disc = d.discovery
    if disc is None:
        return []
    deg = math.degrees
    base = ", ".join(f"`{e}`" for e in disc.base_effects) or "the baseline (no named effect)"
    out = ["## Discovered term (not a named effect)", "",
           f"Discovery ran because {disc.reason}. The missing generalized force about the column pivot was "
           "estimated along each run by inverse dynamics on the smoothed θ (quintic smoothing spline, "
           "Σ residual² = n σ̂²), against the analytic three-body model with " + base + ", and fitted by "
           "sequentially thresholded least squares on a library of candidate functions (threshold by BIC), then "
           "refitted on θ simulated forward. It is listed under `discovered` in diagnosis.json, never under "
           "`effects`, and it does not make the diagnosis explained: it names no mechanism.", ""]
    rows = []
    for e in disc.entries:
        dbic = "—" if e["delta_bic"] is None else f"{e['delta_bic']:+.1f}"
        rows.append((e["acts_on"], e["expression"], e["resembles"] or "none (R² {:.2f})".format(e["resemblance_r2"]),
                     dbic))
    out += markdown.table(("acts on", "term", "resembles", "ΔBIC (simulated, with − without)"), rows) + [""]
    if disc.after_term is not None:
        rows = [(s.name, f"{deg(_rms((b - s.theta)[s.keep])):.4f}", f"{deg(_rms((a - s.theta)[s.keep])):.4f}",
                 f"{_rms((a - s.theta)[s.keep]) / d.sigma:.2f}")
                for s, b, a in zip(d.series, disc.before_term, disc.after_term)]
        out += markdown.table(("run", "RMSE without the term [°]", "RMSE with the term [°]", "with / noise"), rows)
        out += ["", f"BIC of θ: {disc.bic_with:.1f} with the term, {disc.bic_without:.1f} without it, "
                f"{disc.bic_named:.1f} for the effects found.", ""]
    if disc.stopped:
        out += [f"Stopped early: {disc.stopped}.", ""]
    affine = [t for t, _ in disc.selected if t.affine is not None]
    other = [t for t, _ in disc.selected if t.affine is None]
    out += [f"In `platform_updated.xml` (built on {base}): "
            + (f"the actuator `{ACTUATOR}` (gain 0, affine bias c0 + c1 θ + c2 θ̇ on `column_pivot`) carries "
               + ", ".join(t.expression for t in affine) + " exactly. " if affine else "")
            + (f"MuJoCo has no element for {', '.join(t.expression for t in other)}: the file describes "
               "them in the custom text `platform_sim_discovered` and a comment only, and its replay leaves "
               "them out." if other else "Nothing of the term is left out of the file."), ""]
    return out
