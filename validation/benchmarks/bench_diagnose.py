"""Speed and memory of ``platform-sim diagnose``, against another checkout: prints figures,
asserts nothing.

1. The demo data set (validation/data: fall, push, pull; one hidden effect) against the
   full catalogue, end to end as a user runs it (``python -m platform_sim diagnose DIR
   --out OUT`` with default options: imports, figures and the mechanism picture
   included): wall time, and the CPU time of the process (its threads together).
2. The library call ``diagnose()`` alone, in a fresh process, on three data sets written
   once as CSV files (so that every tree reads the same samples): the demo; the
   two-effect set (payload + dry friction at the column pivot, fall/push/pull by MuJoCo);
   Stribeck friction at the shaft pin (the analytic model, fall/push/pull and two slow
   pushes, as tests/test_diagnose_7b.py makes its Stribeck case). Wall and CPU time, the
   MuJoCo steps and trajectories its simulators ran (the work, the same on any machine),
   and what it found.
3. One candidate fit, a 1e6-row CSV (read, and refused by diagnose: time and peak
   memory) and square waves + a chirp end to end (this tree only).

With ``--baseline PATH`` (a checkout of another commit, e.g. ``git worktree add
/tmp/main-5646cbd 5646cbd``), items 1 and 2 also run that tree's code (its ``src`` first
on ``PYTHONPATH``), the two trees' runs alternating so that a change of load hits both
alike; each figure is the minimum over ``--repeat`` runs (the machine's speed with the
least interference) and the median, and the ratio baseline / this tree is that of the
minimums (of the medians also printed). On a shared machine the times mean little; the
steps and their ratio do not depend on the load.

Usage: python validation/benchmarks/bench_diagnose.py [--baseline PATH] [--repeat N] [--skip-extra] [--save]
(``--save`` writes the figures, and the printed lines as ``output``, to
validation/quotes/bench_diagnose.json, which README.md and docs/diagnose.md quote; then
run ``python validation/quotes.py render``.)
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import resource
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
from platform_sim.sensor import Sensor
from platform_sim.synthesis import make_measurement

from bench_baseline import machine, quotes  # noqa: E402  (this folder is on sys.path when run as a script)

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "validation" / "data"
SOURCE = "python validation/benchmarks/bench_diagnose.py --baseline PATH --save"
GOALS = {"demo_e2e": 5.0, "two": 15.0, "stribeck": 20.0}
"""[s] issue 16's goals on the idle 2-core development machine (the demo also ≥ 4× faster
than the baseline)."""
STRIBECK = "stribeck_friction@shaft_pin:static=6e-4,kinetic=3e-4,speed=0.1"

RUNNER = r"""
import json, os, sys, time
from platform_sim import data
from platform_sim import diagnose as dg
from platform_sim.diagnose import rollouts
work = [0, 0]
close = rollouts.Simulator.close
def counted(self):
    work[0] += self.n_steps
    work[1] += self.n_rollouts
    close(self)
rollouts.Simulator.close = counted
ms = data.read_dataset(sys.argv[1])
wall, cpu = time.perf_counter(), time.process_time()
d = dg.diagnose(ms)
wall = time.perf_counter() - wall
try:  # a tree with a second process for the stepping: its CPU time counts too (once it has ended)
    from platform_sim import stepper_process
    stepper_process.shared().close()
except ImportError:
    pass
t = os.times()
print(json.dumps({"wall": wall, "cpu": time.process_time() - cpu + t.children_user + t.children_system, "steps": work[0],
                  "rollouts": work[1], "effects": [str(e) for e in d.effects], "explained": bool(d.explained)}))
