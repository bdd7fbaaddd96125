"""Speed of the baseline: prints figures, asserts nothing.

1. ``platform-sim validate`` end to end, as a user runs it (a subprocess, imports
   included), repeated.
2. The runner's steps per second (``simulation.simulate``, chunked to the |θ| = 25° stop)
   against a bare ``mujoco.rollout`` of the same model, state and steps. One push run
   (tens of milliseconds) is too short to time on a shared machine, so a sample is a
   batch of runs lasting at least ``--sample-s`` on the bare rollout; runner and bare samples
   alternate, so that a change of load hits both alike.

Each time is given as the minimum over the repeats (the machine's speed with the least
interference) and the median; the ratio runner / bare is that of the minimums. ``--save``
writes the printed lines and their fields to validation/quotes/bench_baseline.json, which
README's "Speed" section quotes (``python validation/quotes.py render``);
tests/test_bench_baseline.py checks the saved fields against each other and the goals.

Usage: python validation/benchmarks/bench_baseline.py [--repeat N] [--validate-repeat N] [--sample-s S] [--save]
"""

from __future__ import annotations

import argparse
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np
from mujoco import rollout

from platform_sim import mjcf, simulation

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import quotes  # noqa: E402  (validation/quotes.py: the quoted figures)

VALIDATE_GOAL_S = 15.0
"""Goal for ``platform-sim validate`` end to end on the 2-core development machine [s]."""
RATIO_GOAL = 0.80
"""Goal for the runner's speed as a share of the bare rollout's."""

LINES = (
    "machine: {machine}",
    "date: {date}",
    "platform-sim validate, end to end: min {validate_min:.2f} s, median {validate_median:.2f} s"
    " of {validate_repeat} runs (goal <= {validate_goal:g} s)",
    "push from -13 deg to 25 deg: {nstep} steps of {dt:g} s (RK4); a sample is {batch} runs",
    "runner (simulation.simulate): min {runner_min:.3f} s, median {runner_median:.3f} s"
    " of {repeat} samples; {runner_sps:,.0f} steps/s at the min",
    "bare mujoco.rollout:          min {bare_min:.3f} s, median {bare_median:.3f} s"
    " of {repeat} samples; {bare_sps:,.0f} steps/s at the min",
    "ratio runner / bare: {ratio:.3f} of the minimums, {ratio_median:.3f} of the medians"
    " (goal >= {ratio_goal:.2f})",
)
"""The printed lines, in order, as ``str.format`` templates."""


def machine() -> str:
    """CPU, cores, load average, Python and MuJoCo: the first line of every benchmark."""
    return quotes.this_machine(with_load=True)


def timed(fn: Callable[[], object]) -> float:
    """Wall time of one call [s]."""
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="samples of runner and bare each (default: 7)")
    ap.add_argument("--validate-repeat", type=int, default=3, help="validate runs (default: 3)")
    ap.add_argument("--sample-s", type=float, default=1.0, help="least time of one bare sample [s] (default: 1)")
    ap.add_argument("--save", action="store_true", help="also write validation/quotes/bench_baseline.json")
    args = ap.parse_args()
    load = quotes.load_average()
    fields = {"machine": machine(), "date": time.strftime("%Y-%m-%d"), "repeat": args.repeat,
              "validate_repeat": args.validate_repeat, "validate_goal": VALIDATE_GOAL_S,
              "ratio_goal": RATIO_GOAL}

    def validate() -> None:
        with tempfile.TemporaryDirectory() as out:
            subprocess.run([sys.executable, "-m", "platform_sim", "validate", "--out", out], check=True,
                           stdout=subprocess.DEVNULL)

    t_validate = [timed(validate) for _ in range(args.validate_repeat)]

    model = mjcf.build_model()
    theta0, force = math.radians(-13.0), 0.2
    nstep = len(simulation.simulate(model, theta0, force).t)
    state0 = simulation.initial_state(model, theta0)
    data = mujoco.MjData(model)
    ctrl = np.full((1, nstep, model.nu), force)

    def bare() -> None:
        rollout.rollout(model, data, state0[None], ctrl)

    def runner() -> None:
        simulation.simulate(model, theta0, force)

    # The batch size makes one bare sample last at least --sample-s (the runner's is longer),
    # from the fastest of a few timed runs after a warm-up one.
    bare()
    batch = max(1, math.ceil(args.sample_s / min(timed(bare) for _ in range(20))))
    t_runner, t_bare = [], []
    for _ in range(args.repeat):
        t_runner.append(timed(lambda: [runner() for _ in range(batch)]))
        t_bare.append(timed(lambda: [bare() for _ in range(batch)]))

    work = nstep * batch
    fields.update(
        validate_min=min(t_validate), validate_median=statistics.median(t_validate),
        nstep=nstep, dt=model.opt.timestep, batch=batch,
        runner_min=min(t_runner), runner_median=statistics.median(t_runner),
        runner_sps=work / min(t_runner),
        bare_min=min(t_bare), bare_median=statistics.median(t_bare), bare_sps=work / min(t_bare),
        ratio=min(t_bare) / min(t_runner),
        ratio_median=statistics.median(t_bare) / statistics.median(t_runner),
    )
    lines = [line.format(**fields) for line in LINES]
    print("\n".join(lines))
    if args.save:
        quotes.write("bench_baseline", "python validation/benchmarks/bench_baseline.py --save",
                     {"output": quotes.figure(fields, quotes.block(lines, "timing")["text"], "timing")},
                     machine=quotes.this_machine(), date=fields["date"], load=load)


if __name__ == "__main__":
    main()
