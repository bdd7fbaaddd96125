"""The goal figures that README and docs/stabilize.md quote, from the runs that make them.

``python -m platform_sim.stabilize.goals --save`` runs the goal runs (the defaults of
``platform-sim stabilize``, runs of :data:`T_END` s: doubling them moves each figure by
less than 2 %, ``tests/test_stabilize_docs.py``) and writes their figures to
``validation/quotes/stabilize.json`` in the quotes convention (TEAM.md); with
``--diagnosis-dir DIR`` (a ``platform-sim diagnose validation/data`` output) it adds the
figures of the chain diagnose → ``stabilize --model`` (issue 19, item 1).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from . import bench, rejection, sensors

T_END = 8.0
"""Length of the goal runs [s]."""
PITCH = ("pitch_sine:amp_deg=1,freq_hz=2",)
RUNS = {
    "pitch": dict(disturbances=PITCH, controller="lqr"),
    "pitch_pid": dict(disturbances=PITCH, controller="pid"),
    "hold": dict(disturbances=("gait",), controller="hold"),
    "lqr": dict(disturbances=("gait",), controller="lqr"),
    "lqr5k": dict(disturbances=("gait",), controller="lqr", control_rate=5000.0),
    "lqr0": dict(disturbances=("gait",), controller="lqr", gains={"r_delta": 0.0}),
    "pitch_acc": dict(disturbances=PITCH, controller="lqr", accelerometer=True),
    "pitch_follow": dict(disturbances=PITCH, controller="lqr", follow=True),
}
"""The goal runs: name → bench.Settings keywords (default sensors, 1 kHz unless given)."""
QUOTES = Path(__file__).resolve().parents[3] / "validation" / "quotes" / "stabilize.json"
SOURCE = ("platform-sim diagnose validation/data --out diag --no-render --time-budget 600 && "
          "python -m platform_sim.stabilize.goals --diagnosis-dir diag --save")


def run_goals(t_end: float = T_END) -> dict:
    """name → bench.Result of each goal run."""
    return {name: bench.run(bench.Settings(t_end=t_end, **kw)) for name, kw in RUNS.items()}


def chain_runs(diagnosis_dir: str | Path, t_end: float = T_END) -> dict:
    """The chain: the demo's found effect in the plant, designed on its model with and
    without the friction compensation; name → bench.Result."""
    d = Path(diagnosis_dir)
    (found,) = json.loads((d / "diagnosis.json").read_text())["effects"]
    common = dict(disturbances=PITCH, controller="lqr", t_end=t_end, effects=(found["spec"],),
                  model=str(d / "platform_updated.xml"))
    return {"compensated": bench.run(bench.Settings(**common)),
            "plain": bench.run(bench.Settings(**common, friction_compensation=False))}


def _q(value, text: str, check: str) -> dict:
    return {"value": value, "text": text, "check": check}


def figures(goals: dict) -> dict:
    """The quoted figures of the goal runs (key → value, text, check)."""
    st = {k: r.metrics["steady"] for k, r in goals.items()}
    p, pid = goals["pitch"], goals["pitch_pid"]
    out = {
        "pitch_attenuation": _q(st["pitch"]["attenuation_rate"], f"{st['pitch']['attenuation_rate']:.4f}", "rel:0.02"),
        "pitch_force_peak_n": _q(p.metrics["force_peak_n"], f"{p.metrics['force_peak_n']:.2f} N", "rel:0.01"),
        "pitch_saturated_percent": _q(100 * p.metrics["saturated_fraction"],
                                      f"{100 * p.metrics['saturated_fraction']:g} %", "eq"),
        "pitch_jitter_deg": _q(st["pitch"]["platform_angle_jitter_rms_deg"],
                               f"{st['pitch']['platform_angle_jitter_rms_deg']:.4f}°", "rel:0.05"),
        "pitch_pid_jitter_deg": _q(st["pitch_pid"]["platform_angle_jitter_rms_deg"],
                                   f"{st['pitch_pid']['platform_angle_jitter_rms_deg']:.4f}°", "rel:0.05"),
        "pitch_angle_rms_deg": _q(st["pitch"]["platform_angle_rms_deg"], f"{st['pitch']['platform_angle_rms_deg']:.3f}°",
                                  "rel:0.05"),
        "hold_blur_px": _q(st["hold"]["blur_px_p95_any_phase"], f"{st['hold']['blur_px_p95_any_phase']:.1f} px", "rel:0.02"),
        "lqr_blur_px": _q(st["lqr"]["blur_px_p95_any_phase"], f"{st['lqr']['blur_px_p95_any_phase']:.2f} px", "rel:0.02"),
        "lqr_frames_blur_px": _q(st["lqr"]["blur_px_p95"], f"{st['lqr']['blur_px_p95']:.2f} px", "rel:0.02"),
        "hold_over_lqr": _q(st["hold"]["blur_px_p95_any_phase"] / st["lqr"]["blur_px_p95_any_phase"],
                            f"{st['hold']['blur_px_p95_any_phase'] / st['lqr']['blur_px_p95_any_phase']:.1f}×", "rel:0.02"),
        "lqr_saturated_percent": _q(100 * goals["lqr"].metrics["saturated_fraction"],
                                    f"{100 * goals['lqr'].metrics['saturated_fraction']:.1f} %", "rel:0.05"),
        "lqr5k_blur_px": _q(st["lqr5k"]["blur_px_p95_any_phase"], f"{st['lqr5k']['blur_px_p95_any_phase']:.2f} px",
                            "rel:0.02"),
    }
    lqr0 = goals["lqr0"]
    out["lqr0_blur_px"] = _q(st["lqr0"]["blur_px_p95_any_phase"], f"{st['lqr0']['blur_px_p95_any_phase']:.2f} px",
                             "rel:0.02")
    for name, res in (("lqr", p), ("lqr0", lqr0)):
        k_prev = float(res.controller.gains["K"][3])
        out[f"{name}_law_pole"] = _q(-k_prev, f"{-k_prev:.2f}", "rel:0.001")
        nyq = abs(res.design.loop.gain_at(res.controller.rate / 2))
        out[f"{name}_nyquist_gain"] = _q(nyq, f"{nyq:.2g}", "rel:0.001")
    for name, res in (("lqr", p), ("pid", pid), ("lqr0", lqr0)):
        m = res.design.margins
        for key, value, fmt in (("gain_margin_db", m.gain_margin_db, "{:.1f} dB"),
                                ("phase_margin_deg", m.phase_margin_deg, "{:.0f}°"),
                                ("delay_margin_ms", 1e3 * m.delay_margin_s, "{:.2f} ms"),
                                ("s_max", m.s_max, "{:.2f}"), ("crossover_hz", m.crossover_hz, "{:.0f} Hz"),
                                ("phase_crossover_hz", m.phase_crossover_hz, "{:.0f} Hz")):
            out[f"{name}_{key}"] = _q(value, fmt.format(value), "rel:0.001")
        out[f"{name}_extra_periods"] = _q(m.extra_periods_tolerated, f"{m.extra_periods_tolerated}", "eq")
    for rate, label in ((1000.0, "1k"), (2000.0, "2k"), (5000.0, "5k")):
        v = rejection.impact_blur_floor(rate)
        out[f"floor_{label}_px"] = _q(v, f"{v:.2f} px", "rel:0.001")
    gyro, acc = sensors.Gyro(), sensors.Accelerometer()
    out["gyro_bias_dps"] = _q(gyro.bias / sensors.DPS, f"{gyro.bias / sensors.DPS:g} °/s", "rel:1e-9")
    tilt = math.degrees(math.atan(acc.bias_x / sensors.G0))
    out["accel_bias_tilt_deg"] = _q(tilt, f"{tilt:.3f}°", "rel:1e-6")
    tau_acc, tau_follow = 1 / (2 * math.pi * acc.corner_hz), 1 / (2 * math.pi * sensors.FOLLOW_CORNER_HZ)
    out["accel_drift_bound_deg"] = _q(gyro.bias / sensors.DPS * tau_acc + tilt,
                                      f"{gyro.bias / sensors.DPS * tau_acc + tilt:.3f}°", "rel:1e-6")
    out["follow_drift_bound_deg"] = _q(gyro.bias / sensors.DPS * tau_follow, f"{gyro.bias / sensors.DPS * tau_follow:.3f}°",
                                       "rel:1e-6")
    out["follow_leak_percent_2hz"] = _q(100 * sensors.FOLLOW_CORNER_HZ / 2.0,
                                        f"{100 * sensors.FOLLOW_CORNER_HZ / 2.0:.1f} %", "rel:1e-6")
    acc_j, fol_a = st["pitch_acc"]["platform_angle_jitter_rms_deg"], st["pitch_follow"]["attenuation_rate"]
    out["pitch_acc_jitter_deg"] = _q(acc_j, f"{acc_j:.4f}°", "rel:0.05")
    out["pitch_follow_attenuation"] = _q(fol_a, f"{fol_a:.4f}", "rel:0.05")
    return out


def chain_figures(chain: dict) -> dict:
    """The quoted figures of the chain (item 1)."""
    c, p = chain["compensated"], chain["plain"]
    (left,) = c.design.model.left_out
    out = {"chain_level_mnm": _q(1e3 * left.level, f"{1e3 * left.level:.3f} mN m", "rel:0.01"),
           "chain_force_n": _q(left.force, f"{left.force:.4f} N", "rel:0.01")}
    for name, res in (("compensated", c), ("plain", p)):
        s = res.metrics["steady"]
        out[f"chain_{name}_jitter_deg"] = _q(s["platform_angle_jitter_rms_deg"],
                                              f"{s['platform_angle_jitter_rms_deg']:.4f}°", "rel:0.05")
        out[f"chain_{name}_attenuation"] = _q(s["attenuation_rate"], f"{s['attenuation_rate']:.4f}", "rel:0.02")
    return out


def check(figure: dict, value) -> bool:
    """A regenerated value against its quote's check rule (TEAM.md)."""
    rule = figure["check"]
    kind, _, arg = rule.partition(":")
    if kind == "eq":
        return value == figure["value"]
    if kind == "rel":
        return abs(value - figure["value"]) <= float(arg) * abs(figure["value"])
    if kind == "abs":
        return abs(value - figure["value"]) <= float(arg)
    if kind == "le":
        return value <= float(arg)
    if kind == "ge":
        return value >= float(arg)
    return True  # "timing": not regenerated


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--diagnosis-dir", help="a platform-sim diagnose output of validation/data (the chain's figures)")
    ap.add_argument("--save", action="store_true", help=f"write {QUOTES}")
    args = ap.parse_args()
    figs = figures(run_goals())
    if args.diagnosis_dir:
        figs.update(chain_figures(chain_runs(args.diagnosis_dir)))
    doc = {"source": SOURCE, "figures": figs}
    text = json.dumps(doc, indent=2, ensure_ascii=False) + "\n"
    if args.save:
        QUOTES.parent.mkdir(exist_ok=True)
        QUOTES.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
