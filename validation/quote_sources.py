"""The sources of the quoted figures that the tests can regenerate (see ``quotes.py``).

Each :class:`Source` runs its command (``run``, into a scratch folder) and turns the
command's own output into figures (``collect``). The tests call ``collect`` on the output
of the session fixtures that already run the command (``tests/test_quotes.py``);
``python validation/quotes.py collect NAME`` runs both and writes
``validation/quotes/NAME.json``. The benchmarks (timings) write their own files
(``--save``).
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import io
import json
import math
import os
import re
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable, NamedTuple

os.environ.setdefault("MPLBACKEND", "Agg")

from quotes import ROOT, block, bound, exact, figure, sci, sig, write  # noqa: E402

DEMO = ROOT / "validation" / "data"


def _cli(*argv: str) -> tuple[int, str, str]:
    """``platform-sim ARGV`` in this process: (exit code, stdout, stderr)."""
    from platform_sim.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    if code != 0:
        raise RuntimeError(f"platform-sim {' '.join(map(str, argv))} exited {code}: {err.getvalue().strip()}")
    return code, out.getvalue(), err.getvalue()


def _module(path: Path, name: str):
    """A script or test module of the repository, loaded by path (once)."""
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod  # dataclasses look their module up there
        spec.loader.exec_module(mod)
    return sys.modules[name]


# ---------------------------------------------------------------------------------------
# platform-sim validate (README "Accuracy")


class ValidateRun(NamedTuple):
    """One ``platform-sim validate --out folder``: what it wrote and printed, and the
    ``validation.Report`` it wrote out (for tests that rewrite it without rerunning it)."""

    folder: Path
    metrics: dict
    stdout: str
    stderr: str
    report: Any


def validate_run(tmp: Path) -> ValidateRun:
    from platform_sim import validation

    kept = []
    run = validation.run

    def keep(*args, **kwargs):
        kept.append(run(*args, **kwargs))
        return kept[-1]

    validation.run = keep
    try:
        _, out, err = _cli("validate", "--out", tmp / "validate")
    finally:
        validation.run = run
    return ValidateRun(tmp / "validate", json.loads((tmp / "validate" / "metrics.json").read_text()), out, err, kept[0])


def run_validate(tmp: Path) -> dict:
    return validate_run(tmp).metrics


def _worst(rows: list[dict]) -> dict:
    return max(rows, key=lambda r: r["max_abs_dev_deg"])


def collect_validate(metrics: dict) -> dict[str, dict]:
    """The accuracy table of README from validate's metrics.json."""
    rows = metrics["experiments"]
    (kin,) = [r for r in rows if r["name"] == "kinematics"]
    dynamic = [r for r in rows if r["name"] != "kinematics"]
    worst = _worst(dynamic)
    load = re.fullmatch(r"(\w+)_load_(\d+)g", worst["name"])
    push_pull = _worst([r for r in dynamic if r["name"].startswith(("push", "pull"))])
    (tol,) = {r["tolerance_deg"] for r in dynamic}
    from platform_sim import reference

    labels = {r.label + " [deg]" for r in reference.RUNS}
    runs = [r for r in metrics["reference_values"] if r["quantity"] in labels]
    (run_tol,) = {r["tolerance"] for r in runs}
    energy = metrics["energy"]
    info = metrics["informational"]

    def info_worst(prefix: str) -> dict:
        return _worst([r for r in info if r["name"].startswith(prefix)])

    one = info_worst("one_vs_three_body")
    return {
        "dynamic_count": figure(len(dynamic), str(len(dynamic)), "eq"),
        "dynamic_max": figure(worst["max_abs_dev_deg"], sig(worst["max_abs_dev_deg"], 2), "rel:0.05"),
        "dynamic_worst": figure(worst["name"], f"{load[1]} with {load[2]} g load" if load else worst["name"], "eq"),
        "push_pull_max": figure(push_pull["max_abs_dev_deg"], sig(push_pull["max_abs_dev_deg"], 2), "rel:0.05"),
        "dynamic_tol": figure(tol, sci(tol, 1), "eq"),
        "kinematic_alpha": bound(kin["max_abs_dev_deg"], 1e-12),
        "kinematic_S": bound(kin["max_abs_dev_S_m"], 1e-15),
        "kinematic_tol_deg": figure(kin["tolerance_deg"], sci(kin["tolerance_deg"], 1), "eq"),
        "kinematic_tol_S": figure(kin["tolerance_S_m"], sci(kin["tolerance_S_m"], 1), "eq"),
        "reference_max": figure(max(r["abs_error"] for r in runs), sig(max(r["abs_error"] for r in runs), 2),
                                "rel:0.05"),
        "reference_tol": figure(run_tol, sci(run_tol, 1), "eq"),
        "energy_analytic": bound(energy["analytic"]["relative_drift"], 1e-11),
        "energy_mujoco": figure(energy["mujoco"]["relative_drift"], sig(energy["mujoco"]["relative_drift"], 2),
                                "rel:0.05"),
        "energy_tol": figure(energy["analytic"]["tolerance"], sci(energy["analytic"]["tolerance"], 1), "eq"),
        "one_body_max": figure(one["max_abs_dev_deg"], sig(one["max_abs_dev_deg"], 3), "rel:0.01"),
        "one_body_worst": figure(one["name"], one["name"].rsplit("_", 1)[1], "eq"),
        "paper_c2_max": figure(info_worst("paper_c2")["max_abs_dev_deg"],
                               sig(info_worst("paper_c2")["max_abs_dev_deg"], 2), "rel:0.01"),
        "eq44_max": figure(info_worst("eq44_sign")["max_abs_dev_deg"],
                           sig(info_worst("eq44_sign")["max_abs_dev_deg"], 3), "rel:0.01"),
    }


