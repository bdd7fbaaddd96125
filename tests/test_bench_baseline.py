"""README's "Speed" quote of bench_baseline.py (validation/quotes/bench_baseline.json, written
by the script's ``--save``): its saved fields agree with each other and meet the goals the
script states. No timing is asserted here: the figures are those of the saved run.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import quotes

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location(
        "bench_baseline", ROOT / "validation" / "benchmarks" / "bench_baseline.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def saved() -> dict:
    return quotes.load("bench_baseline")["figures"]["output"]


def test_quoted_block_is_the_saved_fields_as_the_script_prints_them(bench, saved):
    lines = [template.format(**saved["value"]) for template in bench.LINES]
    assert saved["text"] == quotes.block(lines, "timing")["text"]


def test_saved_figures_agree_with_each_other(saved):
    f = saved["value"]
    work = f["nstep"] * f["batch"]
    for who in ("runner", "bare"):
        assert f[f"{who}_min"] <= f[f"{who}_median"]
        assert f[f"{who}_sps"] == pytest.approx(work / f[f"{who}_min"], rel=1e-3)  # min to 3 decimals
    assert f["ratio"] == pytest.approx(f["bare_min"] / f["runner_min"], abs=2e-3)
    assert f["validate_min"] <= f["validate_median"]
    assert f["repeat"] >= 5 and f["bare_min"] >= 0.9  # long enough samples


def test_saved_measurement_meets_the_goals(bench, saved):
    f = saved["value"]
    assert f["ratio_goal"] == bench.RATIO_GOAL and f["validate_goal"] == bench.VALIDATE_GOAL_S
    assert f["ratio"] >= bench.RATIO_GOAL and f["validate_min"] <= bench.VALIDATE_GOAL_S
