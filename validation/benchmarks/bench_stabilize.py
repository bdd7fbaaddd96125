"""Speed of the closed loop (issue 19, item 6), and what the coarser physics step costs.

Prints figures, asserts nothing; ``--save`` writes them to
``validation/quotes/bench_stabilize.json`` (the quotes convention: README and
docs/stabilize.md quote them from there). On a shared machine wall-clock time is not to
be trusted, so each speed is also given in CPU time (``time.process_time``) and as a
ratio within this run, and the per-period Python overhead comes from cProfile:

1. One plant, LQR on the ``gait``, default sensors, 1 kHz, the default 0.5 ms physics
   step: simulated seconds per second, against a bare ``mujoco.rollout`` of the same
   model and steps in one call (the floor: MuJoCo alone), and against the same loop on
   the mechanism's 0.1 ms step (what issue 19 measured at 4.2 simulated s per wall s).
2. The per-period overhead: the loop's time outside the rollout's C call, per period.
3. ``stabilize --monte-carlo`` of ``--n`` plants of a ``--mc-t-end`` s gait, end to end
   (plants built, run in batches in ``mujoco.rollout``'s threads, one per core, scored,
   their margins computed); extrapolated to 10,000 plants. With ``--full`` the 10,000
   plants run (the lead's idle-machine check).
4. The accuracy cost of the 0.5 ms step: the goal runs (2 Hz pitch and gait, LQR, default
   sensors, 2 s) on 0.5 ms and on 0.1 ms steps, and the largest difference of the camera
   angle and of each steady figure. These are not timings, and the tests regenerate them.

Usage: python validation/benchmarks/bench_stabilize.py [--repeat 3] [--n 200] [--mc-t-end 4] [--full] [--save]
"""

from __future__ import annotations

import argparse
import cProfile
import datetime
import json
import os
import pstats
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from platform_sim import PAPER
from platform_sim.stabilize import base_model, bench, controllers, loop, sensors
from platform_sim.stabilize.disturbances import parse_all

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_baseline import machine  # noqa: E402  (the benchmarks' one machine description)

QUOTES = Path(__file__).resolve().parents[1] / "quotes" / "bench_stabilize.json"
SOURCE = "python validation/benchmarks/bench_stabilize.py --save"
ONE_PLANT_GOAL = 20.0
"""Issue 19: one plant at ≥ 20 simulated s per wall s on one core."""
MC_GOAL_S = 600.0
"""Issue 19: 10,000 plants of a 4 s gait in ≤ 10 min on the 2-core machine."""
ACCURACY_RUNS = {"pitch": ("pitch_sine:amp_deg=1,freq_hz=2",), "gait": ("gait",)}
ACCURACY_KEYS = ("attenuation_rate", "platform_angle_jitter_rms_deg", "blur_px_p95_any_phase", "force_rms_n")
FINE_STEP = 1e-4
"""The mechanism's own step (models/platform.xml), the reference of the accuracy cost."""


def _closed(models, t_end: float, step: float, sensor_seed: int = 0):
    motion = parse_all(["gait"], t_end)
    ctrl = controllers.make("lqr", 0.0, 1000.0)
    return loop.run_mujoco(models, motion, ctrl, t_end=t_end, force_limit=2.0, sensor=sensors.make("default", seed=sensor_seed))


def _best(fn, repeat: int) -> tuple[float, float]:
    """(min wall time, min CPU time) of repeat calls [s]."""
    walls, cpus = [], []
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return min(walls), min(cpus)


