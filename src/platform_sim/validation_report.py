"""The ``validate`` report: figures, the summary table, report.md and metrics.json.

:func:`write` puts a :class:`~platform_sim.validation.Report` into one output folder,
staged so that an interrupted or failed run leaves nothing half-written.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from . import experiments, markdown, plots, validation
from .outputs import staged_dir

FIGURES = {
    "fig2_kinematics.png": "Kinematics: S(θ), α(θ), closed form against MuJoCo (paper Fig. 2)",
    "fig4_fall.png": "Gravity fall from −13°, with added loads (paper Fig. 4)",
    "fig5_push_pull_nofriction.png": "Constant force, friction off; (a) gravity off, (b) on (paper Fig. 5)",
    "fig6_push_pull_friction.png": "Constant force, friction on; (a) gravity off, (b) on (paper Fig. 6)",
    "fig7_one_vs_three_body.png": "One-body against three-body, gravity on, friction off (paper Fig. 7)",
    "approximations.png": "The paper's printed c2 α̇ (eq. 22) and eq. (44) sign against the exact model",
    "energy.png": "Energy drift with damping and force off",
}


def figures(report: validation.Report) -> dict:
    """The report's figures, keyed by file name."""
    by = {c.name: c for c in report.comparisons + report.informational}

    def pick(*names):
        return [by[n] for n in names]

    def push_pull(friction: str):
        return [
            ("(a) gravity off", pick(f"push_nogravity_{friction}", f"pull_nogravity_{friction}")),
            ("(b) gravity on", pick(f"push_gravity_{friction}", f"pull_gravity_{friction}")),
        ]

    e = report.traces["energy"]
    return {
        "fig2_kinematics.png": plots.kinematics_figure(report.kinematics),
        "fig4_fall.png": plots.comparison_figure(
            [("fall from −13°, F = 0", pick("fall", "fall_load_20g", "fall_load_50g"))],
            "Gravity fall: MuJoCo against the analytic three-body model"),
        "fig5_push_pull_nofriction.png": plots.comparison_figure(
            push_pull("nofriction"), "Constant force ±0.2 N, friction off"),
        "fig6_push_pull_friction.png": plots.comparison_figure(
            push_pull("friction"), "Constant force ±0.2 N, viscous friction on"),
        "fig7_one_vs_three_body.png": plots.comparison_figure(
            [("push and pull, gravity on, friction off", pick("one_vs_three_body_push", "one_vs_three_body_pull"))],
            "One-body against three-body approximation"),
        "approximations.png": plots.comparison_figure(
            [("eq. (22): c2 α̇", pick("paper_c2_vs_exact_push", "paper_c2_vs_exact_pull")),
             ("eq. (44) as printed", pick("eq44_sign_push", "eq44_sign_pull"))],
            "The paper's printed equations against the exact model"),
        "energy.png": plots.energy_figure(e["t"], e["analytic"], e["mujoco"]),
    }


def _fmt(x) -> str:
    return "—" if x is None else f"{x:.3g}"


def summary_table(report: validation.Report) -> list[str]:
    """The rows printed to stdout and put in report.md (markdown table)."""
    k = report.kinematics.row()
    rows = [(f"kinematics (α; S: max {k['max_abs_dev_S_m']:.2g} m, tol {k['tolerance_S_m']:g} m)",
             _fmt(k["max_abs_dev_deg"]), _fmt(k["rms_dev_deg"]), f"{k['tolerance_deg']:g}",
             "pass" if k["pass"] else "FAIL")]
    rows += [(c.name, _fmt(c.max_abs_dev_deg), _fmt(c.rms_dev_deg), f"{c.tolerance_deg:g}",
              "pass" if c.passed else "FAIL") for c in report.comparisons]
    rows += [(f"{c.name} (info)", _fmt(c.max_abs_dev_deg), _fmt(c.rms_dev_deg), "—", "info")
             for c in report.informational]
    return markdown.table(("experiment", "max abs dev [°]", "rms dev [°]", "tolerance [°]", "result"), rows)