# ---------------------------------------------------------------------------------------
# platform-sim effects --check (README "Effects", docs/effects.md)


def run_effects_check(tmp: Path) -> tuple[dict, str, str]:
    """(``effects --check --json``, ``effects --check``'s text, the first one's progress on
    stderr): the cross-validation runs once, cached by ``effect_crossval.agreement``."""
    _, as_json, progress = _cli("effects", "--check", "--json")
    return json.loads(as_json), _cli("effects", "--check")[1], progress


def collect_effects_check(output: tuple[dict, str, str]) -> dict[str, dict]:
    checked, printed, _ = output
    s = checked["summary"]
    # The dry friction's worst case apart: the constant and Stribeck laws, and the load friction.
    dry = {c["spec"]: c["dev_deg"] for c in checked["cases"] if c["tolerance_class"] == "dry_friction"}
    load = max(v for k, v in dry.items() if k.startswith("load_friction"))
    rest = max(v for k, v in dry.items() if not k.startswith("load_friction"))
    return {
        "coulomb_stribeck_max": figure(rest, sci(rest, 2), "rel:0.05"),
        "load_friction_max": figure(load, sci(load, 2), "rel:0.05"),
        "smooth_max": figure(s["smooth_max_dev_deg"], sig(s["smooth_max_dev_deg"], 2), "rel:0.05"),
        "dry_friction_max": figure(s["dry_friction_max_dev_deg"], sig(s["dry_friction_max_dev_deg"], 2), "rel:0.05"),
        "end_stop_max": figure(s["end_stop_max_dev_deg"], sci(s["end_stop_max_dev_deg"], 2), "rel:0.05"),
        "min_size": figure(s["min_size_deg"], sig(s["min_size_deg"], 2), "rel:0.05"),
        "max_size": figure(s["max_size_deg"], sig(s["max_size_deg"], 2), "rel:0.05"),
        "last_line": block([printed.strip().splitlines()[-1]], "rel:0.05", fence="```"),
    }


# ---------------------------------------------------------------------------------------
# platform-sim linearize --theta-deg 5 (README "Linearization")

LINEARIZE_AT_DEG = 5.0


def run_linearize(tmp: Path) -> dict:
    return json.loads(_cli("linearize", "--theta-deg", LINEARIZE_AT_DEG, "--json")[1])


def collect_linearize(ss: dict) -> dict[str, dict]:
    return {
        "theta_star": figure(ss["theta_star_deg"], exact(ss["theta_star_deg"]), "eq"),
        "F_star": figure(ss["F_star"], sig(ss["F_star"], 3), "rel:0.01"),
        "wn": figure(ss["wn"], sig(ss["wn"], 4), "rel:0.01"),
        "wn_hz": figure(ss["wn"] / (2 * math.pi), sig(ss["wn"] / (2 * math.pi), 3), "rel:0.01"),
        "zeta": figure(ss["zeta"], sig(ss["zeta"], 3), "rel:0.01"),
        "stable": figure(ss["stable"], "stable" if ss["stable"] else "unstable", "eq"),
    }


# ---------------------------------------------------------------------------------------
# python analytic/derive.py (analytic/DERIVATION.md)

DERIVE_SECTIONS = {1: "kinematics", 2: "kinetic_energy", 3: "oe_sign", 4: "rayleigh", 5: "eq23", 6: "one_body",
                   8: "holding_force"}
"""The sections of the script's output DERIVATION.md quotes whole, by number."""
AGREEMENT_SECTION = 7
"""The section comparing the derivation with the package: round-off, quoted as a bound."""


def run_derive(tmp: Path) -> str:
    return _module(ROOT / "analytic" / "derive.py", "platform_sim_derive").report()


