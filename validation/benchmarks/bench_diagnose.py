"""Speed and memory of ``platform-sim diagnose``: prints figures, asserts nothing.

1. The demo data set (validation/data: fall, push, pull; one hidden effect) against the
   full catalogue, end to end as a user runs it (a subprocess, imports and outputs
   included), ``--repeat`` times: minimum and median. Goal: <= 60 s on the 2-core
   development machine.
2. The library call alone on the demo set and on a two-effect set (payload + dry
   friction), with the time of each forward-selection round.
3. One candidate fit (coulomb_friction@column_pivot on the demo set, 1 ms step, start
   2e-4 N m; ``diagnose.fit``, i.e. ``mujoco.minimize.least_squares``).
4. A 1e6-row CSV (1000 s at 1 kHz): reading it (``data.read_csv``), and ``diagnose`` on
   it, which refuses it after ``diagnose.MAX_SAMPLES`` rows: wall time and peak memory
   (resident set) of each, as a subprocess.
5. A case whose fits need the 0.1 ms step (dry friction at the motor pivot under 0.2 N
   square waves at 5 Hz and a 3-15 Hz chirp, 1 s each), end to end with the default
   ``--time-budget``: wall time, what was found and what the budget cut short.

Usage: python validation/benchmarks/bench_diagnose.py [--skip-cli] [--repeat N] [--save]
(``--save`` also writes the output to validation/quotes/bench_diagnose.json: every line as
its value, the unindented ones as the block README and docs/diagnose.md quote; then run
``python validation/quotes.py render``.)
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from platform_sim import data, force_profiles
from platform_sim import diagnose as dg
from platform_sim import effects as fx
from platform_sim.commands.simulate import make_measurement
from platform_sim.sensor import Sensor

from bench_baseline import machine, quotes  # noqa: E402  (this folder is on sys.path when run as a script)

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "validation" / "data"


def two_effect_set() -> list:
    effects = [fx.make_effect("payload", mass=0.03, x=0.008, y=0.012),
               fx.make_effect("coulomb_friction", "column_pivot", level=4e-4)]
    out = []
    for k, (name, th, f) in enumerate((("fall", -13.0, 0.0), ("push", -13.0, 0.2), ("pull", 13.0, -0.2))):
        out.append(make_measurement("mujoco", math.radians(th), f, effects=effects,
                                    sensor=Sensor.from_degrees(1000.0, 0.02, 0.005, 21 + k), name=name))
    return out


def library(label: str, ms) -> None:
    d = dg.diagnose(ms)
    print(f"{label}: {d.elapsed_s:.1f} s, found {[str(e) for e in d.effects] or 'nothing'}, "
          f"RMSE {math.degrees(d.rmse_before):.4f} -> {math.degrees(d.rmse_after):.4f} deg "
          f"(noise {math.degrees(d.sigma):.4f} deg)")
    for rd in d.rounds:
        n_fit = sum(r.fit is not None for r in rd.ranking)
        n_settled = sum(r.settled for r in rd.ranking)
        print(f"    round from {rd.base.label()}: {rd.seconds:.1f} s, {n_fit} of {len(rd.ranking)} candidates fitted "
              f"({n_settled} settled on their accurate timestep), "
              f"{'added ' + str(rd.accepted.cand) if rd.accepted else 'nothing added'}")


def one_fit(series: list, level0: float, dt: float) -> None:
    sim = dg.Simulator(series)
    try:
        sigma = dg.estimate_noise(series).sigma
        pb = dg.Problem(sim, [dg.Candidate("coulomb_friction", "column_pivot")], sigma, dt)
        t = time.perf_counter()
        f = dg.fit(pb, pb.to_z([{"level": level0}], [float(s.theta[0]) for s in series]))
        sec = time.perf_counter() - t
    finally:
        sim.close()
    print(f"one fit, coulomb_friction@column_pivot on the demo set, {dt:g} s step, start {level0:g} N m: "
          f"{sec:.2f} s, {f.nfev} parameter sets, level {f.effects[0].values['level']:.4g} "
          f"+- {f.stderr[0]['level']:.2g} N m, converged {f.converged}")


def timed(argv: list[str]) -> tuple[float, float, int, str]:
    """(wall time [s], peak resident memory [MiB], exit code, last stderr line) of a subprocess."""
    code = ("import resource, subprocess, sys, time\n"
            "t = time.perf_counter()\n"
            "p = subprocess.run(sys.argv[1:], capture_output=True, text=True)\n"
            "wall = time.perf_counter() - t\n"
            "rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024\n"
            "print(wall, rss, p.returncode, (p.stderr.strip().splitlines() or [''])[-1], sep='\\t')\n")
    out = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, check=True).stdout
    wall, rss, rc, err = out.rstrip("\n").split("\t")
    return float(wall), float(rss), int(rc), err


def big_file(folder: Path) -> None:
    path = folder / "big.csv"
    n = 1_000_000
    rng = np.random.default_rng(0)
    theta = -0.2269 + 3e-4 * rng.normal(size=n)
    with open(path, "w") as fh:
        fh.write("t,theta,force\n")
        fh.writelines(f"{i / 1000:.3f},{th:.6f},0.2\n" for i, th in enumerate(theta.tolist()))
    read = [sys.executable, "-c", f"from platform_sim import data; data.read_csv({str(path)!r})"]
    wall, rss, rc, _ = timed(read)
    print(f"1e6-row CSV ({path.stat().st_size / 2**20:.0f} MiB): data.read_csv {wall:.1f} s, peak {rss:.0f} MiB")
    wall, rss, rc, err = timed([sys.executable, "-m", "platform_sim", "diagnose", str(path), "--out",
                                str(folder / "out"), "--quiet"])
    print(f"1e6-row CSV: platform-sim diagnose exits {rc} after {wall:.1f} s, peak {rss:.0f} MiB: {err}"
          .replace(str(folder) + "/", ""))


def budget_case(folder: Path) -> None:
    hidden = [fx.make_effect("coulomb_friction", "motor_pivot", level=6e-4)]
    runs = (("square", "square:amp=0.2,freq_hz=5,offset=-0.07"), ("chirp", "chirp:amp=0.2,f0_hz=3,f1_hz=15,t1=1,offset=-0.07"))
    for k, (name, spec) in enumerate(runs):
        m = make_measurement("mujoco", 0.0, force_profiles.parse(spec, hold=1e-3), t_end=1.0, effects=hidden,
                             sensor=Sensor.from_degrees(1000.0, 0.02, 0.005, 7 + k), name=name)
        data.write_csv(folder / f"{name}.csv", m)
    out = folder / "out"
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "platform_sim", "diagnose", *(str(folder / f"{n}.csv") for n, _ in runs),
                    "--out", str(out), "--quiet", "--no-render"], check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    j = json.loads((out / "diagnosis.json").read_text())
    print(f"square + chirp, coulomb_friction@motor_pivot:level=0.0006 hidden, end to end with --time-budget "
          f"{dg.DEFAULT_TIME_BUDGET:g} (default): {wall:.1f} s, found {[e['spec'] for e in j['effects']] or 'nothing'}, "
          f"RMSE {j['rmse_after_deg']:.4f} deg (noise {j['noise_deg']:.4f} deg), explained {j['explained']}, "
          f"budget ran out: {j['budget']['ran_out']}, {len(j['not_fitted'])} not fitted")


def run(args) -> None:
    print(f"machine: {machine()}")
    print(f"date: {time.strftime('%Y-%m-%d %H:%M')}")
    if not args.skip_cli:
        walls, cut = [], 0
        for _ in range(args.repeat):
            with tempfile.TemporaryDirectory() as out:
                t = time.perf_counter()
                subprocess.run([sys.executable, "-m", "platform_sim", "diagnose", str(DEMO), "--out", out, "--quiet"],
                               check=True, stdout=subprocess.DEVNULL)
                walls.append(time.perf_counter() - t)
                cut += json.loads((Path(out) / "diagnosis.json").read_text())["budget"]["ran_out"] is not None
        print(f"platform-sim diagnose validation/data (3 runs, {len(dg.catalogue())} candidates), end to end, "
              f"{len(walls)} runs: min {min(walls):.1f} s, median {statistics.median(walls):.1f} s (goal <= 60 s); "
              f"the default time budget ({dg.DEFAULT_TIME_BUDGET:g} s) ran out in {cut} of them")
    library("library, demo set (1 hidden effect)", data.read_dataset(DEMO))
    library("library, two-effect set (payload + coulomb_friction@column_pivot)", two_effect_set())
    one_fit(dg.prepare(data.read_dataset(DEMO)), 2e-4, 1e-3)
    with tempfile.TemporaryDirectory() as folder:
        big_file(Path(folder))
    with tempfile.TemporaryDirectory() as folder:
        budget_case(Path(folder))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-cli", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="end-to-end runs (default 3)")
    ap.add_argument("--save", action="store_true", help="also write the output to validation/quotes/bench_diagnose.json")
    args = ap.parse_args()
    buf = io.StringIO()
    load, date = quotes.load_average(), time.strftime("%Y-%m-%d")

    class Tee(io.TextIOBase):
        def write(self, s):
            sys.__stdout__.write(s)
            sys.__stdout__.flush()
            return buf.write(s)

    with contextlib.redirect_stdout(Tee()):
        run(args)
    if args.save:
        lines = buf.getvalue().splitlines()
        quoted = quotes.block([ln for ln in lines if not ln.startswith(" ")], "timing")["text"]
        quotes.write("bench_diagnose", "python validation/benchmarks/bench_diagnose.py --save",
                     {"output": quotes.figure(lines, quoted, "timing")},
                     machine=quotes.this_machine(), date=date, load=load)


if __name__ == "__main__":
    main()