def one_plant(t_end: float, repeat: int) -> dict:
    step = loop.physics_step(1000.0)
    model = base_model.build_model(PAPER, timestep=step)
    fine = base_model.build_model(PAPER, timestep=FINE_STEP)
    wall, cpu = _best(lambda: _closed(model, t_end, step), repeat)
    wall_fine, cpu_fine = _best(lambda: _closed(fine, t_end, FINE_STEP), max(1, repeat // 2))
    motion = parse_all(["gait"], t_end)
    nstep = int(round(t_end / step))
    ctrl = np.zeros((nstep, model.nu))
    idx = base_model.actuator_index(model)
    ctrl[:, idx["motor"]] = -0.066
    drives = base_model.base_controls(model, motion, 0.0, nstep)
    ctrl[:, idx["base_z_drive"]], ctrl[:, idx["base_pitch_drive"]] = drives[:, 0], drives[:, 1]
    state0 = base_model.initial_state(model, motion, 0.0)
    data = mujoco.MjData(model)
    bare_wall, bare_cpu = _best(lambda: rollout.rollout(model, data, state0[None], ctrl[None]), repeat)
    prof = cProfile.Profile()
    prof.enable()
    _closed(model, t_end, step)
    prof.disable()
    st = pstats.Stats(prof)
    total = st.total_tt
    # The C call: a built-in (file "~") named after mujoco._rollout's rollout.
    c_time = sum(v[2] for k, v in st.stats.items() if k[0] == "~" and "rollout" in k[2])
    nper = int(round(t_end * 1000.0))
    return {"t_end_s": t_end, "physics_step_s": step,
            "one_plant_sim_s_per_wall_s": t_end / wall, "one_plant_sim_s_per_cpu_s": t_end / cpu,
            "fine_step_sim_s_per_cpu_s": t_end / cpu_fine, "speedup_over_fine_step": cpu_fine / cpu,
            "bare_rollout_sim_s_per_cpu_s": t_end / bare_cpu, "closed_over_bare_cpu": cpu / bare_cpu,
            "overhead_us_per_period_cpu": 1e6 * (cpu - bare_cpu) / int(round(t_end * 1000.0)),
            "python_us_per_period_profiled": 1e6 * (total - c_time) / nper,
            "rollout_us_per_period_profiled": 1e6 * c_time / nper}


DIAGNOSIS = {"effects": [
    {"name": "payload", "where": None, "params": {"mass": 0.015, "x": 0.012, "y": 0.005},
     "stderr": {"mass": 0.003, "x": 0.001, "y": 0.001}},
    {"name": "coulomb_friction", "where": "column_pivot", "params": {"level": 3e-4}, "stderr": {"level": 3e-5}}]}
"""A diagnosis to draw the Monte Carlo's plants from: a payload and the demo's dry friction."""


def monte_carlo(n: int, t_end: float) -> float:
    """Wall time [s] and CPU time [s] of ``stabilize --monte-carlo n`` on the gait, end to
    end (plants built, run in batches, scored, their margins computed)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        diag = Path(tmp) / "diagnosis.json"
        diag.write_text(json.dumps(DIAGNOSIS))
        s = bench.Settings(disturbances=("gait",), controller="lqr", t_end=t_end, monte_carlo=n, diagnosis=str(diag))
        w, c = time.perf_counter(), time.process_time()
        bench.run(s)
        return time.perf_counter() - w, time.process_time() - c


def batch(n: int, t_end: float, full: bool) -> dict:
    wall, cpu = monte_carlo(n, t_end)
    out = {"n": n, "mc_t_end_s": t_end, "threads": min(n, os.cpu_count() or 1),
           "batch_plant_sim_s_per_wall_s": n * t_end / wall, "batch_plant_sim_s_per_cpu_s": n * t_end / cpu,
           "mc_1e4_estimate_wall_s": 1e4 / n * wall,
           # CPU time is what the two cores would each spend if nothing else ran.
           "mc_1e4_estimate_idle_s": 1e4 / n * cpu / min(2, os.cpu_count() or 1)}
    if full:
        out["mc_1e4_measured_wall_s"] = monte_carlo(10_000, t_end)[0]
    return out


def accuracy() -> dict:
    """Largest differences between the 0.5 ms and the 0.1 ms step over the goal runs."""
    out = {}
    for name, dist in ACCURACY_RUNS.items():
        runs = {}
        for step in (loop.physics_step(1000.0), FINE_STEP):
            s = bench.Settings(disturbances=dist, controller="lqr", physics_step=step)
            runs[step] = bench.run(s)
        coarse, fine = runs[loop.physics_step(1000.0)], runs[FINE_STEP]
        out[f"{name}_phi_max_dev_deg"] = float(np.degrees(np.abs(coarse.run.phi - fine.run.phi).max()))
        out[f"{name}_figure_max_rel_dev"] = max(abs(coarse.metrics["steady"][k] / fine.metrics["steady"][k] - 1)
                                                 for k in ACCURACY_KEYS)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=4.0, help="simulated seconds of the one-plant run (default 4)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--n", type=int, default=200, help="plants in the batch (default 200)")
    ap.add_argument("--mc-t-end", type=float, default=4.0, help="simulated seconds per batch plant (default 4)")
    ap.add_argument("--full", action="store_true", help="also run the 10,000-plant Monte Carlo")
    ap.add_argument("--save", action="store_true", help=f"write the figures to {QUOTES.relative_to(QUOTES.parents[2])}")
    args = ap.parse_args()
    mach, date, load = machine(), datetime.date.today().isoformat(), os.getloadavg()[0]
    one = one_plant(args.t_end, args.repeat)
    print(f"machine: {mach}\ndate: {date}")
    print(f"one plant, LQR on the gait at 1 kHz, {1e3 * one['physics_step_s']:g} ms steps: "
          f"{one['one_plant_sim_s_per_wall_s']:.1f} simulated s per wall s, {one['one_plant_sim_s_per_cpu_s']:.1f} per CPU s "
          f"(goal >= {ONE_PLANT_GOAL:g})")
    print(f"  bare rollout of the same steps: {one['bare_rollout_sim_s_per_cpu_s']:.1f} per CPU s "
          f"(closed loop / bare: {one['closed_over_bare_cpu']:.2f})")
    print(f"  on the 0.1 ms step: {one['fine_step_sim_s_per_cpu_s']:.1f} per CPU s ({one['speedup_over_fine_step']:.1f}x slower)")
    print(f"  per control period: {one['overhead_us_per_period_cpu']:.1f} us of CPU beyond the bare rollout's; "
          f"under cProfile (which inflates each call) {one['python_us_per_period_profiled']:.1f} us of Python, "
          f"{one['rollout_us_per_period_profiled']:.1f} us in the rollout")
    b = batch(args.n, args.mc_t_end, args.full)
    print(f"Monte Carlo of {b['n']} plants of a {b['mc_t_end_s']:g} s gait, end to end ({b['threads']} threads): "
          f"{b['batch_plant_sim_s_per_wall_s']:.1f} plant-simulated s per wall s; 10,000 plants: "
          f"{b['mc_1e4_estimate_wall_s'] / 60:.1f} min at this load, {b['mc_1e4_estimate_idle_s'] / 60:.1f} min from the CPU "
          f"time on two otherwise idle cores (goal <= {MC_GOAL_S / 60:g} min)"
          + (f", {b['mc_1e4_measured_wall_s'] / 60:.1f} min measured (Monte Carlo, end to end)" if args.full else ""))
    acc = accuracy()
    print(f"accuracy of the {1e3 * one['physics_step_s']:g} ms step against 0.1 ms (2 s goal runs): camera angle within "
          f"{acc['pitch_phi_max_dev_deg']:.2g} deg (pitch), {acc['gait_phi_max_dev_deg']:.2g} deg (gait); steady figures "
          f"within {100 * acc['pitch_figure_max_rel_dev']:.2g} % (pitch), {100 * acc['gait_figure_max_rel_dev']:.2g} % (gait)")
    if args.save:
        figures = {}
        for key, fmt, unit in (("one_plant_sim_s_per_wall_s", ".0f", ""), ("one_plant_sim_s_per_cpu_s", ".0f", ""),
                               ("bare_rollout_sim_s_per_cpu_s", ".0f", ""), ("closed_over_bare_cpu", ".2f", ""),
                               ("speedup_over_fine_step", ".1f", "×"), ("python_us_per_period_profiled", ".0f", " µs"),
                               ("overhead_us_per_period_cpu", ".0f", " µs"),
                               ("rollout_us_per_period_profiled", ".0f", " µs")):
            figures[key] = {"value": one[key], "text": f"{one[key]:{fmt}}{unit}", "check": "timing"}
        figures["batch_plant_sim_s_per_wall_s"] = {"value": b["batch_plant_sim_s_per_wall_s"],
                                                   "text": f"{b['batch_plant_sim_s_per_wall_s']:.0f}", "check": "timing"}
        figures["mc_1e4_estimate_min"] = {"value": b["mc_1e4_estimate_wall_s"] / 60,
                                          "text": f"{b['mc_1e4_estimate_wall_s'] / 60:.0f} min", "check": "timing"}
        figures["mc_1e4_estimate_idle_min"] = {"value": b["mc_1e4_estimate_idle_s"] / 60,
                                               "text": f"{b['mc_1e4_estimate_idle_s'] / 60:.1f} min", "check": "timing"}
        figures["batch_plant_sim_s_per_cpu_s"] = {"value": b["batch_plant_sim_s_per_cpu_s"],
                                                  "text": f"{b['batch_plant_sim_s_per_cpu_s']:.0f}", "check": "timing"}
        for key in ("pitch_phi_max_dev_deg", "gait_phi_max_dev_deg"):
            bound = float(f"{acc[key] * 2:.0e}")
            figures[key] = {"value": acc[key], "text": f"≤ {bound:.0e}°".replace("e-0", "e-"), "check": f"le:{bound:g}"}
        for key in ("pitch_figure_max_rel_dev", "gait_figure_max_rel_dev"):
            bound = float(f"{acc[key] * 2:.0e}")
            figures[key] = {"value": acc[key], "text": f"≤ {100 * bound:g} %", "check": f"le:{bound:g}"}
        doc = {"source": SOURCE, "machine": mach, "date": date, "load": round(load, 2), "figures": figures}
        QUOTES.parent.mkdir(exist_ok=True)
        QUOTES.write_text(json.dumps(doc, indent=2, ensure_ascii=False) + "\n")
        print(f"wrote {QUOTES}")


if __name__ == "__main__":
    main()