def collect_derive(report: str) -> dict[str, dict]:
    sections = {int(m[1]): m[2].strip("\n").splitlines()
                for m in re.finditer(r"^== (\d+)\. [^\n]*==\n(.*?)(?=^== |\Z)", report, flags=re.M | re.S)}
    out = {key: block(sections[n], "rel:1e-6") for n, key in DERIVE_SECTIONS.items()}
    worst = max(float(x) for line in sections[AGREEMENT_SECTION] for x in re.findall(r" (\d\.\d+e[-+]\d+)", line))
    out["agreement"] = bound(worst, 1e-13)
    return out


# ---------------------------------------------------------------------------------------
# platform-sim diagnose validation/data (README and docs/diagnose.md walk-through)

ROUND_TIME = r"\(\d+\.\d s\)"
"""A round's wall time in diagnose's printed lines: not compared."""
REPORT_ROWS = {
    "disagreement_rows": ("## Where the model and the data disagree", 0, ("fall", "push")),
    "ranking_rows": ("### Round 1", 1, ("coulomb_friction@column_pivot", "stribeck_friction@column_pivot",
                                        "coulomb_friction@shaft_pin", "load_friction@column_pivot",
                                        "viscous_friction@column_pivot")),
    "after_rows": ("## RMSE before and after", 0, ("fall", "push")),
}
"""The report.md rows docs/diagnose.md shows: (section heading, column, values in it)."""


def run_diagnose_demo(tmp: Path) -> Path:
    """The demo diagnosed into ``tmp/diagnose/out`` (``tests/conftest.py::demo_out``): the
    output folder, with what the command printed beside it (printed.txt)."""
    from platform_sim.cli import main

    out = tmp / "diagnose" / "out"
    out.parent.mkdir(exist_ok=True)
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
        # With its default options: no time limit, the same diagnosis at any load.
        code = main(["diagnose", str(DEMO), "--out", str(out), "--no-render"])
    if code != 0:
        raise RuntimeError(f"diagnose exited {code}: {printed.getvalue()}")
    (out.parent / "printed.txt").write_text(printed.getvalue())
    return out


def _report_rows(report: str, heading: str, column: int, values: tuple[str, ...]) -> list[str]:
    body = report[report.index(heading):]
    body = body[:body.index("\n#", len(heading))] if "\n#" in body[len(heading):] else body
    rows = {}
    for line in body.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")] if line.startswith("|") else []
        if len(cells) > column and cells[column] in values:
            rows[cells[column]] = line
    return [rows[v] for v in values]


def collect_diagnose_demo(out: Path) -> dict[str, dict]:
    printed = [ln for ln in (out.parent / "printed.txt").read_text().splitlines()
               if ln.strip() and not ln.startswith("wrote ")]
    report = (out / "report.md").read_text()
    j = json.loads((out / "diagnosis.json").read_text())
    (effect,) = j["effects"]
    level, err = effect["params"]["level"], effect["stderr"]["level"]
    ratios = [e["before"]["rmse_over_noise"] for e in j["experiments"]]
    (first, *_) = j["rounds"]
    (leader, second) = sorted(first["ranking"], key=lambda r: r["delta_bic"])[:2]
    figures = {
        "printed": block(printed, "rel:0.01", ignore=ROUND_TIME),
        "printed_short": block([ln for ln in printed if not ln.startswith(" ")], "rel:0.01", ignore=ROUND_TIME),
        "noise_ratio_range": figure([min(ratios), max(ratios)], f"{min(ratios):.0f}–{max(ratios):.0f}", "rel:0.05"),
        "level": figure(level, f"{level / 1e-4:.3f}e-4", "rel:0.001"),
        "level_stderr": figure(err, f"{err / 1e-4:.4f}e-4", "rel:0.05"),
        "second_behind": figure(second["delta_bic"] - leader["delta_bic"],
                                f"{second['delta_bic'] - leader['delta_bic']:.1f}", "rel:0.05"),
    }
    for key, (heading, column, values) in REPORT_ROWS.items():
        figures[key] = block(_report_rows(report, heading, column, values), "rel:0.01")
    return figures


# ---------------------------------------------------------------------------------------
# platform-sim stabilize (docs/stabilize.md §3-4, README "The stabilization bench")

