"""Speed of the closed loop (issue 9, item 5): prints figures, asserts nothing.

1. One plant: simulated seconds per wall second of ``loop.run_mujoco`` (LQR, gait, 1 kHz).
2. N plants in one batch (one rollout per control period, in C threads): plants ×
   simulated seconds per wall second.
3. As a ratio in the same run: the closed loop against a bare open-loop ``mujoco.rollout``
   of the same model over the same steps (the cost of returning to Python each period).

Usage: python validation/benchmarks/bench_stabilize.py [--n 100] [--t-end 1.0] [--repeat 2] [--save]
(``--save`` also writes the output to validation/quotes/bench_stabilize.json, which README and
docs/stabilize.md quote; then run ``python validation/quotes.py render``.)
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from platform_sim import PAPER
from platform_sim.stabilize import base_model, controllers, loop
from platform_sim.stabilize.disturbances import parse_all

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_baseline import machine, quotes  # noqa: E402  (the benchmarks' one machine description)


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100, help="plants in the batch")
    ap.add_argument("--t-end", type=float, default=1.0, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--save", action="store_true", help="also write validation/quotes/bench_stabilize.json")
    args = ap.parse_args()
    load = quotes.load_average()
    lines = []

    def say(line: str) -> None:
        print(line, flush=True)
        lines.append(line)

    cores = os.cpu_count() or 1
    model = base_model.build_model(PAPER)
    motion = parse_all(["gait"], args.t_end)

    def closed(models, nthread=None):
        ctrl = controllers.make("lqr", 0.0, 1000.0)
        return loop.run_mujoco(models, motion, ctrl, t_end=args.t_end, force_limit=2.0, nthread=nthread)

    say(f"machine: {machine()}")
    say(f"date: {datetime.date.today().isoformat()}")
    one = best(lambda: closed(model), args.repeat)
    say(f"one plant, closed loop at 1 kHz: {args.t_end / one:.2f} simulated s per wall s")

    nstep = int(round(args.t_end / model.opt.timestep))
    state0 = base_model.initial_state(model, motion, 0.0)
    ctrl = np.zeros((nstep, model.nu))
    drives = base_model.base_controls(model, motion, 0.0, nstep)
    idx = base_model.actuator_index(model)
    ctrl[:, idx["motor"]] = -0.066
    ctrl[:, idx["base_z_drive"]], ctrl[:, idx["base_pitch_drive"]] = drives[:, 0], drives[:, 1]
    data = mujoco.MjData(model)
    bare = best(lambda: rollout.rollout(model, data, state0[None], ctrl[None]), args.repeat)
    say(f"one plant, bare open-loop rollout of the same steps: {args.t_end / bare:.2f} simulated s per wall s "
        f"(closed loop / bare time: {one / bare:.2f})")

    batch = [model] * args.n
    many = best(lambda: closed(batch, nthread=cores), args.repeat)
    say(f"{args.n} plants in one batch ({cores} threads): {args.n * args.t_end / many:.2f} plant-simulated s "
        f"per wall s ({many / one / args.n:.2f} of one plant's time per plant)")
    if args.save:
        quotes.write("bench_stabilize", "python validation/benchmarks/bench_stabilize.py --save",
                     {"output": quotes.figure(lines, quotes.block(lines, "timing")["text"], "timing")},
                     machine=quotes.this_machine(), date=datetime.date.today().isoformat(), load=load)


if __name__ == "__main__":
    main()
