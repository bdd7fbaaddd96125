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
    """Phase margin, crossover and |S|max as python-control's ``stability_margins`` finds
    them on the same discrete state-space loop (dt = 1 ms), to 1e-6 relative; the gain
    margin as python-control evaluates that loop at our phase crossover: real, negative
    and of modulus 1 / gain margin, to 1e-6. (``stability_margins``' own search for the
    phase crossover is ill-conditioned for the LQR's shallow one: its gain margin moved by
    2.4e-4 relative under OpenBLAS's Haswell kernel, and under SandyBridge and Prescott it
    returned another crossover with a gain margin of 0.46, where ours is the same under
    every kernel and puts a closed-loop pole on the unit circle to 1e-9,
    test_gain_margin_puts_a_pole_on_the_unit_circle.)"""
    control = pytest.importorskip("control")
    lp = _loop(name, bw)
    m = margins.margins(lp)
    sys = control.ss(lp.Phi, lp.Gam, lp.k[None, :], 0, dt=1 / RATE)
    _, pm, sm, _, wgc, _ = control.stability_margins(sys)
    assert m.phase_margin_deg == pytest.approx(pm, rel=1e-6)
    assert m.crossover_hz == pytest.approx(wgc / (2 * math.pi), rel=1e-6)
    assert m.s_max == pytest.approx(1 / sm, rel=1e-6)
    if m.phase_crossover_hz < RATE / 2:
        loop_gain = complex(sys(np.exp(2j * math.pi * m.phase_crossover_hz / RATE)))
        assert loop_gain.real < 0 and abs(loop_gain.imag) <= 1e-6 * abs(loop_gain)
        assert m.gain_margin == pytest.approx(1 / abs(loop_gain), rel=1e-6)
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
    """The default laws take floor(PM/ω_c in periods) more periods of delay and not one
    more (the closed loop's eigenvalues with the delay added)."""
    lp = _loop(name, bw)
    m = margins.margins(lp)
    d = m.extra_periods_tolerated
    assert np.all(np.abs(margins.with_delay(lp, d)) < 1)
    assert np.any(np.abs(margins.with_delay(lp, d + 1)) > 1)
    assert d == math.floor(m.delay_margin_periods) >= 1


def test_without_the_change_weight_the_lqr_takes_no_extra_period():
    """Designed without the weight on its command's change, the LQR answers each sample by
    nearly undoing its last command (K's last entry > 1: the law has a pole beyond z = −1),
    its loop gain is about 8 at Nyquist, and it takes no extra period of delay although
    its PM/ω_c exceeds one period: the count from the eigenvalues sees what PM/ω_c does
    not."""
    ctrl = controllers.make("lqr", 0.0, RATE, r_delta=0.0)
    lp = margins.loop(ctrl, linearize(0.0), 200.0)
    m = margins.margins(lp)
    assert ctrl.gains["K"][3] > 1 and abs(lp.gain_at(RATE / 2)) > 5
    assert m.extra_periods_tolerated == 0 and m.delay_margin_periods > 1


@pytest.mark.parametrize("theta_deg", [-20.0, 0.0, 12.0])
@pytest.mark.parametrize("bw", [None, 200.0])
def test_the_default_lqr_has_the_margins_a_controls_engineer_signs_off(theta_deg, bw):
    """At 1 kHz over the working range, with and without the gyro's filter: GM ≥ 6 dB,
    PM ≥ 45°, |S|max ≤ 2, at least one extra period of delay, and a loop gain below 1 at
    Nyquist (the law's own pole −K₃ well inside the unit circle)."""
    th = math.radians(theta_deg)
    ctrl = controllers.make("lqr", th, RATE)
    lp = margins.loop(ctrl, linearize(th), bw)
    m = margins.margins(lp)
    assert m.gain_margin_db >= 6 and m.phase_margin_deg >= 45 and m.s_max <= 2
    assert m.extra_periods_tolerated >= 1
    assert abs(lp.gain_at(RATE / 2)) < 1 and abs(ctrl.gains["K"][3]) < 0.5


def test_the_change_weight_is_the_lqr_of_python_control_with_a_cross_term():
    """design_lqr's cost Σ ξᵀQξ + r δF² + r_delta (δF − δF_prev)² is python-control's
    dlqr with Q + r_delta e₄e₄ᵀ, R = r + r_delta and the cross term N = −r_delta e₄."""
    control = pytest.importorskip("control")
    w = controllers.LQR_WEIGHTS
    Phi, Gam = controllers.loop_matrices(linearize(0.0), RATE)
    e4 = np.eye(4)[:, 3:]
    Q = np.diag([w["q_angle"], w["q_rate"], w["q_integral"], 0.0]) + w["r_delta"] * e4 @ e4.T
    K, _, _ = control.dlqr(Phi, Gam, Q, np.array([[w["r"] + w["r_delta"]]]), -w["r_delta"] * e4)
    np.testing.assert_allclose(controllers.make("lqr", 0.0, RATE).gains["K"], np.asarray(K)[0], rtol=1e-6)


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
