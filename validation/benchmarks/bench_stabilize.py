"""Speed of the closed loop of ``platform-sim stabilize`` (issue 19, item 6).

Prints figures, asserts nothing; ``--save`` writes them to
``validation/quotes/bench_stabilize.json`` (README and docs/stabilize.md quote them; then
run ``python validation/quotes.py render``). On a shared machine wall-clock time is not to
be trusted, so each speed is also given in CPU time (``time.process_time``, and for the
Monte Carlo's worker processes ``resource.getrusage``) and as a ratio within this run:

1. One plant, LQR on the ``gait``, default sensors, 1 kHz, its 1 ms physics step:
   simulated seconds per second, against a bare ``mujoco.rollout`` of the same model and
   steps in one call (MuJoCo alone), and against the same loop on the mechanism's 0.1 ms
   step (what issue 19 measured at 4.2 simulated s per wall s).
2. The physics step: a bare rollout of a batch of plants with and without what the bench
   leaves out of each step (the energies, the constraint islands:
   ``stabilize.base_model._lighten``), as a ratio.
3. The Monte Carlo (``stabilize --monte-carlo``): one batch of ``montecarlo.CHUNK``
   plants of a ``--mc-t-end`` s gait on one core, what each worker process does
   (closed loop, metrics, margins), in CPU time per plant, against a bare rollout of
   the same plants and steps; from it, 10,000 plants on two otherwise idle cores (two
   worker processes). Then ``--n`` plants end to end through ``bench.run`` (its worker
   processes included), extrapolated to 10,000 at this machine's load; ``--full`` runs
   the 10,000 (the lead's check on the idle machine).

Usage: python validation/benchmarks/bench_stabilize.py [--repeat 3] [--n 200] [--mc-t-end 4] [--full] [--save]
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import functools
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

# "On one core" taken literally: OpenBLAS's idle threads otherwise spin on the second core
# after numpy's small products, and count as the plant's CPU time (set before numpy loads).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import mujoco
import numpy as np
from mujoco import rollout

from platform_sim import PAPER
from platform_sim.stabilize import base_model, bench, controllers, loop, montecarlo, sensors
from platform_sim.stabilize.disturbances import parse_all

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import quotes  # noqa: E402  (validation/quotes.py: the quoted figures)

SOURCE = "python validation/benchmarks/bench_stabilize.py --save"
ONE_PLANT_GOAL = 20.0
"""Issue 19: one plant at ≥ 20 simulated s per wall s on one core."""
MC_GOAL_MIN = 10.0
"""Issue 19: 10,000 plants of a 4 s gait in ≤ 10 min on the 2-core machine."""
FINE_STEP = 1e-4
"""The mechanism's own step (models/platform.xml)."""
DIAGNOSIS = {"effects": [
    {"name": "payload", "where": None, "params": {"mass": 0.015, "x": 0.012, "y": 0.005},
     "stderr": {"mass": 0.003, "x": 0.001, "y": 0.001}},
    {"name": "coulomb_friction", "where": "column_pivot", "params": {"level": 3e-4}, "stderr": {"level": 3e-5}}]}
"""A diagnosis to draw the Monte Carlo's plants from: a payload and the demo's dry friction."""


def _cpu(fn, repeat: int) -> tuple[float, float]:
    """(min wall time, min CPU time) of repeat calls [s]."""
    walls, cpus = [], []
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return min(walls), min(cpus)


def _bare(models: list, t_end: float, motion) -> tuple[list, np.ndarray, np.ndarray]:
    """A bare open-loop rollout of the plants over the run's steps: (data, state0, ctrl)."""
    m = models[0]
    nstep = int(round(t_end / m.opt.timestep))
    idx = base_model.actuator_index(m)
    ctrl = np.zeros((nstep, m.nu))
    ctrl[:, idx["motor"]] = -0.066
    drives = base_model.base_controls(m, motion, 0.0, nstep)
    ctrl[:, idx["base_z_drive"]], ctrl[:, idx["base_pitch_drive"]] = drives[:, 0], drives[:, 1]
    state0 = np.stack([base_model.initial_state(x, motion, 0.0) for x in models])
    return [mujoco.MjData(m)], state0, np.repeat(ctrl[None], len(models), axis=0)


