"""Stability margins of the discrete loop with its delay (issue 19, item 2), against two
independent computations: python-control's ``stability_margins`` of the same discrete
loop, and the closed-loop eigenvalues (at the gain margin's factor a pole sits on the
unit circle; the delay margin counts the extra periods of delay the loop takes)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from platform_sim.linearize import linearize
from platform_sim.stabilize import controllers, margins

RATE = 1000.0
CASES = [(name, bw) for name in ("lqr", "pid") for bw in (None, 200.0)]


def _loop(name, bw):
    return margins.loop(controllers.make(name, 0.0, RATE), linearize(0.0), bw)


@pytest.mark.parametrize("name, bw", CASES)
def test_margins_match_python_control(name, bw):
    """Gain and phase margin, their frequencies and |S|max as python-control finds them on
    the same discrete state-space loop (dt = 1 ms), to 1e-6 relative (the gain margin
    where python-control reports the same phase crossover: it skips one at Nyquist)."""
    control = pytest.importorskip("control")
    lp = _loop(name, bw)
    m = margins.margins(lp)
    sys = control.ss(lp.Phi, lp.Gam, lp.k[None, :], 0, dt=1 / RATE)
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(sys)
    assert m.phase_margin_deg == pytest.approx(pm, rel=1e-6)
    assert m.crossover_hz == pytest.approx(wgc / (2 * math.pi), rel=1e-6)
    assert m.s_max == pytest.approx(1 / sm, rel=1e-6)
    if m.phase_crossover_hz < RATE / 2:
        assert m.gain_margin == pytest.approx(gm, rel=1e-6)
        assert m.phase_crossover_hz == pytest.approx(wpc / (2 * math.pi), rel=1e-4)  # a shallow crossing
    assert m.stable and m.gain_margin > 1 and m.phase_margin_deg > 30


@pytest.mark.parametrize("name", ["lqr", "pid"])
def test_the_gain_margin_is_the_actuator_gain_the_plant_takes(name):
    """An actuator whose gain is 0.97 of the gain margin leaves the loop stable, 1.03 of it
    does not: the loop is broken where an actuator's gain acts (the law's memory of its
    last command is its own)."""
    from platform_sim import analytic

    ctrl = controllers.make(name, 0.0, RATE)
    gm = margins.margins(margins.loop(ctrl, linearize(0.0))).gain_margin
    for factor, stable in ((0.97, True), (1.03, False)):
        model = analytic.Model(actuator_gain=factor * gm)  # beyond the effect's plausible bound of 5 for the PID
        poles = margins.loop(ctrl, linearize(0.0, model)).closed_loop_poles
        assert bool(np.all(np.abs(poles) < 1)) is stable


@pytest.mark.parametrize("name, bw", CASES)
def test_gain_margin_puts_a_pole_on_the_unit_circle(name, bw):
    """With the loop gain raised by the gain margin, the closed loop Φ − Γ (g k) has a
    pole of modulus 1 at the phase crossover frequency; a little less gain keeps it
    stable, a little more does not."""
    lp = _loop(name, bw)
    m = margins.margins(lp)
    poles = np.linalg.eigvals(lp.Phi - lp.Gam @ (m.gain_margin * lp.k)[None, :])
    i = int(np.argmax(np.abs(poles)))
    assert abs(poles[i]) == pytest.approx(1.0, abs=1e-9)
    assert abs(np.angle(poles[i])) * RATE / (2 * math.pi) == pytest.approx(m.phase_crossover_hz, rel=1e-6)
    for factor, stable in ((0.99, True), (1.01, False)):
        p = np.linalg.eigvals(lp.Phi - lp.Gam @ (factor * m.gain_margin * lp.k)[None, :])
        assert bool(np.all(np.abs(p) < 1)) is stable


@pytest.mark.parametrize("name, bw", CASES)
def test_delay_margin_and_the_periods_of_delay_the_loop_takes(name, bw):
    """The PID takes floor(PM/ω_c in periods) more periods of delay and not one more; the
    LQR, whose law has a pole near z = −1 (a gain of about 18 at Nyquist), takes none,
    although its PM/ω_c is near two periods: extra_periods_tolerated says so."""
    lp = _loop(name, bw)
    m = margins.margins(lp)
    d = m.extra_periods_tolerated
    assert np.all(np.abs(margins.with_delay(lp, d)) < 1)
    assert np.any(np.abs(margins.with_delay(lp, d + 1)) > 1)
    if name == "pid":
        assert d == math.floor(m.delay_margin_periods)
    else:
        assert d == 0 and m.delay_margin_periods > 1 and abs(lp.gain_at(RATE / 2)) > 10


def test_margins_in_metrics_json_and_the_bode_figure(cli, tmp_path):
    """The command writes the design's margins (default sensors: the gyro's filter in the
    loop) and bode.png; hold has none."""
    out = tmp_path / "pid"
    code, _, err = cli("stabilize", "--disturbance", "pitch_sine:amp_deg=1,freq_hz=2", "--controller", "pid",
                       "--t-end", "0.05", "--out", out)
    assert code == 0, err
    d = json.loads((out / "metrics.json").read_text())["design"]
    direct = margins.margins(_loop("pid", 200.0))
    for key in ("gain_margin_db", "phase_margin_deg", "delay_margin_s", "s_max", "t_max", "crossover_hz"):
        assert d["margins"][key] == pytest.approx(getattr(direct, key), rel=1e-9), key
    assert "gyro" in d["margins_loop"] and (out / "bode.png").is_file()
    assert "| gain margin | phase margin | delay margin (PM/ωc) |" in (out / "report.md").read_text()
    code, _, _ = cli("stabilize", "--disturbance", "pitch_sine:amp_deg=1,freq_hz=2", "--controller", "hold",
                     "--t-end", "0.05", "--out", tmp_path / "hold")
    assert code == 0
    assert json.loads((tmp_path / "hold" / "metrics.json").read_text())["design"]["margins"] is None