def mechanism_pictures(report: validation.Report, folder: Path) -> tuple[dict[str, str], str | None]:
    """Renders the mechanism at the start and end of each experiment.

    Returns:
        ({experiment name: PNG file name}, None), or ({}, why) where no GL is available.
    """
    from . import render  # imports MuJoCo's GL stack: only when pictures are made

    exps = {e.name: e for e in experiments.standard_experiments()}
    files = {}
    try:
        for c in report.comparisons:
            exp = exps[c.name]
            name = f"mechanism_{c.name}.png"
            render.snapshot_pair(c.theta_a[0], c.theta_a[-1], folder / name,
                                 effects=experiments.payload_effects(exp.payloads),
                                 params=exp.params(), width=320, height=240, times=(c.t[0], c.t[-1]))
            files[c.name] = name
    except render.RenderUnavailable as exc:
        return {}, str(exc)
    return files, None


def report_markdown(report: validation.Report, pictures: dict[str, str] | None = None,
                    no_pictures: str | None = None) -> str:
    """report.md: the verdict, the summary table, the §4 reference values, energy, figures, pictures.

    Args:
        report: the validation result.
        pictures: {experiment name: PNG file name} of the mechanism pictures.
        no_pictures: why there are none (shown instead), or None.
    """
    m = report.metrics()
    out = ["# platform-sim validate", "",
           f"Overall: **{'PASS' if report.passed else 'FAIL'}** (the simulations and checks took {report.elapsed_s:.1f} s; figures and pictures are extra).", "",
           "Each deviation is MuJoCo (RK4, 0.1 ms, stiff loop closure) minus the analytic three-body model "
           "(exact c2, DOP853 at rtol 1e-12), sample by sample on MuJoCo's step grid. Rows marked info measure "
           "the paper's own approximations against the exact analytic model.", ""]
    out += summary_table(report)
    out += ["", "## Reference values (docs/conventions.md §4)", ""]
    out += markdown.table(("quantity", "expected", "analytic", "error", "tolerance", "result"),
                          [(r["quantity"], f"{r['expected']:.8g}", f"{r['got']:.10g}", f"{r['abs_error']:.2g}",
                            f"{r['tolerance']:g}", "pass" if r["pass"] else "FAIL") for r in m["reference_values"]])
    e = m["energy"]
    out += ["", "## Energy", "", e["description"] + ".", "",
            f"- analytic: relative drift {e['analytic']['relative_drift']:.3g} "
            f"(tolerance {e['analytic']['tolerance']:g}): {'pass' if e['analytic']['pass'] else 'FAIL'}",
            f"- MuJoCo: relative drift {e['mujoco']['relative_drift']:.3g} (reported, not checked)", "",
            "## Figures", ""]
    for name, caption in FIGURES.items():
        out += markdown.image(caption, name)
    out += ["## The mechanism at the start and end of each experiment", ""]
    if no_pictures:
        out += [f"Not rendered: {no_pictures}.", ""]
    for exp_name, png in (pictures or {}).items():
        out += markdown.image(exp_name, png, alt=[f"{exp_name}: start and end"])
    return "\n".join(out)


def verdict(report: validation.Report, out: str | os.PathLike, pictures: dict, why_not: str | None) -> str:
    """The line ``validate`` ends with: the verdict and what it wrote."""
    return (f"{'PASS' if report.passed else 'FAIL'}: wrote {Path(out) / 'metrics.json'}, report.md, "
            f"{len(FIGURES)} figures"
            + (f" and {len(pictures)} mechanism pictures" if pictures else f" (no mechanism pictures: {why_not})"))


def write(report: validation.Report, out: str | os.PathLike) -> tuple[dict[str, str], str | None]:
    """Writes metrics.json, report.md, the figures and the mechanism pictures into ``out``.

    Returns:
        What :func:`mechanism_pictures` returned: ({experiment: PNG name}, None) or ({}, why not).
    """
    with staged_dir(out) as stage:
        for name, fig in figures(report).items():
            fig.savefig(stage / name, dpi=110)
        pictures, why_not = mechanism_pictures(report, stage)
        (stage / "metrics.json").write_text(json.dumps(report.metrics(), indent=2) + "\n")
        (stage / "report.md").write_text(report_markdown(report, pictures, why_not) + "\n")
    return pictures, why_not