"""
"""The library call in a fresh process: its code is that of the tree first on PYTHONPATH
(every tree's Simulator counts its steps and closes when done)."""

PROFILE = r"""
import collections, functools, importlib, json, sys, time
from platform_sim import data
from platform_sim import diagnose as dg
from platform_sim.diagnose import rollouts, selection, screening, checks
D = importlib.import_module("platform_sim.diagnose")
STAGES = {  # stage: (module, function) pairs, whichever the tree has
    "baseline fit": [(selection.Workflow, "fit_baseline")],
    "screening": [(selection, "screen"), (selection, "screen_grids"), (selection, "choose_timesteps"),
                  (screening, "_choose_timesteps")],
    "candidate fits": [(selection.Workflow, "_fit_candidate"), (selection.Workflow, "on_fit_step")],
    "settling the contenders": [(selection.Workflow, "settle")],
    "elimination and each effect's need": [(selection.Workflow, "prune"), (selection.Workflow, "finalize")],
    "verdict checks": [(D, "verdict_checks")],
    "ambiguity designs": [(D, "_ambiguity")],
    "discovery": [(D, "discover")],
}
stack, steps, cpu, last = ["the rest (timestep checks of the final model, predictions)"], collections.Counter(), collections.Counter(), [0.0]
def tick():
    now = time.process_time(); cpu[stack[-1]] += now - last[0]; last[0] = now
for stage, places in STAGES.items():
    for owner, name in places:
        f = getattr(owner, name, None)
        if f is None:
            continue
        def wrapped(*a, _f=f, _stage=stage, **k):
            tick(); stack.append(_stage)
            try:
                return _f(*a, **k)
            finally:
                tick(); stack.pop()
        setattr(owner, name, functools.wraps(f)(wrapped))
orig = rollouts.Simulator.true_theta
def counted(self, jobs, dt):
    before = self.n_steps
    out = orig(self, jobs, dt)
    steps[stack[-1]] += self.n_steps - before
    return out
rollouts.Simulator.true_theta = counted
ms = data.read_dataset(sys.argv[1])
last[0] = time.process_time()
dg.diagnose(ms)
tick()
print(json.dumps({"steps": dict(steps), "cpu": dict(cpu)}))
"""
"""Where the work of one diagnosis goes, by stage (the MuJoCo steps its simulators ran and
the CPU time, in whatever stage was running), in a fresh process of a tree."""


def env_of(tree: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), MPLBACKEND="Agg")
    return env


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def end_to_end(tree: Path, folder: Path) -> dict:
    """The demo through the command of ``tree``: wall and CPU time, what it found."""
    with tempfile.TemporaryDirectory() as out:
        cpu, t = children_cpu(), time.perf_counter()
        subprocess.run([sys.executable, "-m", "platform_sim", "diagnose", str(folder), "--out", out, "--quiet"],
                       check=True, stdout=subprocess.DEVNULL, env=env_of(tree), cwd=out)
        wall, cpu = time.perf_counter() - t, children_cpu() - cpu
        j = json.loads((Path(out) / "diagnosis.json").read_text())
    return {"wall": wall, "cpu": cpu, "effects": [e["spec"] for e in j["effects"]], "explained": j["explained"],
            "cut": (j.get("budget") or {}).get("ran_out")}


def library(tree: Path, folder: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", RUNNER, str(folder)], check=True, capture_output=True, text=True,
                         env=env_of(tree), cwd=str(folder))
    return json.loads(out.stdout.strip().splitlines()[-1])


def write_cases(folder: Path) -> dict[str, Path]:
    """The data sets of item 2 as CSV folders: demo (a copy), two, stribeck."""
    cases = {"demo": DEMO}
    two = folder / "two"
    two.mkdir()
    effects = [fx.make_effect("payload", mass=0.03, x=0.008, y=0.012),
               fx.make_effect("coulomb_friction", "column_pivot", level=4e-4)]
    for k, (name, th, f) in enumerate((("fall", -13.0, 0.0), ("push", -13.0, 0.2), ("pull", 13.0, -0.2))):
        data.write_csv(two / f"{name}.csv", make_measurement("mujoco", math.radians(th), f, effects=effects,
                       sensor=Sensor.from_degrees(1000.0, 0.02, 0.005, 21 + k), name=name))
    cases["two"] = two
    st = folder / "stribeck"
    st.mkdir()
    runs = (("fall", -13.0, 0.0, None), ("push", -13.0, 0.2, None), ("pull", 13.0, -0.2, None),
            ("stop", 13.0, -0.03, 0.5), ("creep", 13.0, 0.025, 0.5))
    for k, (name, th, f, t_end) in enumerate(runs):
        m = make_measurement("analytic", math.radians(th), f, effects=[fx.parse_effect(STRIBECK)], t_end=t_end,
                             sensor=Sensor.from_degrees(1000.0, 0.02, 0.005, 7 + k), name=name)
        keep = m.t <= 0.5 + 1e-9
        data.write_csv(st / f"{name}.csv", data.Measurement(m.t[keep], m.theta[keep], m.force[keep],
                                                            metadata=m.metadata))
    cases["stribeck"] = st
    return cases