PITCH = "pitch_sine:amp_deg=1,freq_hz=2"
STABILIZE_T_END = 8.0
"""Length of the goal runs [s]: doubling it moves each steady figure by < 2 %
(tests/test_stabilize_goals.py)."""
STABILIZE_RUNS = {
    "pitch": dict(disturbances=(PITCH,), controller="lqr"),
    "pitch_pid": dict(disturbances=(PITCH,), controller="pid"),
    "hold": dict(disturbances=("gait",), controller="hold"),
    "lqr": dict(disturbances=("gait",), controller="lqr"),
    "lqr5k": dict(disturbances=("gait",), controller="lqr", control_rate=5000.0),
    "lqr0": dict(disturbances=("gait",), controller="lqr", gains={"r_delta": 0.0}),
    "pitch_acc": dict(disturbances=(PITCH,), controller="lqr", accelerometer=True),
    "pitch_follow": dict(disturbances=(PITCH,), controller="lqr", follow=True),
}
"""The goal runs: name → ``stabilize.bench.Settings`` keywords (default sensors, 1 kHz
unless given)."""


def run_stabilize(tmp: Path, t_end: float = STABILIZE_T_END) -> dict[str, dict]:
    """The goal runs' metrics.json, each as ``platform-sim stabilize`` writes it (its
    library call, without the figures)."""
    from platform_sim.stabilize import bench

    return {name: bench.metrics_json(bench.run(bench.Settings(t_end=t_end, **kw)))
            for name, kw in STABILIZE_RUNS.items()}


def collect_stabilize(runs: dict[str, dict]) -> dict[str, dict]:
    from platform_sim.stabilize import rejection, sensors

    st = {k: m["steady"] for k, m in runs.items()}
    p = runs["pitch"]

    def f(value: float, text: str, check: str = "rel:0.02") -> dict:
        return figure(value, text, check)

    hold, lqr = st["hold"]["blur_px_p95_any_phase"], st["lqr"]["blur_px_p95_any_phase"]
    out = {
        "pitch_attenuation": f(st["pitch"]["attenuation_rate"], f"{st['pitch']['attenuation_rate']:.4f}"),
        "pitch_force_peak_n": f(p["force_peak_n"], f"{p['force_peak_n']:.2f} N", "rel:0.01"),
        "pitch_saturated_percent": f(100 * p["saturated_fraction"], f"{100 * p['saturated_fraction']:g} %", "eq"),
        "pitch_jitter_deg": f(st["pitch"]["platform_angle_jitter_rms_deg"],
                              f"{st['pitch']['platform_angle_jitter_rms_deg']:.4f}°", "rel:0.05"),
        "pitch_pid_jitter_deg": f(st["pitch_pid"]["platform_angle_jitter_rms_deg"],
                                  f"{st['pitch_pid']['platform_angle_jitter_rms_deg']:.4f}°", "rel:0.05"),
        "pitch_angle_rms_deg": f(st["pitch"]["platform_angle_rms_deg"], f"{st['pitch']['platform_angle_rms_deg']:.3f}°",
                                 "rel:0.05"),
        "hold_blur_px": f(hold, f"{hold:.1f} px"),
        "lqr_blur_px": f(lqr, f"{lqr:.2f} px"),
        "lqr_frames_blur_px": f(st["lqr"]["blur_px_p95"], f"{st['lqr']['blur_px_p95']:.2f} px"),
        "hold_over_lqr": f(hold / lqr, f"{hold / lqr:.1f}×"),
        "lqr_saturated_percent": f(100 * runs["lqr"]["saturated_fraction"],
                                   f"{100 * runs['lqr']['saturated_fraction']:.1f} %", "abs:0.05"),
        "lqr5k_blur_px": f(st["lqr5k"]["blur_px_p95_any_phase"], f"{st['lqr5k']['blur_px_p95_any_phase']:.2f} px"),
        "lqr0_blur_px": f(st["lqr0"]["blur_px_p95_any_phase"], f"{st['lqr0']['blur_px_p95_any_phase']:.2f} px"),
        "pitch_acc_jitter_deg": f(st["pitch_acc"]["platform_angle_jitter_rms_deg"],
                                  f"{st['pitch_acc']['platform_angle_jitter_rms_deg']:.4f}°", "rel:0.05"),
        "pitch_follow_attenuation": f(st["pitch_follow"]["attenuation_rate"],
                                      f"{st['pitch_follow']['attenuation_rate']:.4f}", "rel:0.05"),
    }
    # The designs' margins at θ_ref = 0 (default sensors), and the LQR without its change weight.
    for name, run in (("lqr", p), ("pid", runs["pitch_pid"]), ("lqr0", runs["lqr0"])):
        m = run["design"]["margins"]
        for key, value, text in (("gain_margin_db", m["gain_margin_db"], f"{m['gain_margin_db']:.1f} dB"),
                                 ("phase_margin_deg", m["phase_margin_deg"], f"{m['phase_margin_deg']:.0f}°"),
                                 ("delay_margin_ms", 1e3 * m["delay_margin_s"], f"{1e3 * m['delay_margin_s']:.2f} ms"),
                                 ("s_max", m["s_max"], f"{m['s_max']:.2f}"),
                                 ("crossover_hz", m["crossover_hz"], f"{m['crossover_hz']:.0f} Hz"),
                                 ("phase_crossover_hz", m["phase_crossover_hz"], f"{m['phase_crossover_hz']:.0f} Hz")):
            out[f"{name}_{key}"] = f(value, text, "rel:0.001")
        out[f"{name}_extra_periods"] = f(m["extra_periods_tolerated"], str(m["extra_periods_tolerated"]), "eq")
        if name != "pid":
            pole = -run["controller"]["K"][3]  # the law's own pole: minus its gain on its last command
            out[f"{name}_law_pole"] = f(pole, sig(pole, 2), "rel:0.001")
            out[f"{name}_nyquist_gain"] = f(m["nyquist_gain"], sig(m["nyquist_gain"], 2), "rel:0.001")
    for rate, label in ((1000.0, "1k"), (2000.0, "2k"), (5000.0, "5k")):
        v = rejection.impact_blur_floor(rate)
        out[f"floor_{label}_px"] = f(v, f"{v:.2f} px", "rel:0.001")
    gyro, acc = sensors.Gyro(), sensors.Accelerometer()
    bias = gyro.bias / sensors.DPS  # [°/s]
    out["gyro_bias_dps"] = f(bias, f"{bias:g} °/s", "rel:1e-9")
    tilt = math.degrees(math.atan(acc.bias_x / sensors.G0))
    out["accel_bias_tilt_deg"] = f(tilt, f"{tilt:.3f}°", "rel:1e-6")
    tau_acc, tau_follow = 1 / (2 * math.pi * acc.corner_hz), 1 / (2 * math.pi * sensors.FOLLOW_CORNER_HZ)
    out["accel_drift_bound_deg"] = f(bias * tau_acc + tilt, f"{bias * tau_acc + tilt:.3f}°", "rel:1e-6")
    out["follow_drift_bound_deg"] = f(bias * tau_follow, f"{bias * tau_follow:.3f}°", "rel:1e-6")
    leak = 100 * sensors.FOLLOW_CORNER_HZ / 2.0
    out["follow_leak_percent_2hz"] = f(leak, f"{leak:.1f} %", "rel:1e-6")
    return out