def one_plant(t_end: float, repeat: int) -> dict:
    step = loop.physics_step(1000.0)
    model = base_model.build_model(PAPER, timestep=step)
    fine = base_model.build_model(PAPER, timestep=FINE_STEP)
    motion = parse_all(["gait"], t_end)

    def closed(m):
        return loop.run_mujoco(m, motion, controllers.make("lqr", 0.0, 1000.0), t_end=t_end, force_limit=2.0,
                               sensor=sensors.make("default", seed=0))

    wall, cpu = _cpu(lambda: closed(model), repeat)
    _, cpu_fine = _cpu(lambda: closed(fine), max(1, repeat // 2))
    data, state0, ctrl = _bare([model], t_end, motion)
    _, bare_cpu = _cpu(lambda: rollout.rollout(model, data[0], state0, ctrl), repeat)
    nper = int(round(t_end * 1000.0))
    return {"physics_step_s": step, "one_plant_sim_s_per_wall_s": t_end / wall, "one_plant_sim_s_per_cpu_s": t_end / cpu,
            "fine_step_sim_s_per_cpu_s": t_end / cpu_fine, "speedup_over_fine_step": cpu_fine / cpu,
            "bare_rollout_sim_s_per_cpu_s": t_end / bare_cpu, "closed_over_bare_cpu": cpu / bare_cpu,
            "overhead_us_per_period_cpu": 1e6 * (cpu - bare_cpu) / nper}


def physics_step(t_end: float, repeat: int, nbatch: int = 50) -> dict:
    """CPU per plant-step of a bare batch rollout, with and without the lightened step."""
    motion = parse_all(["gait"], t_end)
    light = base_model.build_model(PAPER, timestep=1e-3)
    full = base_model.build_model(PAPER, timestep=1e-3)  # the same with the energies and islands on
    full.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    full.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    out = {}
    for name, m in (("light", light), ("full", full)):
        data, state0, ctrl = _bare([m] * nbatch, t_end, motion)
        _, cpu = _cpu(lambda: rollout.rollout([m] * nbatch, data, state0, ctrl), repeat)
        out[name] = 1e6 * cpu / (nbatch * ctrl.shape[1])
    return {"step_us_cpu": out["light"], "light_over_full_step": out["light"] / out["full"]}


def _diagnosis(tmp: str) -> Path:
    path = Path(tmp) / "diagnosis.json"
    path.write_text(json.dumps(DIAGNOSIS))
    return path


def monte_carlo(n: int, t_end: float, full: bool) -> dict:
    """One batch on one core (what a worker does), and the Monte Carlo end to end."""
    with tempfile.TemporaryDirectory() as tmp:
        diag = _diagnosis(tmp)
        s = bench.Settings(disturbances=("gait",), controller="lqr", t_end=t_end, monte_carlo=n, diagnosis=str(diag))
        theta_ref, dt, _ = bench.check(s)
        sensor = bench._sensor(s, 0)
        ctrl = bench._controller(s, theta_ref, bench._design(s, theta_ref, sensor))
        motion = parse_all(s.disturbances, t_end)
        plants = montecarlo.draw(montecarlo.read_intervals(diag), montecarlo.CHUNK, 0)
        shared = montecarlo.Batch((), motion, ctrl, functools.partial(bench._sensor, s), 0, t_end, s.force_limit, dt,
                                  theta_ref, bench._gyro_bandwidth(sensor), 0)
        c = time.process_time()
        montecarlo.run_batch(shared, 0, plants)
        batch_cpu = (time.process_time() - c) / len(plants)
        models = base_model.variants(PAPER, (), plants, timestep=dt)
        data, state0, controls = _bare(models, t_end, motion)
        c = time.process_time()
        rollout.rollout(models, data, state0, controls)
        bare_cpu = (time.process_time() - c) / len(plants)

        def end_to_end(count: int) -> tuple[float, float]:
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            w, c = time.perf_counter(), time.process_time()
            bench.run(dataclasses.replace(s, monte_carlo=count))
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            children = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
            return time.perf_counter() - w, time.process_time() - c + children

        wall, cpu = end_to_end(n)
        out = {"chunk": montecarlo.CHUNK, "mc_t_end_s": t_end, "n": n, "processes": montecarlo.workers(-(-n // montecarlo.CHUNK)),
               "batch_ms_per_plant_cpu": 1e3 * batch_cpu, "batch_over_bare_cpu": batch_cpu / bare_cpu,
               # Two worker processes, each a core: the batches' CPU time, halved.
               "mc_1e4_idle_min": 1e4 * batch_cpu / 2 / 60,
               "mc_n_wall_s": wall, "mc_n_cpu_s": cpu, "mc_1e4_at_load_min": 1e4 / n * wall / 60,
               "mc_n_cpu_per_plant_ms": 1e3 * cpu / n}
        if full:
            out["mc_1e4_measured_min"] = end_to_end(10_000)[0] / 60
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=4.0, help="simulated seconds of the one-plant run (default 4)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--n", type=int, default=200, help="plants of the end-to-end Monte Carlo (default 200)")
    ap.add_argument("--mc-t-end", type=float, default=4.0, help="simulated seconds per Monte Carlo plant (default 4)")
    ap.add_argument("--full", action="store_true", help="also run the 10,000-plant Monte Carlo")
    ap.add_argument("--save", action="store_true", help="write validation/quotes/bench_stabilize.json")
    args = ap.parse_args()
    load = quotes.load_average()
    machine, date = quotes.this_machine(with_load=True), datetime.date.today().isoformat()
    one = one_plant(args.t_end, args.repeat)
    step = physics_step(1.0, args.repeat)
    mc = monte_carlo(args.n, args.mc_t_end, args.full)
    print(f"machine: {machine}\ndate: {date}")
    print(f"one plant, LQR on the gait at 1 kHz, {1e3 * one['physics_step_s']:g} ms steps: "
          f"{one['one_plant_sim_s_per_wall_s']:.1f} simulated s per wall s, {one['one_plant_sim_s_per_cpu_s']:.1f} per CPU s "
          f"(goal >= {ONE_PLANT_GOAL:g}); a bare rollout of the same steps {one['bare_rollout_sim_s_per_cpu_s']:.1f} per "
          f"CPU s (closed loop / bare: {one['closed_over_bare_cpu']:.2f}, {one['overhead_us_per_period_cpu']:.0f} us a "
          f"period); on the 0.1 ms step {one['fine_step_sim_s_per_cpu_s']:.1f} ({one['speedup_over_fine_step']:.1f}x slower)")
    print(f"physics step (RK4, 1 ms, a batch of 50): {step['step_us_cpu']:.1f} us of CPU, "
          f"{step['light_over_full_step']:.2f} of the step with the energies and constraint islands")
    print(f"Monte Carlo, a batch of {mc['chunk']} plants of a {mc['mc_t_end_s']:g} s gait on one core (closed loop, metrics, "
          f"margins): {mc['batch_ms_per_plant_cpu']:.0f} ms of CPU per plant, {mc['batch_over_bare_cpu']:.2f} of a bare "
          f"rollout's; 10,000 plants in two worker processes on two idle cores: {mc['mc_1e4_idle_min']:.1f} min "
          f"(goal <= {MC_GOAL_MIN:g} min)")
    print(f"Monte Carlo of {mc['n']} plants end to end ({mc['processes']} processes): {mc['mc_n_wall_s']:.1f} s wall, "
          f"{mc['mc_n_cpu_s']:.1f} s CPU ({mc['mc_n_cpu_per_plant_ms']:.0f} ms a plant); 10,000 plants at this load: "
          f"{mc['mc_1e4_at_load_min']:.1f} min"
          + (f"; 10,000 plants measured: {mc['mc_1e4_measured_min']:.1f} min" if args.full else ""))
    if args.save:
        figures = {}
        for key, value, text in (
                ("one_plant_sim_s_per_cpu_s", one["one_plant_sim_s_per_cpu_s"], f"{one['one_plant_sim_s_per_cpu_s']:.0f}"),
                ("one_plant_sim_s_per_wall_s", one["one_plant_sim_s_per_wall_s"], f"{one['one_plant_sim_s_per_wall_s']:.0f}"),
                ("bare_rollout_sim_s_per_cpu_s", one["bare_rollout_sim_s_per_cpu_s"],
                 f"{one['bare_rollout_sim_s_per_cpu_s']:.0f}"),
                ("closed_over_bare_cpu", one["closed_over_bare_cpu"], f"{one['closed_over_bare_cpu']:.2f}"),
                ("overhead_us_per_period_cpu", one["overhead_us_per_period_cpu"],
                 f"{one['overhead_us_per_period_cpu']:.0f} µs"),
                ("speedup_over_fine_step", one["speedup_over_fine_step"], f"{one['speedup_over_fine_step']:.1f}×"),
                ("step_us_cpu", step["step_us_cpu"], f"{step['step_us_cpu']:.0f} µs"),
                ("light_over_full_step", step["light_over_full_step"], f"{step['light_over_full_step']:.2f}"),
                ("batch_ms_per_plant_cpu", mc["batch_ms_per_plant_cpu"], f"{mc['batch_ms_per_plant_cpu']:.0f} ms"),
                ("batch_over_bare_cpu", mc["batch_over_bare_cpu"], f"{mc['batch_over_bare_cpu']:.2f}"),
                ("mc_1e4_idle_min", mc["mc_1e4_idle_min"], f"{mc['mc_1e4_idle_min']:.1f} min"),
                ("mc_n", mc["n"], f"{mc['n']}"),
                ("mc_n_wall_s", mc["mc_n_wall_s"], f"{mc['mc_n_wall_s']:.0f} s"),
                ("mc_1e4_at_load_min", mc["mc_1e4_at_load_min"], f"{mc['mc_1e4_at_load_min']:.0f} min"),
                *((("mc_1e4_measured_min", mc["mc_1e4_measured_min"], f"{mc['mc_1e4_measured_min']:.1f} min"),)
                  if args.full else ())):
            figures[key] = quotes.figure(value, text, "timing")
        quotes.write("bench_stabilize", SOURCE + (" --full" if args.full else ""), figures, machine=machine, date=date,
                     load=load)
        print(f"wrote {quotes.path('bench_stabilize')}")


if __name__ == "__main__":
    main()