def summary(xs: list[float]) -> tuple[float, float]:
    return min(xs), statistics.median(xs)


def compare(label: str, runs: dict[str, list[dict]], key: str, figures: dict, name: str, goal: float | None) -> None:
    """Prints one case's line per tree and the ratio; fills ``figures``."""
    mine = runs["this"]
    lo, med = summary([r[key] for r in mine])
    cpu = min(r["cpu"] for r in mine)
    goal_txt = f" (goal <= {goal:g} s)" if goal else ""
    steps = f", {mine[0]['steps']:,} MuJoCo steps" if "steps" in mine[0] else ""
    print(f"{label}, this tree: min {lo:.1f} s, median {med:.1f} s, CPU {cpu:.1f} s{steps}{goal_txt}; "
          f"found {mine[0]['effects'] or 'nothing'}, explained {mine[0]['explained']}")
    figures[f"{name}_min_s"] = {"value": lo, "text": f"{lo:.1f} s", "check": "timing"}
    figures[f"{name}_median_s"] = {"value": med, "text": f"{med:.1f} s", "check": "timing"}
    figures[f"{name}_cpu_s"] = {"value": cpu, "text": f"{cpu:.1f} s", "check": "timing"}
    if "steps" in mine[0]:
        figures[f"{name}_steps"] = {"value": mine[0]["steps"], "text": f"{mine[0]['steps']:,}", "check": "timing"}
    base = runs.get("baseline")
    if not base:
        return
    blo, bmed = summary([r[key] for r in base])
    bcpu = min(r["cpu"] for r in base)
    cut = f", its time budget ran out in {sum(bool(r.get('cut')) for r in base)} of {len(base)}" if "cut" in base[0] else ""
    bsteps = f", {base[0]['steps']:,} MuJoCo steps" if "steps" in base[0] else ""
    print(f"{label}, baseline:  min {blo:.1f} s, median {bmed:.1f} s, CPU {bcpu:.1f} s{bsteps}; "
          f"found {base[0]['effects'] or 'nothing'}, explained {base[0]['explained']}{cut}")
    ratio, ratio_med, ratio_cpu = blo / lo, bmed / med, bcpu / cpu
    work = f", MuJoCo steps {base[0]['steps'] / mine[0]['steps']:.1f}x fewer" if "steps" in mine[0] else ""
    print(f"{label}: this tree {ratio:.1f}x faster (minimums; medians {ratio_med:.1f}x, CPU {ratio_cpu:.1f}x){work}")
    figures[f"baseline_{name}_min_s"] = {"value": blo, "text": f"{blo:.1f} s", "check": "timing"}
    figures[f"baseline_{name}_median_s"] = {"value": bmed, "text": f"{bmed:.1f} s", "check": "timing"}
    figures[f"{name}_speedup"] = {"value": ratio, "text": f"{ratio:.1f}×", "check": "timing"}
    figures[f"{name}_cpu_speedup"] = {"value": ratio_cpu, "text": f"{ratio_cpu:.1f}×", "check": "timing"}
    if "steps" in mine[0]:
        r = base[0]["steps"] / mine[0]["steps"]
        figures[f"{name}_steps_ratio"] = {"value": r, "text": f"{r:.1f}×", "check": "timing"}


def profile(trees: dict[str, Path], folder: Path, label: str, name: str, figures: dict) -> None:
    """Prints where the work of one diagnosis goes, per tree (shares of the MuJoCo steps
    and of the CPU time by stage); fills ``figures``."""
    print(f"where the work goes, {label} (share of the MuJoCo steps / of the CPU time):")
    got = {}
    for t, tree in trees.items():
        out = subprocess.run([sys.executable, "-c", PROFILE, str(folder)], check=True, capture_output=True,
                             text=True, env=env_of(tree), cwd=str(folder))
        got[t] = json.loads(out.stdout.strip().splitlines()[-1])
    stages = list(dict.fromkeys(k for g in got.values() for k in (*g["steps"], *g["cpu"])))
    for stage in stages:
        cells = []
        for t, g in got.items():
            ts, tc = sum(g["steps"].values()), sum(g["cpu"].values())
            st, c = g["steps"].get(stage, 0) / ts, g["cpu"].get(stage, 0.0) / tc
            cells.append(f"{t} {100 * st:4.1f} % / {100 * c:4.1f} %")
            key = f"profile_{name}_{t}_{stage.split(' (')[0].replace(' ', '_').replace(chr(39), '')}"
            figures[key + "_steps_share"] = {"value": st, "text": f"{100 * st:.0f} %", "check": "timing"}
            figures[key + "_cpu_share"] = {"value": c, "text": f"{100 * c:.0f} %", "check": "timing"}
        print(f"    {stage}: " + "; ".join(cells))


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