CHAIN_RUNS = {"compensated": [], "plain": ["--no-friction-compensation"], "nominal": None}
"""The chain's stabilize runs on the demo's diagnosis: on its platform_updated.xml with and
without the friction compensation, and on the nominal model (None: no --model)."""


def run_stabilize_chain(tmp: Path, diagnosis: Path | None = None) -> Path:
    """Issue 19's chain: ``diagnose validation/data`` (or its output ``diagnosis``), then
    ``stabilize --model platform_updated.xml --effect <the friction found>`` under the 1°
    2 Hz pitch, into ``tmp/chain/<name>`` for each of :data:`CHAIN_RUNS`; returns
    ``tmp/chain``."""
    diagnosis = diagnosis or run_diagnose_demo(tmp)
    (found,) = json.loads((diagnosis / "diagnosis.json").read_text())["effects"]
    for name, extra in CHAIN_RUNS.items():
        model = [] if extra is None else ["--model", diagnosis / "platform_updated.xml", *extra]
        _cli("stabilize", "--disturbance", PITCH, "--controller", "lqr", "--t-end", STABILIZE_T_END, "--quiet",
             "--effect", found["spec"], *model, "--out", tmp / "chain" / name)
    return tmp / "chain"


def collect_stabilize_chain(chain: Path) -> dict[str, dict]:
    runs = {name: json.loads((chain / name / "metrics.json").read_text()) for name in ("compensated", "plain")}
    (left,) = runs["compensated"]["design"]["left_out"]
    out = {"chain_level_mnm": figure(1e3 * left["level"], f"{1e3 * left['level']:.3f} mN m", "rel:0.01"),
           "chain_force_n": figure(left["force"], f"{left['force']:.4f} N", "rel:0.01")}
    for name, m in runs.items():
        s = m["steady"]
        out[f"chain_{name}_jitter_deg"] = figure(s["platform_angle_jitter_rms_deg"],
                                                 f"{s['platform_angle_jitter_rms_deg']:.4f}°", "rel:0.05")
        out[f"chain_{name}_attenuation"] = figure(s["attenuation_rate"], f"{s['attenuation_rate']:.4f}", "rel:0.02")
    return out


STEP_RUNS = {"pitch": (PITCH,), "gait": ("gait",)}
STEP_KEYS = ("attenuation_rate", "platform_angle_jitter_rms_deg", "blur_px_p95_any_phase", "force_rms_n")
STEP_T_END = 2.0
FINE_STEP = 1e-4
"""The mechanism's own step (models/platform.xml), the reference of the bench's coarser one."""
STEP_BOUNDS = {"pitch_phi_max_dev_deg": 2e-5, "gait_phi_max_dev_deg": 1e-3, "pitch_figure_max_dev_percent": 0.2,
               "gait_figure_max_dev_percent": 0.4}
