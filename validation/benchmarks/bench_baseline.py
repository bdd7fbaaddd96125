"""Speed of the baseline: prints figures, asserts nothing.

1. ``platform-sim validate`` end to end, as a user runs it (a subprocess, imports
   included), repeated.
2. The runner's steps per second (``simulation.simulate``, chunked to the |θ| = 25° stop)
   against a bare ``mujoco.rollout`` of the same model, state and steps. One push run
   (tens of milliseconds) is too short to time on a shared machine, so a sample is a
   batch of runs lasting at least ``--sample-s`` on the bare rollout; runner and bare samples
   alternate, so that a change of load hits both alike.

3. The spatial platform (docs/conventions.md §10): ``platform-sim validate --model
   spatial`` end to end, and its runner (``spatial.simulation.simulate``, one thread, the
   stop checks included) at its validation step on ``hold_tilt7_7`` (0.3 s, no early
   stop) against a bare ``mujoco.rollout`` of the same steps, in simulated seconds per
   second, of wall time and of the process's CPU time (``time.process_time``: what one
   core gives while other work shares the machine; on an idle machine the two agree).
   Beside it ``push_leg0``, which stops after 0.116 s: the runner steps its whole 0.3 s
   call and keeps what precedes the stop, the bare rollout steps only those.

Each time is given as the minimum over the repeats (the machine's speed with the least
interference) and the median; the ratio runner / bare is that of the minimums. ``--save``
writes the printed lines and their fields to validation/quotes/bench_baseline.json (1, 2)
and validation/quotes/bench_spatial.json (3), which README's "Speed" section and
docs/spatial.md quote (``python validation/quotes.py render``); tests/test_bench_baseline.py
checks the saved fields against each other and the goals. ``--part planar|spatial`` runs
and saves one part only.

Usage: python validation/benchmarks/bench_baseline.py [--repeat N] [--validate-repeat N] [--sample-s S]
       [--part all|planar|spatial] [--save]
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
SPATIAL_SIM_GOAL = 20.0
"""Goal for the spatial runner at its validation step [simulated s per s, one core]."""
SPATIAL_LINES = (
    "machine: {machine}",
    "date: {date}",
    "platform-sim validate --model spatial, end to end: min {validate_min:.2f} s,"
    " median {validate_median:.2f} s of {validate_repeat} runs",
    "hold_tilt7_7: {nstep} steps of {dt:g} s (RK4); a sample is {batch} runs",
    "runner (spatial.simulation.simulate): {runner_wall:.1f} simulated s per wall s,"
    " {runner_cpu:.1f} per CPU s at the min (goal >= {sim_goal:g})",
    "bare mujoco.rollout, same steps:      {bare_wall:.1f} simulated s per wall s,"
    " {bare_cpu:.1f} per CPU s at the min",
    "ratio runner / bare: {ratio:.3f} of the minimums (wall), {ratio_cpu:.3f} (CPU),"
    " {ratio_median:.3f} of the medians (wall) (goal >= {ratio_goal:.2f})",
    "push_leg0 (stops after {push_t:.3f} s, {push_kept} of {push_stepped} steps kept): runner / bare of the"
    " kept steps {push_ratio:.3f} (CPU)",
)
"""The spatial part's printed lines."""


def machine() -> str:
    """CPU, cores, load average, Python and MuJoCo: the first line of every benchmark."""
    return quotes.this_machine(with_load=True)


def timed(fn: Callable[[], object]) -> float:
    """Wall time of one call [s]."""
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def timed2(fn: Callable[[], object]) -> tuple[float, float]:
    """(wall time, this process's CPU time) of one call [s]."""
    t, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t, time.process_time() - c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="samples of runner and bare each (default: 7)")
    ap.add_argument("--validate-repeat", type=int, default=3, help="validate runs (default: 3)")
    ap.add_argument("--sample-s", type=float, default=1.0, help="least time of one bare sample [s] (default: 1)")
    ap.add_argument("--part", choices=("all", "planar", "spatial"), default="all",
                    help="run the planar part (1, 2), the spatial one (3) or both (default)")
    ap.add_argument("--save", action="store_true",
                    help="also write validation/quotes/bench_baseline.json and/or bench_spatial.json")
    args = ap.parse_args()
    if args.part in ("all", "planar"):
        planar(args)
    if args.part in ("all", "spatial"):
        spatial(args)


def command(args) -> str:
    return "python validation/benchmarks/bench_baseline.py" + ("" if args.part == "all" else f" --part {args.part}") \
        + " --save"


