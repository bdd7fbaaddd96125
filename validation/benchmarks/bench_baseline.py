"""Speed of the baseline: prints figures, asserts nothing.

1. ``platform-sim validate`` end to end, as a user runs it (a subprocess, imports
   included), repeated.
2. The runner's steps per second (``simulation.simulate``, chunked to the |θ| = 25° stop)
   against a bare ``mujoco.rollout`` of the same model, state and steps. One push run
   (tens of milliseconds) is too short to time on a shared machine, so a sample is a
   batch of runs lasting at least ``--sample-s`` on the bare rollout; runner and bare samples
   alternate, so that a change of load hits both alike.

3. The spatial platform (docs/conventions.md §10): ``platform-sim validate --model
   spatial`` end to end, and its runner (``spatial.simulation.simulate``, one core, the
   stop checks included) at its validation step on ``hold_tilt7_7`` (0.3 s, no early
   stop) against a bare ``mujoco.rollout`` of the same steps, in simulated seconds per
   wall second; beside it the same runner at a 1 ms step (its loops then open beyond
   1e-9 m in the fastest standard runs).

Each time is given as the minimum over the repeats (the machine's speed with the least
interference) and the median; the ratio runner / bare is that of the minimums. README's
"Speed" section quotes the printed lines (``LINES``), and tests/test_bench_baseline.py
checks the quote against them; ``--save`` also writes the figures to
``validation/quotes/bench_baseline.json`` (the quotes convention, ``check: timing``).

Usage: python validation/benchmarks/bench_baseline.py [--repeat N] [--validate-repeat N] [--sample-s S] [--save]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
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
"""Goal for the spatial runner at its validation step [simulated s per wall s]."""
SPATIAL_LINES = (
    "platform-sim validate --model spatial, end to end: min {spatial_validate_min:.2f} s,"
    " median {spatial_validate_median:.2f} s of {validate_repeat} runs",
    "spatial hold_tilt7_7: {spatial_nstep} steps of {spatial_dt:g} s (RK4); a sample is {spatial_batch} runs",
    "spatial runner (spatial.simulation.simulate): {spatial_runner_sps:.1f} simulated s per wall s at the min"
    " (median {spatial_runner_sps_median:.1f}; goal >= {spatial_goal:g})",
    "bare mujoco.rollout, same steps:            {spatial_bare_sps:.1f} simulated s per wall s at the min"
    " (median {spatial_bare_sps_median:.1f})",
    "ratio spatial runner / bare: {spatial_ratio:.3f} of the minimums, {spatial_ratio_median:.3f} of the medians"
    " (goal >= {ratio_goal:.2f})",
    "spatial runner at a 1 ms step (loop gaps beyond 1e-9 m in the fastest standard runs):"
    " {spatial_1ms_sps:.1f} simulated s per wall s at the min",
)
"""The spatial lines, printed after :data:`LINES`."""
QUOTES = Path(__file__).resolve().parents[1] / "quotes" / "bench_baseline.json"


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next(line.split(":", 1)[1].strip() for line in fh if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    # Other work on the machine slows a benchmark; say how busy it was.
    load = f", load average {os.getloadavg()[0]:.2f}" if hasattr(os, "getloadavg") else ""
    return f"{cpu}, {os.cpu_count()} cores{load}, Python {platform.python_version()}, MuJoCo {mujoco.__version__}"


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
    ap.add_argument("--save", action="store_true", help=f"also write the figures to {QUOTES}")
    args = ap.parse_args()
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
    fields.update(spatial(args))
    for line in LINES + SPATIAL_LINES:
        print(line.format(**fields))
    if args.save:
        save(fields, args)


def spatial(args) -> dict:
    """The spatial figures (docs/conventions.md §10): validate end to end, and the runner at
    its validation step against a bare rollout of the same steps, alternating samples."""
    from platform_sim.spatial import experiments as sx, mjcf as smjcf, simulation as ssim

    def validate() -> None:
        with tempfile.TemporaryDirectory() as out:
            subprocess.run([sys.executable, "-m", "platform_sim", "validate", "--model", "spatial", "--out", out],
                           check=True, stdout=subprocess.DEVNULL)

    t_validate = [timed(validate) for _ in range(args.validate_repeat)]
    exp = sx.standard("hold_tilt7_7")
    out = {}
    for label, dt in (("", None), ("_1ms", 1e-3)):
        model = smjcf.build_model(exp.params(), timestep=dt)
        forces = exp.forces()
        nstep = len(ssim.simulate(model, exp.R0, forces, t_end=exp.t_end).t)
        state0 = ssim.initial_state(model, exp.R0)
        data = mujoco.MjData(model)
        ctrl = np.tile(forces, (1, nstep, 1))

        def bare() -> None:
            rollout.rollout(model, data, state0[None], ctrl)

        def runner() -> None:
            ssim.simulate(model, exp.R0, forces, t_end=exp.t_end)

        bare()
        batch = max(1, math.ceil(args.sample_s / min(timed(bare) for _ in range(10))))
        t_runner, t_bare = [], []
        for _ in range(args.repeat if not label else max(3, args.repeat // 2)):
            t_runner.append(timed(lambda: [runner() for _ in range(batch)]))
            if not label:
                t_bare.append(timed(lambda: [bare() for _ in range(batch)]))
        simulated = nstep * model.opt.timestep * batch
        out[f"spatial{label}_runner_sps"] = simulated / min(t_runner)
        if not label:
            out.update(spatial_nstep=nstep, spatial_dt=model.opt.timestep, spatial_batch=batch,
                       spatial_runner_sps_median=simulated / statistics.median(t_runner),
                       spatial_bare_sps=simulated / min(t_bare),
                       spatial_bare_sps_median=simulated / statistics.median(t_bare),
                       spatial_ratio=min(t_bare) / min(t_runner),
                       spatial_ratio_median=statistics.median(t_bare) / statistics.median(t_runner))
    out["spatial_1ms_sps"] = out.pop("spatial_1ms_runner_sps")
    out.update(spatial_validate_min=min(t_validate), spatial_validate_median=statistics.median(t_validate),
               spatial_goal=SPATIAL_SIM_GOAL)
    return out


def save(fields: dict, args) -> None:
    """validation/quotes/bench_baseline.json: every figure as a timing quote."""
    import json

    def q(value, text):
        return {"value": float(value), "text": text, "check": "timing"}

    doc = {
        "source": "python validation/benchmarks/bench_baseline.py --save",
        "machine": fields["machine"], "date": fields["date"],
        "load": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "figures": {
            "validate_min_s": q(fields["validate_min"], f"{fields['validate_min']:.2f} s"),
            "runner_steps_per_s": q(fields["runner_sps"], f"{fields['runner_sps']:,.0f} steps/s"),
            "bare_steps_per_s": q(fields["bare_sps"], f"{fields['bare_sps']:,.0f} steps/s"),
            "ratio": q(fields["ratio"], f"{fields['ratio']:.3f}"),
            "spatial_validate_min_s": q(fields["spatial_validate_min"], f"{fields['spatial_validate_min']:.2f} s"),
            "spatial_timestep_s": {"value": fields["spatial_dt"], "text": f"{fields['spatial_dt'] * 1e3:g} ms",
                                   "check": "eq"},
            "spatial_runner_sim_s_per_s": q(fields["spatial_runner_sps"], f"{fields['spatial_runner_sps']:.1f}"),
            "spatial_bare_sim_s_per_s": q(fields["spatial_bare_sps"], f"{fields['spatial_bare_sps']:.1f}"),
            "spatial_ratio": q(fields["spatial_ratio"], f"{fields['spatial_ratio']:.3f}"),
            "spatial_1ms_sim_s_per_s": q(fields["spatial_1ms_sps"], f"{fields['spatial_1ms_sps']:.1f}"),
        },
    }
    QUOTES.parent.mkdir(parents=True, exist_ok=True)
    QUOTES.write_text(json.dumps(doc, indent=2, ensure_ascii=False) + "\n")
    print(f"wrote {QUOTES}")


if __name__ == "__main__":
    main()