"""The bounds docs/stabilize.md §3 quotes for what the bench's physics step costs."""


def run_stabilize_step(tmp: Path) -> dict[str, float]:
    """What the bench's physics step (1 ms at 1 kHz) costs against the 0.1 ms step, LQR,
    default sensors, 2 s: the largest difference of the camera angle [°], and of the
    steady figures of STEP_KEYS [%]."""
    import numpy as np

    from platform_sim.stabilize import bench, loop

    out = {}
    for name, dist in STEP_RUNS.items():
        coarse, fine = (bench.run(bench.Settings(disturbances=dist, controller="lqr", t_end=STEP_T_END, physics_step=step))
                        for step in (loop.physics_step(1000.0), FINE_STEP))
        out[f"{name}_phi_max_dev_deg"] = float(np.degrees(np.abs(coarse.run.phi - fine.run.phi).max()))
        out[f"{name}_figure_max_dev_percent"] = 100 * max(
            abs(coarse.metrics["steady"][k] / fine.metrics["steady"][k] - 1) for k in STEP_KEYS)
    return out


def collect_stabilize_step(dev: dict[str, float]) -> dict[str, dict]:
    unit = {"deg": "°", "percent": " %"}
    return {k: figure(v, f"≤ {exact(STEP_BOUNDS[k]) if 'percent' in k else sci(STEP_BOUNDS[k], 1)}{unit[k.rsplit('_', 1)[1]]}",
                      f"le:{STEP_BOUNDS[k]:g}") for k, v in dev.items()}


# ---------------------------------------------------------------------------------------
# constants of the code and the demo data set quoted as numbers

DIAGNOSE_HOMES = ("platform_sim.data", *(f"platform_sim.diagnose.{m}" for m in (
    "runs", "noise", "timestep", "selection", "screening", "rollouts", "residuals", "fit", "updated_model", "budget",
    "outliers", "start", "design")), "platform_sim.stepping")
"""Where the constants docs/diagnose.md quotes as `NAME` = value live."""
DIAGNOSE_CONSTANTS = (
    "MIN_SAMPLES", "MAX_FILE_BYTES", "MAX_SAMPLES", "NOISE_FLOOR", "REPLAY_TOL",
    "QUANTUM_SHARE", "CLIP", "EVEN_RTOL", "MARGIN", "EXPLAINED_RATIO", "WHITE_LAGS", "WHITE_ALPHA", "MAX_DESIGNED",
    "THRESHOLD", "SIDE", "MAX_SHARE", "Z_MOVING", "FTOL", "NULL_EIGENVALUE", "FIT_DT_MAX", "DT_BIC_BUDGET",
    "STAGE_A_ITERS", "SHORT_HORIZON", "POLISH_ITERS", "MAX_RUNS", "MAX_SIMULATED_S", "MAX_NAME",
    "LINEAR_STEP", "TRUST", "FIT_SHARE", "HALF_STEP_FACTOR", "SHORT_SHARE", "STRETCH", "CUT", "CHUNK_WORK")
PERCENT = ("MAX_SHARE",)
"""Shares docs/diagnose.md writes in per cent."""
NUMBER_WORDS = {11: "eleven"}
REFERENCE_KEYS = {"S(0)": "S0", "alpha(0)": "alpha0", "dalpha/dtheta(0)": "dalpha0", "dS/dtheta(0)": "dS0",
                  "M(-13 deg)": "M_minus13", "M(0)": "M_0", "M(+13 deg)": "M_plus13"}
"""Keys of the reference values of docs/conventions.md §4 (``reference.STATIC``)."""


def run_constants(tmp: Path) -> None:
    return None


