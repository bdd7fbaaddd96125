"""How long the test suites take: prints figures, asserts nothing.

Runs ``python -m pytest -q`` (the default suite) and, with ``--slow``, ``pytest -m slow``
in a fresh process from the repository's root, as a contributor runs them, and reports
each one's wall time, the CPU time of the process and its children, the tests run, and
the load average before it started (the suite is CPU-bound: on a busy machine its wall
time grows with the load, its CPU time much less). ``--save`` writes the figures to
``validation/quotes/bench_suite.json``, which README's "Quick start" quotes (``python
validation/quotes.py render``); a suite not run keeps its saved figures.

Usage: python validation/benchmarks/bench_suite.py [--slow] [--save] [-- PYTEST ARGS...]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import quotes  # noqa: E402  (validation/quotes.py: the quoted figures)

SOURCE = "bench_suite"
COMMAND = "python validation/benchmarks/bench_suite.py --slow --save"
SUITES = {"default": [], "slow": ["-m", "slow"]}


def run_suite(name: str, extra: list[str]) -> dict:
    """Runs one suite; returns its figures (minutes, counts, the load at its start)."""
    load = os.getloadavg()[0]
    before = os.times()
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *SUITES[name], *extra],
                          cwd=quotes.ROOT, env=dict(os.environ, MPLBACKEND="Agg"), text=True,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    wall = time.perf_counter() - start
    after = os.times()
    cpu = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    last = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else ""
    counts = {k: int(v) for v, k in re.findall(r"(\d+) (passed|failed|skipped|errors?|deselected)", last)}
    print(f"{name} suite: {last}")
    print(f"{name} suite: {wall / 60:.1f} min wall, {cpu / 60:.1f} min CPU (process and children), "
          f"load average {load:.2f} at the start; exit {proc.returncode}")
    return {"wall_min": round(wall / 60, 1), "cpu_min": round(cpu / 60, 1), "load": round(load, 2),
            "passed": counts.get("passed", 0), "failed": counts.get("failed", 0), "exit": proc.returncode}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--slow", action="store_true", help="run the slow suite too (long)")
    parser.add_argument("--save", action="store_true", help="write validation/quotes/bench_suite.json")
    parser.add_argument("pytest_args", nargs="*", help="more pytest arguments (after --)")
    args = parser.parse_args()
    results = {name: run_suite(name, args.pytest_args) for name in (["default", "slow"] if args.slow else ["default"])}
    if not args.save:
        return
    path = quotes.QUOTES / f"{SOURCE}.json"
    figures = json.loads(path.read_text())["figures"] if path.exists() else {}
    for name, r in results.items():
        figures[name] = quotes.figure(r, f"{r['wall_min']:g} min", "timing")
        figures[f"{name}_cpu"] = quotes.figure(r["cpu_min"], f"{r['cpu_min']:g} min", "timing")
        figures[f"{name}_load"] = quotes.figure(r["load"], f"{r['load']:g}", "timing")
    quotes.write(SOURCE, COMMAND, figures, load=min(r["load"] for r in results.values()))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