def square_chirp(folder: Path) -> None:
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
    print(f"square + chirp, coulomb_friction@motor_pivot:level=0.0006 hidden, end to end with default options: "
          f"{wall:.1f} s, found {[e['spec'] for e in j['effects']] or 'nothing'}, "
          f"RMSE {j['rmse_after_deg']:.4f} deg (noise {j['noise_deg']:.4f} deg), explained {j['explained']}, "
          f"{j['work']['mujoco_steps']:,} MuJoCo steps")


def run(args, figures: dict) -> None:
    print(f"machine: {machine()}")
    print(f"date: {time.strftime('%Y-%m-%d %H:%M')}")
    trees = {"this": ROOT}
    if args.baseline:
        trees["baseline"] = Path(args.baseline).resolve()
        print(f"baseline: {trees['baseline']}")
    with tempfile.TemporaryDirectory() as folder:
        cases = write_cases(Path(folder))
        for name, label, fn, key in (("demo_e2e", f"platform-sim diagnose validation/data ({len(dg.catalogue())} "
                                      "candidates), end to end", lambda tree: end_to_end(tree, DEMO), "wall"),
                                     ("demo", "library, demo set (1 hidden effect)",
                                      lambda tree: library(tree, cases["demo"]), "wall"),
                                     ("two", "library, two-effect set (payload + coulomb_friction@column_pivot)",
                                      lambda tree: library(tree, cases["two"]), "wall"),
                                     ("stribeck", f"library, {STRIBECK} (analytic, 5 runs)",
                                      lambda tree: library(tree, cases["stribeck"]), "wall")):
            runs = {t: [] for t in trees}
            for _ in range(args.repeat):
                for t, tree in trees.items():  # alternating: a change of load hits both
                    runs[t].append(fn(tree))
            compare(label, runs, key, figures, name, GOALS.get(name))
        profile(trees, cases["demo"], "demo set", "demo", figures)
    if args.skip_extra:
        return
    one_fit(dg.prepare(data.read_dataset(DEMO)), 2e-4, 1e-3)
    with tempfile.TemporaryDirectory() as folder:
        big_file(Path(folder))
    with tempfile.TemporaryDirectory() as folder:
        square_chirp(Path(folder))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", metavar="PATH", help="a checkout of another commit to time against")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each case per tree (default 3)")
    ap.add_argument("--skip-extra", action="store_true", help="only items 1 and 2")
    ap.add_argument("--save", action="store_true", help="write validation/quotes/bench_diagnose.json")
    args = ap.parse_args()
    buf = io.StringIO()

    class Tee(io.TextIOBase):
        def write(self, s):
            sys.__stdout__.write(s)
            sys.__stdout__.flush()
            return buf.write(s)

    figures: dict = {}
    load, date = quotes.load_average(), time.strftime("%Y-%m-%d")
    with contextlib.redirect_stdout(Tee()):
        run(args, figures)
    figures["load"] = {"value": load, "text": f"{load:.2f}", "check": "timing"}
    if args.save:
        lines = buf.getvalue().splitlines()
        quoted = quotes.block([ln for ln in lines if not ln.startswith(" ")], "timing")["text"]
        # The docs quote the table's figures; the others are kept for the record.
        shown = {q.key for f in quotes.markdown_files() for q in quotes.quotes_in(f) if q.source == "bench_diagnose"}
        figs = {k: quotes.figure(v["value"], v["text"], v["check"],
                                 None if k in shown else "a figure of the record, beside those docs/diagnose.md tabulates")
                for k, v in figures.items()}
        figs["output"] = quotes.figure(lines, quoted, "timing")
        quotes.write("bench_diagnose", SOURCE, figs, machine=quotes.this_machine(), date=date, load=load)


if __name__ == "__main__":
    main()