def collect_constants(_: None = None) -> dict[str, dict]:
    from platform_sim import effect_crossval, experiments, reference, validation
    from platform_sim import diagnose as dg

    def const(value: Any) -> dict:
        return figure(value, exact(value), "eq")

    homes = [importlib.import_module(m) for m in DIAGNOSE_HOMES]
    out = {}
    for name in DIAGNOSE_CONSTANTS:
        (value, *_) = [getattr(h, name) for h in homes if hasattr(h, name)]
        out[name] = figure(value, exact(round(100 * value, 9)), "eq") if name in PERCENT else const(value)
    n = len(experiments.standard_experiments())
    out["standard_experiments"] = figure(n, NUMBER_WORDS.get(n, str(n)), "eq")
    out["candidates"] = const(len(dg.catalogue()))
    out["theta_limit_deg"] = const(round(math.degrees(reference.THETA_LIMIT), 9))
    out["theta_stop_deg"] = const(round(math.degrees(reference.THETA_STOP), 9))
    out["push_force"] = const(reference.PUSH_FORCE)
    out["energy_t_end"] = const(validation.ENERGY_T_END)
    out["smooth_tol"] = figure(effect_crossval.SMOOTH_TOL_DEG, sci(effect_crossval.SMOOTH_TOL_DEG, 1), "eq")
    out["nonsmooth_tol"] = figure(effect_crossval.NONSMOOTH_TOL_DEG, sci(effect_crossval.NONSMOOTH_TOL_DEG, 1), "eq")
    units = {"mm": " mm", "deg": "°", "-": "", "mm/rad": " mm/rad", "kg m^2": " kg m²"}
    for label, v in reference.STATIC.items():
        text = sci(v.value, 7) if abs(v.value) < 1e-3 else f"{v.value:.6f}".replace("-", "−")
        out["ref_" + REFERENCE_KEYS[label]] = figure(v.value, text + units[v.unit], "eq")
    for run in reference.RUNS:
        out[f"ref_{run.experiment}_{round(run.t * 1e3)}ms"] = figure(run.theta_deg, f"{run.theta_deg:.6f}°".replace("-", "−"),
                                                                    "eq")
    # The tolerances tests/test_linearize.py applies, as README states them.
    lin = _module(ROOT / "tests" / "test_linearize.py", "platform_sim_test_linearize")
    out["linearize_fd_rtol"] = figure(lin.FD_RTOL, sci(lin.FD_RTOL, 1), "eq")
    out["linearize_delta_deg"] = const(round(math.degrees(lin.DELTA), 12))
    out["linearize_t_resp_ms"] = const(round(lin.T_RESP * 1e3, 9))
    out["linearize_resp_tol"] = figure(lin.RESP_TOL, sci(lin.RESP_TOL, 1), "eq")
    # The demo data set's sensor (validation/data/manifest.json).
    sensor = json.loads((DEMO / "manifest.json").read_text())["sensor"]
    out["demo_rate_khz"] = const(sensor["rate_hz"] / 1e3)
    out["demo_noise_deg"] = const(sensor["noise_deg"])
    out["demo_quantum_deg"] = const(sensor["quantum_deg"])
    return out


# ---------------------------------------------------------------------------------------
# platform-sim validate --model spatial (README "The spatial platform", docs/spatial.md)


def run_validate_spatial(tmp: Path) -> tuple[Path, dict, str]:
    """(output folder, metrics.json, what the command printed)."""
    out = tmp / "validate_spatial"
    _, printed, _ = _cli("validate", "--model", "spatial", "--out", out)
    return out, json.loads((out / "metrics.json").read_text()), printed


def collect_validate_spatial(output: tuple[Path, dict, str]) -> dict[str, dict]:
    from platform_sim.spatial import mjcf

    m = output[1]
    exps = {e["name"]: e for e in m["experiments"]}
    dev = max(e["max_abs_dev_deg"] for e in exps.values())
    gap = max(e["max_loop_gap_m"] for e in exps.values())
    f = {
        # Partly the solver's round-off (a few per cent of it moves with the step's warm
        # start): a bound.
        "max_abs_dev_deg": dict(bound(dev, 2e-7), text="≤ 2e-7°"),
        "max_loop_gap_m": figure(gap, f"{sig(gap, 2)} m", "rel:0.05"),
        "timestep_ms": figure(m["timestep_s"] * 1e3, f"{m['timestep_s'] * 1e3:g} ms", "eq"),
        "solref_steps": figure(mjcf.SOLREF_STEPS, exact(mjcf.SOLREF_STEPS), "eq"),
        "loop_regularization": figure(mjcf.LOOP_REGULARIZATION, sci(mjcf.LOOP_REGULARIZATION, 1), "eq"),
        "symmetry_deg": dict(bound(m["symmetry"]["max_deg"], 1e-11), text="≤ 1e-11°"),
        "energy_drift_analytic": bound(m["energy"]["analytic"]["relative_drift"], 1e-11),
        "energy_drift_mujoco": bound(m["energy"]["mujoco"]["relative_drift"], 2e-8),
        "ik_vs_mujoco": bound(m["kinematics"]["ik_vs_mujoco_closure_max"], 1e-14),
        "kinematics_orientations": figure(m["kinematics"]["orientations"], str(m["kinematics"]["orientations"]), "eq"),
    }
    for name in ("push_leg0", "push_all", "fall_home", "yaw10_hold"):
        t = exps[name]["t_end_s"]
        f[f"{name}_t_end_s"] = figure(t, f"{t:.3f} s", "abs:5e-4")
    refs = {r["quantity"]: r["got"] for r in m["reference_values"]}
    f["cond_home"] = figure(refs["cond(J_S) at home"], f"{refs['cond(J_S) at home']:.3f}", "abs:5e-4")
    for q, got in refs.items():
        if q.startswith("worst 1/cond"):
            beta = q.rsplit("beta = ", 1)[1].split()[0]
            f[f"worst_inv_cond_beta{beta}"] = figure(got, f"{got:.3f}", "abs:5e-4")
    g = refs["gravity's yaw moment at home [N m]"]
    f["gravity_yaw_moment_Nm"] = figure(g, f"{sci(g, 5)} N m", "rel:1e-4")
    fs = refs["F*, equal forces holding home [N]"]
    f["F_star_N"] = figure(fs, f"{fs:.6f} N", "abs:5e-7")
    st = m["stability"]
    f["yaw_singularity_deg"] = figure(st["exact_yaw_singularity_deg"], f"{st['exact_yaw_singularity_deg']:.2f}°",
                                      "abs:0.005")
    f["yaw_eigenvalue_per_s"] = figure(st["yaw_eigenvalue_per_s"], f"+{st['yaw_eigenvalue_per_s']:.2f} 1/s", "abs:0.005")
    tilt = max((z for z in st["eigenvalues"] if z[1] > 0), key=lambda z: z[0])
    f["tilt_eigenvalue_per_s"] = figure(tilt, f"{sig(tilt[0], 3)} ± {tilt[1]:.2f}j 1/s", "abs:5e-4")
    return f


