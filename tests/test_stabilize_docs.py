"""The figures quoted in docs/stabilize.md §4 come from `platform-sim stabilize`."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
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
        "pitch_follow": ("--disturbance", "pitch_sine:amp_deg=1,freq_hz=2", "--controller", "lqr", "--follow"),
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


def test_follow_mode_quotes(runs):
    """The follow-mode figures: its cost at 2 Hz from the command, the drift bound and the
    leak from the first-order blend (the sensor tests check the blend against them)."""
    without, follow = (runs[n]["steady"]["attenuation_rate"] for n in ("pitch", "pitch_follow"))
    assert follow == pytest.approx(_quoted(r"from 0.25 s of ([\d.]+)\s+instead"), abs=0.0005)
    assert without == pytest.approx(_quoted(r"of [\d.]+\s+instead of ([\d.]+)\. The base IMU"), abs=0.0005)
    assert runs["pitch_follow"]["sensor"]["follow"] and not runs["pitch"]["sensor"]["follow"]
    bias, corner = math.radians(0.02), 0.05
    assert math.degrees(bias / (2 * math.pi * corner)) == pytest.approx(_quoted(r"bias·τ = ([\d.]+)°"), abs=0.0005)
    assert 0.02 * 20 == pytest.approx(_quoted(r"growing to ([\d.]+)° in 20 s"), abs=0.005)
    assert 100 * corner / 2.0 == pytest.approx(_quoted(r"([\d.]+) % at 2 Hz"), abs=0.05)
    # θ's mean over 9 to 10 s in the closed loop (test_follow_mode_keeps_the_mechanism_centred_in_the_closed_loop)
    t, tau = np.arange(9.0, 10.0, 1e-3), 1 / (2 * math.pi * corner)
    assert 0.02 * t.mean() == pytest.approx(_quoted(r"follow mode and −([\d.]+)°"), abs=0.005)
    assert 0.02 * tau * np.mean(1 - np.exp(-t / tau)) == pytest.approx(_quoted(r"10 s is −([\d.]+)° with"), abs=0.0005)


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


README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def _readme_section(title: str) -> str:
    start = README.index(f"## {title}\n")
    end = README.find("\n## ", start + 1)
    return README[start:] if end < 0 else README[start:end]


def test_readme_quotes_the_checked_figures():
    """README's bench section repeats docs/stabilize.md §4's table (checked above against the
    command) and the blur floors, which come from rejection.impact_blur_floor."""
    sec = _readme_section("The stabilization bench")
    rows = [ln for ln in sec.splitlines() if ln.startswith("| `") or ln.startswith("| pitch")]
    assert len(rows) == 4 and all(r in DOC for r in rows), rows
    for pattern, rate in ((r"at least\s+([\d.]+) px", 1000.0), (r"([\d.]+) px at 2 kHz", 2000.0),
                          (r"([\d.]+) px at 5 kHz", 5000.0)):
        (value,) = re.findall(pattern, sec)
        assert rejection.impact_blur_floor(rate) == pytest.approx(float(value), abs=0.005), pattern
    # The gait footfall of docs/conventions.md §9: I = 0.5 deg ringing at 25 Hz.
    (jump,) = re.findall(r"by ([\d.]+) rad/s at once", sec)
    assert math.radians(0.5) * 2 * math.pi * 25 == pytest.approx(float(jump), abs=0.005)
    (share,) = re.findall(r"such frames are ([\d.]+) % of all", sec)
    assert 100 * 2 / 30 == pytest.approx(float(share), abs=0.05)  # 2 footfalls a second on a frame start, 30 frames/s
    (fast,) = re.findall(r"LQR\s+reaches ([\d.]+) px", sec)
    assert f"5000` | blur p95 {fast} px" in DOC


def test_speed_quotes_are_the_saved_benchmark_output():
    """README and docs/stabilize.md quote bench_stabilize.py's saved output line for line."""
    saved = (Path(__file__).resolve().parents[1] / "validation" / "benchmarks" / "bench_stabilize.out.txt").read_text()
    assert saved.splitlines()[2].startswith("one plant, closed loop at 1 kHz:")
    for text in (DOC, _readme_section("Speed")):
        assert f"```text\n{saved}```" in text
