"""validation/data/MANIFEST.md's figures, recomputed from the data and the models."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from platform_sim import analytic, data, mjcf, simulation
from platform_sim.params import PAPER
from platform_sim.reference import PUSH_FORCE, THETA_LIMIT

DEMO = Path(__file__).resolve().parents[1] / "validation" / "data"
TEXT = (DEMO / "MANIFEST.md").read_text(encoding="utf-8")
NOISE_DEG = 0.02
"""The sensor noise the manifest states (and manifest.json's command lines use)."""


def _num(s: str) -> float:
    return float(s.replace("−", "-"))


def _half_unit(s: str) -> float:
    """Half a unit of the last digit a figure is quoted to: 2.1 → 0.05."""
    decimals = len(s.split(".")[1]) if "." in s else 0
    return 0.5 * 10.0**-decimals + 1e-12


@pytest.fixture(scope="module")
def gaps() -> dict[str, tuple[float, float]]:
    """(RMSE, max) [deg] of each demo run against the unchanged MuJoCo model, over the
    samples where the unchanged run is still inside 25°."""
    model = mjcf.build_model()
    out = {}
    for m in data.read_dataset(DEMO):
        theta0 = math.copysign(THETA_LIMIT, -float(m.force[0]) if m.force[0] else -1.0)
        run = simulation.simulate(model, theta0, float(m.force[0]))
        inside = m.t <= run.t[-1]
        r = np.degrees(m.theta[inside] - np.interp(m.t[inside], run.t, run.theta))
        out[m.name] = (float(np.sqrt(np.mean(r**2))), float(np.max(np.abs(r))))
    return out


@pytest.mark.parametrize("m", data.read_dataset(DEMO), ids=lambda m: m.name)
def test_table_row(m):
    row = re.search(rf"\| `{m.name}.csv` \|[^|]*\| (\S+)° at rest \| (\S+) N \| (\d+) \(0 … ([0-9.]+) s\) \|", TEXT)
    assert row, m.name
    assert math.radians(_num(row[1])) == pytest.approx(m.theta[0], abs=math.radians(0.05))
    assert _num(row[2]) == pytest.approx(float(m.force[0]), abs=1e-12)
    assert int(row[3]) == m.n and float(row[4]) == pytest.approx(float(m.t[-1]), abs=5e-4)


def test_gap_to_the_unchanged_model(gaps):
    quoted = {name: v for v, name in re.findall(r"([0-9.]+)°\s+\((fall|push|pull)\)", TEXT)}
    assert set(quoted) == set(gaps)
    for name, value in quoted.items():
        assert gaps[name][0] == pytest.approx(_num(value), abs=_half_unit(value)), name
    (top,) = re.findall(r"by up to ([0-9.]+)°", TEXT)
    assert max(g[1] for g in gaps.values()) == pytest.approx(float(top), abs=_half_unit(top))
    lo, hi = map(float, re.search(r"RMSE of (\d+) to (\d+)\s+times the sensor noise", TEXT).groups())
    ratios = [g[0] / NOISE_DEG for g in gaps.values()]
    assert round(min(ratios)) == lo and round(max(ratios)) == hi


def test_torque_figures():
    """The friction level's share: gravity torque at −13° and the motor's torque over ±13°."""
    model = analytic.Model(PAPER)
    grav = re.search(r"gravity torque at −13° is ([0-9.]+) mN m", TEXT)[1]
    assert abs(float(analytic.terms(-THETA_LIMIT, model).dU)) * 1e3 == pytest.approx(float(grav), abs=0.05)
    lo, hi = re.search(r"0\.2 N gives ([0-9.]+)–([0-9.]+) mN m over ±13°", TEXT).groups()
    q = [abs(float(analytic.terms(th, model).Q_per_F)) * PUSH_FORCE * 1e3
         for th in np.linspace(-THETA_LIMIT, THETA_LIMIT, 27)]
    assert min(q) == pytest.approx(float(lo), abs=0.05) and max(q) == pytest.approx(float(hi), abs=0.05)