# ---------------------------------------------------------------------------------------
# python -m platform_sim.crosscheck: Pinocchio, a third implementation (docs/spatial.md)


def run_crosscheck(tmp: Path) -> dict:
    """{mechanism: ``crosscheck.compare`` result} at 2000 closed states each."""
    from platform_sim import crosscheck

    return {m: crosscheck.compare(m, n=crosscheck.N_STATES) for m in ("planar", "spatial")}


def collect_crosscheck(results: dict) -> dict[str, dict]:
    """Round-off-level agreements as bounds, MuJoCo's softness as a value."""
    (n,) = {r.n for r in results.values()}
    out = {"states": figure(n, str(n), "eq")}
    for name, r in results.items():
        out[f"{name}_max_rel"] = bound(r.max_rel, 1e-11)
        out[f"{name}_analytic_max_rel"] = bound(r.analytic_max_rel, 1e-13)
        out[f"{name}_soft_max_rel"] = figure(r.soft_max_rel, sci(r.soft_max_rel, 2), "rel:0.05")
    return out


# ---------------------------------------------------------------------------------------


class Source(NamedTuple):
    """A command whose figures the Markdown quotes: how to run it, and how to read them."""

    run: Callable[[Path], Any]
    collect: Callable[[Any], dict[str, dict]]
    timed: bool = False
    """Some texts carry the times the command printed: the file says where and when."""


# ---------------------------------------------------------------------------------------
# validation/load_friction.py --dry (docs/diagnose.md "Load against constant friction")


def load_friction_cases():
    """validation/load_friction.py, loaded once."""
    return _module(ROOT / "validation" / "load_friction.py", "platform_sim_load_friction_cases")


def run_load_friction(tmp: Path) -> dict:
    """Both cases on the two frictions at every joint (``tests/conftest.py::load_friction_runs``)."""
    return load_friction_cases().run_all(full=False)


def collect_load_friction(runs: dict) -> dict[str, dict]:
    lf = load_friction_cases()
    return {k: v for name, (true, d, work) in runs.items() for k, v in lf.quotes(name, lf.outcome(true, d), work).items()}


SOURCES: dict[str, Source] = {
    "validate": Source(run_validate, collect_validate),
    "effects_check": Source(run_effects_check, collect_effects_check),
    "linearize": Source(run_linearize, collect_linearize),
    "derive": Source(run_derive, collect_derive),
    "diagnose_demo": Source(run_diagnose_demo, collect_diagnose_demo, timed=True),
    "stabilize": Source(run_stabilize, collect_stabilize),
    "stabilize_chain": Source(run_stabilize_chain, collect_stabilize_chain),
    "stabilize_step": Source(run_stabilize_step, collect_stabilize_step),
    "constants": Source(run_constants, collect_constants),
    "validate_spatial": Source(run_validate_spatial, collect_validate_spatial),
    "crosscheck": Source(run_crosscheck, collect_crosscheck),
    "load_friction": Source(run_load_friction, collect_load_friction, timed=True),
}


def collect(name: str) -> Path:
    """Runs source ``name`` and writes its JSON file."""
    src = SOURCES[name]
    with tempfile.TemporaryDirectory() as tmp:
        figures = src.collect(src.run(Path(tmp)))
    return write(name, f"python validation/quotes.py collect {name}", figures, timed=src.timed)
