"""The figures quoted in docs/stabilize.md §4 come from `platform-sim stabilize`."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from platform_sim.stabilize import rejection

DOC = (Path(__file__).resolve().parents[1] / "docs" / "stabilize.md").read_text()


def _quoted(pattern: str) -> float:
    m = re.search(pattern, DOC)
    assert m, pattern
    return float(m.group(1))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from platform_sim.cli import main

    tmp = tmp_path_factory.mktemp("docs")
    out = {}
    for name, args in {
        "pitch": ("--disturbance", "pitch_sine:amp_deg=1,freq_hz=2", "--controller", "lqr"),
        "hold": ("--disturbance", "gait", "--controller", "hold"),
        "lqr": ("--disturbance", "gait", "--controller", "lqr"),
        "lqr5k": ("--disturbance", "gait", "--controller", "lqr", "--control-rate", "5000"),
        "pitch_acc": ("--disturbance", "pitch_sine:amp_deg=1,freq_hz=2", "--controller", "lqr", "--accelerometer"),
    }.items():
        assert main(["stabilize", *args, "--out", str(tmp / name)]) == 0
        out[name] = json.loads((tmp / name / "metrics.json").read_text())
    return out


def test_pitch_figures(runs):
    m = runs["pitch"]
    assert m["attenuation_rate"] == pytest.approx(_quoted(r"attenuation ([\d.]+) \(whole run"), abs=0.0005)
    assert m["steady"]["attenuation_rate"] == pytest.approx(_quoted(r"run; ([\d.]+) from 0.25 s"), abs=0.0005)
    assert m["force_peak_n"] == pytest.approx(_quoted(r"force peak ([\d.]+) N, never"), abs=0.005)
    assert m["saturated_fraction"] == 0 and m["attenuation_rate"] <= 0.05


def test_accelerometer_leak(runs):
    without, with_acc = (runs[n]["steady"]["platform_angle_rms_deg"] for n in ("pitch", "pitch_acc"))
    assert without == pytest.approx(_quoted(r"rises from ([\d.]+)° to"), abs=0.0005)
    assert with_acc == pytest.approx(_quoted(r"° to ([\d.]+)°, so short"), abs=0.0005)


def test_gait_figures(runs):
    hold, lqr, fast = runs["hold"]["blur_px_p95"], runs["lqr"]["blur_px_p95"], runs["lqr5k"]["blur_px_p95"]
    assert hold == pytest.approx(_quoted(r"`hold` \| blur p95 ([\d.]+) px"), abs=0.05)
    assert lqr == pytest.approx(_quoted(r"`lqr` \| blur p95 ([\d.]+) px"), abs=0.005)
    assert hold / lqr == pytest.approx(_quoted(r"px, ([\d.]+)× lower"), abs=0.05)
    assert fast == pytest.approx(_quoted(r"5000` \| blur p95 ([\d.]+) px"), abs=0.005)
    assert hold / lqr >= 5 and fast <= 1.0
    # The frames that start at a footfall stay above the floor (docs: "2.0 px, above the floor").
    assert runs["lqr"]["blur_px_max"] == pytest.approx(_quoted(r"1 kHz is ([\d.]+) px, above"), abs=0.05)
    assert runs["lqr"]["blur_px_max"] >= rejection.impact_blur_floor(1000.0)


@pytest.mark.parametrize("rate, label", [(1000.0, "1 kHz"), (2000.0, "2 kHz"), (5000.0, "5 kHz")])
def test_blur_floor_quotes(rate, label):
    assert rejection.impact_blur_floor(rate) == pytest.approx(_quoted(rf"\| {label} \| ([\d.]+) px"), abs=0.005)
