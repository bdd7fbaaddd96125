"""The ``validate --model spatial`` outputs: per-experiment CSVs, metrics.json, report.md,
figures, written into one folder, staged so that an interrupted run leaves nothing
half-written (:func:`platform_sim.outputs.staged_dir`)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from .. import markdown
from ..outputs import staged_dir
from . import plots, reference, runfiles, stops
from .validation import Report

CSV_PERIOD = 1e-3
"""One CSV row per millisecond [s]."""


def csv_notes(report: Report, c) -> list[str]:
    e, mj = c.experiment, c.mujoco
    forces = mj.extra["force"][0]
    return [
        "model: MuJoCo models/platform3d.xml (RK4, timestep "
        f"{report.traces['timestep']:g} s); rows every {CSV_PERIOD * 1e3:g} ms; angles in deg, "
        "R = Rz(yaw) Ry(pitch) Rx(roll)",
        f"start: roll {math.degrees(e.roll):g}, pitch {math.degrees(e.pitch):g}, yaw {math.degrees(e.yaw):g} deg, at rest",
        f"forces: {','.join(repr(float(f)) for f in forces)} (N, legs 0-2, constant)",
        f"gravity: {report.params.planar.g if e.gravity else 0.0:g}",
        f"friction: {'on' if e.friction else 'off'}",
        f"stop: {stops.describe(mj.stop, float(mj.t[-1]))}",
    ]


def _fmt(x) -> str:
    return "—" if x is None else f"{x:.3g}"


def summary_table(report: Report) -> list[str]:
    rows = [(c.experiment.name, _fmt(r["max_abs_dev_deg"]), _fmt(r["rms_dev_deg"]), f"{r['tolerance_deg']:g}",
             f"{r['max_loop_gap_m']:.2g}", r["stop"] or "t_end", "pass" if r["pass"] else "FAIL")
            for c, r in ((c, c.row()) for c in report.comparisons)]
    s, e, k = report.symmetry, report.energy, report.kinematics
    rows.append(("symmetry (120° turn)", _fmt(s["max_deg"]), "—", f"{s['tolerance_deg']:g}", "—", "—",
                 "pass" if s["pass"] else "FAIL"))
    rows.append(("energy drift (analytic; MuJoCo "
                 f"{e['mujoco']['relative_drift']:.2g})", _fmt(e["analytic"]["relative_drift"]), "—",
                 f"{e['analytic']['tolerance']:g}", "—", "—", "pass" if e["analytic"]["pass"] else "FAIL"))
    rows.append((f"kinematics ({k['orientations']} orientations)", _fmt(k["ik_vs_mujoco_closure_max"]), "—",
                 f"{k['ik_tolerance']:g}", "—", "—", "pass" if k["pass"] else "FAIL"))
    return markdown.table(("experiment", "max abs dev [°]", "rms dev [°]", "tolerance", "max loop gap [m]",
                           "stop", "result"), rows)


def figures(report: Report) -> dict:
    out = {}
    for c in report.comparisons:
        n = len(c.analytic.t)
        out[f"fig_{c.experiment.name}.png"] = plots.run_figure(
            c.experiment.name, c.analytic.t, np.degrees(c.mujoco.euler[:n]), np.degrees(c.analytic.euler),
            c.mujoco.S[:n])
    out["conditioning.png"] = plots.conditioning_figure(report.params, quoted=reference.WORST_INV_COND)
    e = report.traces["energy"]
    out["energy.png"] = plots.energy_figure(e["t"], e["analytic"], e["mujoco"][: len(e["t"])])
    return out


def report_markdown(report: Report) -> str:
    m = report.metrics()
    st = m["stability"]
    out = ["# platform-sim validate --model spatial", "",
           f"Overall: **{'PASS' if report.passed else 'FAIL'}** (simulations and checks took {report.elapsed_s:.1f} s).", "",
           f"Each deviation is MuJoCo (RK4 at {m['timestep_s']:g} s, stiff loop closures) minus the analytic model "
           "(minimal coordinates, DOP853 at rtol 1e-12), in roll, pitch and yaw, sample by sample on MuJoCo's step "
           "grid; the max abs dev is the largest of the three. Each run's CSV (the MuJoCo run, one row per ms) is "
           "`<name>.csv`.", ""]
    out += summary_table(report)
    out += ["", "## The figures of docs/conventions.md §10", ""]
    out += markdown.table(("quantity", "quoted", "computed", "error", "tolerance", "result"),
                          [(r["quantity"], f"{r['expected']:g}", f"{r['got']:.6g}", f"{r['abs_error']:.2g}",
                            f"{r['tolerance']:g}", "pass" if r["pass"] else "FAIL") for r in m["reference_values"]])
    out += ["", f"The exact singular pure yaw (det J_S = 0) is {st['exact_yaw_singularity_deg']:.3f}°.", "",
            "## Stability about home under the constant forces F*", "",
            f"Linearized analytic model: the yaw mode has the real eigenvalue {st['yaw_eigenvalue_per_s']:+.4g} 1/s "
            f"({'unstable' if st['yaw_unstable'] else 'stable'}); the tilt modes' largest real part is "
            f"{st['tilt_max_real_part_per_s']:+.4g} 1/s ({'stable' if st['tilt_stable'] else 'unstable'}).", "",
            "## Energy", "", m["energy"]["description"] + ".", "",
            f"- analytic: relative drift {m['energy']['analytic']['relative_drift']:.3g} "
            f"(tolerance {m['energy']['analytic']['tolerance']:g})",
            f"- MuJoCo: relative drift {m['energy']['mujoco']['relative_drift']:.3g} (reported, not checked)", "",
            "## Figures", ""]
    out += markdown.image("Worst conditioning of J_S over the workspace, and against the skew β", "conditioning.png")
    out += markdown.image("Energy drift with damping and force off", "energy.png")
    for c in report.comparisons:
        out += markdown.image(f"{c.experiment.name}: MuJoCo against analytic", f"fig_{c.experiment.name}.png")
    return "\n".join(out)


def write(report: Report, out: str | os.PathLike) -> list[str]:
    """Writes the CSVs, metrics.json, report.md and the figures into ``out``.

    Returns:
        The names of the CSV files written.
    """
    names = []
    with staged_dir(out) as stage:
        for c in report.comparisons:
            name = f"{c.experiment.name}.csv"
            (stage / name).write_text(runfiles.csv_text(c.experiment.name, c.mujoco, csv_notes(report, c), CSV_PERIOD))
            names.append(name)
        for name, fig in figures(report).items():
            fig.savefig(stage / name, dpi=90)
        (stage / "metrics.json").write_text(json.dumps(report.metrics(), indent=2) + "\n")
        (stage / "report.md").write_text(report_markdown(report) + "\n")
    return names


def write_validation(report: Report, out: str | os.PathLike) -> tuple[bool, list[str]]:
    """Writes the report into ``out``; returns (passed, the lines ``validate`` prints)."""
    names = write(report, out)
    verdict = "PASS" if report.passed else "FAIL"
    return report.passed, summary_table(report) + [
        "", f"{verdict}: wrote {Path(out) / 'metrics.json'}, report.md, {len(names)} run CSVs and "
        f"{len(report.comparisons) + 2} figures"]
