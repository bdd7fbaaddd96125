"""README's "Speed" quote of bench_baseline.py (validation/quotes/bench_baseline.json, written
by the script's ``--save``) and docs/spatial.md's of its spatial part (bench_spatial.json):
their saved fields agree with each other and meet the goals the script states. No timing is
asserted here: the figures are those of the saved runs.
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


@pytest.fixture(scope="module")
def saved_spatial() -> dict:
    return quotes.load("bench_spatial")["figures"]


def test_spatial_block_and_figures_are_the_saved_fields(bench, saved_spatial):
    f = saved_spatial["output"]["value"]
    lines = [template.format(**f) for template in bench.SPATIAL_LINES]
    assert saved_spatial["output"]["text"] == quotes.block(lines, "timing")["text"]
    for key in set(saved_spatial) - {"output"}:
        assert saved_spatial[key]["value"] == f[key], key


def test_spatial_saved_figures_agree_with_each_other(saved_spatial):
    f = saved_spatial["output"]["value"]
    assert f["ratio_cpu"] == pytest.approx(f["runner_cpu"] / f["bare_cpu"], rel=1e-9)
    assert f["ratio"] == pytest.approx(f["runner_wall"] / f["bare_wall"], rel=1e-9)
    assert f["validate_min"] <= f["validate_median"]
    assert f["nstep"] == round(0.3 / f["dt"]) + 1 and f["push_kept"] < f["push_stepped"] == f["nstep"]
    assert f["repeat"] >= 5


def test_spatial_saved_measurement_meets_the_goals(bench, saved_spatial):
    """The goals hold in CPU time (one core's speed whatever else runs; on an idle machine
    wall time agrees)."""
    f = saved_spatial["output"]["value"]
    assert f["sim_goal"] == bench.SPATIAL_SIM_GOAL and f["ratio_goal"] == bench.RATIO_GOAL
    assert f["runner_cpu"] >= bench.SPATIAL_SIM_GOAL and f["ratio_cpu"] >= bench.RATIO_GOAL
