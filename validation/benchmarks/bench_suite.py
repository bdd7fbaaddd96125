"""How long the test suites take: prints figures, asserts nothing.

Runs ``python -m pytest -q`` (the default suite) and, with ``--slow``, ``pytest -m slow``
in a fresh process from the repository's root, as a contributor runs them, and reports
each one's wall time, the CPU time of the process and its children, the tests run, and
the load average before it started (the suite is CPU-bound: on a busy machine its wall
time grows with the load, its CPU time much less), and its longest test (pytest's
``--durations``: setup, call and teardown together, so that a shared fixture's run counts
for the first test that needs it) and its longest diagnose test (one whose name says
``diagnose``: issue 16 wants every diagnose case within 30 s). ``--save`` writes the figures to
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
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--durations=0",
                           "--durations-min=1", *SUITES[name], *extra],
                          cwd=quotes.ROOT, env=dict(os.environ, MPLBACKEND="Agg"), text=True,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    wall = time.perf_counter() - start
    after = os.times()
    cpu = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    last = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else ""
    counts = {k: int(v) for v, k in re.findall(r"(\d+) (passed|failed|skipped|errors?|deselected)", last)}
    longest = _longest(proc.stdout)
    diag = {k: v for k, v in longest.items() if "diagnose" in k}
    top = max(longest.items(), key=lambda kv: kv[1], default=("", 0.0))
    top_diag = max(diag.items(), key=lambda kv: kv[1], default=("", 0.0))
    print(f"{name} suite: {last}")
    print(f"{name} suite: longest test {top[1]:.0f} s ({top[0]}); longest diagnose test {top_diag[1]:.0f} s "
          f"({top_diag[0]}); {sum(v > 30 for v in diag.values())} diagnose tests over 30 s")
    print(f"{name} suite: {wall / 60:.1f} min wall, {cpu / 60:.1f} min CPU (process and children), "
          f"load average {load:.2f} at the start; exit {proc.returncode}")
    return {"wall_min": round(wall / 60, 1), "cpu_min": round(cpu / 60, 1), "load": round(load, 2),
            "passed": counts.get("passed", 0), "failed": counts.get("failed", 0), "exit": proc.returncode,
            "longest_s": round(top[1], 1), "longest": top[0], "longest_diagnose_s": round(top_diag[1], 1),
            "longest_diagnose": top_diag[0], "diagnose_over_30_s": sum(v > 30 for v in diag.values())}


def _longest(output: str) -> dict[str, float]:
    """Test id → its setup + call + teardown [s], from pytest's ``--durations`` lines
    (those of at least one second)."""
    out: dict[str, float] = {}
    for secs, test in re.findall(r"^\s*([0-9.]+)s (?:setup|call|teardown)\s+(\S+)", output, re.M):
        out[test] = out.get(test, 0.0) + float(secs)
    return out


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
        figures[f"{name}_longest_diagnose"] = quotes.figure(r["longest_diagnose_s"], f"{r['longest_diagnose_s']:.0f} s",
                                                            "timing")
    quotes.write(SOURCE, COMMAND, figures, load=min(r["load"] for r in results.values()))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