def planar(args) -> None:
    """Parts 1 and 2: the planar validate and runner."""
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
        quotes.write("bench_baseline", command(args),
                     {"output": quotes.figure(fields, quotes.block(lines, "timing")["text"], "timing")},
                     machine=quotes.this_machine(), date=fields["date"], load=load)



def spatial(args) -> None:
    """Part 3: the spatial validate and runner (docs/conventions.md §10), wall and CPU time,
    runner and bare samples alternating."""
    from platform_sim.spatial import experiments as sx, simulation as ssim

    load = quotes.load_average()
    fields = {"machine": machine(), "date": time.strftime("%Y-%m-%d"), "repeat": args.repeat,
              "validate_repeat": args.validate_repeat, "sim_goal": SPATIAL_SIM_GOAL, "ratio_goal": RATIO_GOAL}

    def validate() -> None:
        with tempfile.TemporaryDirectory() as out:
            subprocess.run([sys.executable, "-m", "platform_sim", "validate", "--model", "spatial", "--out", out],
                           check=True, stdout=subprocess.DEVNULL)

    t_validate = [timed(validate) for _ in range(args.validate_repeat)]

    def pair(name: str, repeat: int) -> tuple[dict, int, int, float, int]:
        """Runner and bare samples of one experiment: ({who: [(wall, cpu), ...]}, the steps
        the runner keeps, the steps it takes, dt, runs per sample)."""
        exp = sx.standard(name)
        model = sx.build_mujoco(exp)
        forces, p = exp.forces(), exp.params()
        kept = len(ssim.simulate(model, exp.R0, forces, sp=p, t_end=exp.t_end).t)
        state0 = ssim.initial_state(model, exp.R0, p)
        data = mujoco.MjData(model)
        ctrl = np.tile(forces, (1, kept, 1))

        def bare() -> None:
            rollout.rollout(model, data, state0[None], ctrl)

        def runner() -> None:
            ssim.simulate(model, exp.R0, forces, sp=p, t_end=exp.t_end)

        bare()
        batch = max(1, math.ceil(args.sample_s / min(timed(bare) for _ in range(10))))
        t = {"runner": [], "bare": []}
        for _ in range(repeat):
            t["runner"].append(timed2(lambda: [runner() for _ in range(batch)]))
            t["bare"].append(timed2(lambda: [bare() for _ in range(batch)]))
        return t, kept, int(round(exp.t_end / model.opt.timestep)) + 1, model.opt.timestep, batch

    t, nstep, _, dt, batch = pair("hold_tilt7_7", args.repeat)
    simulated = nstep * dt * batch
    wall = {who: [w for w, _ in v] for who, v in t.items()}
    cpu = {who: [c for _, c in v] for who, v in t.items()}
    push, kept, stepped, dt_push, push_batch = pair("push_leg0", max(3, args.repeat // 2))
    fields.update(
        validate_min=min(t_validate), validate_median=statistics.median(t_validate),
        nstep=nstep, dt=dt, batch=batch,
        runner_wall=simulated / min(wall["runner"]), runner_cpu=simulated / min(cpu["runner"]),
        bare_wall=simulated / min(wall["bare"]), bare_cpu=simulated / min(cpu["bare"]),
        ratio=min(wall["bare"]) / min(wall["runner"]), ratio_cpu=min(cpu["bare"]) / min(cpu["runner"]),
        ratio_median=statistics.median(wall["bare"]) / statistics.median(wall["runner"]),
        push_t=(kept - 1) * dt_push, push_kept=kept, push_stepped=stepped,
        push_ratio=min(c for _, c in push["bare"]) / min(c for _, c in push["runner"]),
    )
    lines = [line.format(**fields) for line in SPATIAL_LINES]
    print("\n".join(lines))
    if args.save:
        def one(key: str, text: str) -> dict:
            return quotes.figure(fields[key], text, "timing")

        quotes.write("bench_spatial", command(args), {
            "output": quotes.figure(fields, quotes.block(lines, "timing")["text"], "timing"),
            "runner_cpu": one("runner_cpu", f"{fields['runner_cpu']:.0f}"),
            "bare_cpu": one("bare_cpu", f"{fields['bare_cpu']:.0f}"),
            "ratio_cpu": one("ratio_cpu", f"{fields['ratio_cpu']:.2f}"),
            "runner_wall": one("runner_wall", f"{fields['runner_wall']:.0f}"),
            "push_ratio": one("push_ratio", f"{fields['push_ratio']:.2f}"),
        }, machine=quotes.this_machine(), date=fields["date"], load=load)


if __name__ == "__main__":
    main()
