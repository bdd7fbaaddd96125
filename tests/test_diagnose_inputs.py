"""Inputs as real rigs produce them (issue 11, item 4): runs that start moving (θ̇(0)
fitted per run), wild samples set aside, irregular sample times.

Unit tests of the two criteria (diagnose/outliers.py, diagnose/start.py) and of the
moving start state; end-to-end, blind cases: data made by MuJoCo with
coulomb_friction@column_pivot hidden, given the fault of a real log, then diagnosed
(tests/inputs_cases.py makes them). The end-to-end cases each take about a minute on the
2-core machine: the spikes case is in the default suite, the others are ``-m slow``.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache

import numpy as np
import pytest

import inputs_cases as ic
from platform_sim import PAPER, mjcf, simulation
from platform_sim import diagnose as dg
from platform_sim import effects as fx
from platform_sim.diagnose import outliers, start
from platform_sim.diagnose.noise import run_sigma
from platform_sim.diagnose.problem import Problem
from platform_sim.diagnose.report import write
from platform_sim.diagnose.rollouts import start_state
from platform_sim.diagnose.updated_model import REPLAY_TOL

SIGMA = math.radians(ic.NOISE_DEG)
PARAM_TOL = 0.05
"""The hidden friction level is recovered within 5 % (the demo's is within 0.1 %)."""


def smooth_run(n: int = 2000, seed: int = 0, rate: float = 1000.0) -> tuple[np.ndarray, np.ndarray]:
    """A swing (0.2 rad at 3 rad/s: |θ̈| up to 1.8 rad/s²) with 0.02° of noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    return t, 0.2 * np.sin(3 * t) + SIGMA * rng.normal(size=n)


# ---------------------------------------------------------------------------------------
# the outlier criterion


@pytest.mark.parametrize("jitter", [False, True], ids=["even", "jitter_and_drops"])
def test_injected_spikes_are_found_and_nothing_else(jitter):
    t, theta = smooth_run(3000, seed=1)
    if jitter:  # ±0.2 ms jitter, 20 % of the samples dropped
        rng = np.random.default_rng(2)
        t = t + np.concatenate([[0.0], rng.uniform(-2e-4, 2e-4, t.size - 1)])
        keep = np.concatenate([[True], rng.random(t.size - 1) >= 0.2])
        t, theta = t[keep], theta[keep]
    # single spikes anywhere: at both ends, two 2 samples apart, and one of 12 σ
    spikes = {0: 2.0, 400: -2.0, 402: 2.0, 1000: 0.5, 1500: 12 * ic.NOISE_DEG, t.size - 1: -2.0}
    bad = theta.copy()
    for i, size in spikes.items():
        bad[i] += math.radians(size)
    assert outliers.find_outliers(t, bad).tolist() == sorted(spikes)


def test_clean_noise_gives_no_outlier_at_the_stated_rate():
    # The criterion's false alarm is 4e-10 per interior sample for Gaussian noise (both
    # departures beyond 5 robust sd, correlation 0.4; see outliers.py), 6e-7 at the 4
    # samples at each end: in 400,000 samples (quantized like the rig's) 0.005 expected.
    found = 0
    for seed in range(8):
        t, theta = smooth_run(50_000, seed=seed)
        theta = np.round(theta / math.radians(ic.QUANTUM_DEG)) * math.radians(ic.QUANTUM_DEG)
        found += outliers.find_outliers(t, theta).size
    assert found == 0


def test_the_departures_have_the_stated_spread_and_correlation():
    t, theta = smooth_run(50_000, seed=3)
    eb, ea = outliers.departures(t, theta, np.zeros(t.size, dtype=bool))
    ok = np.isfinite(eb) & np.isfinite(ea)
    # line through 4 samples extrapolated one step: var = σ² (1 + 1/4 + 2.5²/5) = 2.5 σ²;
    # the two sides share the sample's own noise: correlation 1 / 2.5 = 0.4
    assert np.std(eb[ok]) == pytest.approx(math.sqrt(2.5) * SIGMA, rel=0.02)
    assert np.corrcoef(eb[ok], ea[ok])[0, 1] == pytest.approx(0.4, abs=0.02)


def test_an_end_stop_impact_and_stick_slip_are_kept():
    # A fall into a stop at +5°: the platform hits it at ~3.5 rad/s and bounces back at
    # up to 1.7 rad/s, θ̇ reversing within one sample. The line through the samples
    # before the corner misses it by more than the threshold (a one-sided test would set
    # the impact aside); the line from the other side does not. And a run with dry
    # friction that sticks. Real dynamics, no wild sample among them.
    stop = fx.parse_effect("end_stop@column_pivot:lower=-0.45,upper=0.0873")
    m = ic.make_measurement("mujoco", math.radians(-13.0), 0.0, effects=[stop], sensor=ic.sensor(4), t_end=0.6)
    v = np.diff(m.theta) / np.diff(m.t)
    assert v.max() > 3.0 and v.min() < -1.0  # it did hit and bounce
    eb, _ = outliers.departures(m.t, m.theta, np.zeros(m.n, dtype=bool))
    assert np.nanmax(np.abs(eb)) > outliers.THRESHOLD * outliers.robust_scale(eb)
    assert outliers.find_outliers(m.t, m.theta).size == 0
    stick = fx.parse_effect("coulomb_friction@column_pivot:level=0.01")
    m = ic.make_measurement("mujoco", math.radians(-13.0), 0.2, effects=[stick], sensor=ic.sensor(5), t_end=0.6)
    assert outliers.find_outliers(m.t, m.theta).size == 0


def test_noise_estimate_leaves_the_wild_samples_out():
    t, theta = smooth_run(1700, seed=6)
    bad = theta.copy()
    idx = np.arange(50, 1700, 170)  # ten 2° spikes in 1,700 samples
    bad[idx] += math.radians(2.0)
    found = outliers.find_outliers(t, bad)
    assert found.tolist() == idx.tolist()
    assert run_sigma(t, bad, found) == pytest.approx(SIGMA, rel=0.06)
    assert run_sigma(t, bad) > run_sigma(t, bad, found)  # the spikes' windows do count otherwise


# ---------------------------------------------------------------------------------------
# which runs start moving


@pytest.mark.parametrize("effect", [None, "actuator_lag:tau=0.0125", "sensor_delay:delay=0.005",
                                    "stribeck_friction@column_pivot:static=6e-4,kinetic=3e-4,speed=0.1"])
def test_runs_from_rest_are_not_taken_for_moving(effect):
    # A lag or a delay starts a run late, which a slope-free cubic would read as a run
    # moving backwards at 5-23 °/s; the start-from-rest model with a late start does not.
    effs = [] if effect is None else [fx.parse_effect(effect)]
    for m in ic.standard(seed=10, effects=effs):
        s = start.start_speed(m.t, m.theta, m.force, [], run_sigma(m.t, m.theta))
        assert s.guess is None and s.z < start.Z_MOVING / 2, (m.name, s)


@pytest.mark.parametrize("speed_deg", [10.0, 20.0, 40.0])
def test_a_cut_run_is_moving_and_its_speed_estimated(speed_deg):
    cut, _, v0 = ic.cut_fall(speed_deg, seed=11)
    s = start.start_speed(cut.t, cut.theta, cut.force, [], run_sigma(cut.t, cut.theta))
    assert s.guess is not None
    assert abs(s.estimate - v0) < 3 * s.stderr
    assert s.stderr < math.radians(2.0)  # 50 ms at 1 kHz, 0.02° of noise


def test_a_force_change_in_the_first_samples_leaves_the_run_at_rest():
    # The command changes after 5 samples: fewer than MIN_SAMPLES before it, no verdict
    # on θ̇(0) can be drawn, and the run is simulated from rest.
    cut, _, _ = ic.cut_fall(20.0, seed=12)
    force = np.where(cut.t > 0.0045, 0.2, 0.0)
    s = start.start_speed(cut.t, cut.theta, force, [], SIGMA)
    assert s.guess is None and s.window == 0.0


def test_the_moving_start_state_is_on_the_loop_and_at_the_rate():
    # The state from start_state: θ̇ as asked, the loop's velocity constraint met (the
    # loop gap stays closed as the run moves), and θ̇0 = 0 the state from rest exactly.
    model = mjcf.build_model(PAPER)
    th0, v0 = math.radians(-13.0), 0.4
    state = start_state(model, th0, v0, PAPER)
    (run,) = simulation.rollout_batch(model, state[None], [np.zeros(200)], 200, nthread=1)
    assert run.dtheta[0] == pytest.approx(v0, rel=1e-12)
    assert np.max(run.loop_gap) < 1e-9
    assert run.theta[50] > th0 + 0.9 * v0 * run.t[50]  # it moves at once
    np.testing.assert_array_equal(start_state(model, th0, 0.0, PAPER), simulation.initial_state(model, th0, PAPER))


def test_problem_counts_theta_dot0_only_for_moving_runs_and_no_outliers():
    cut, _, _ = ic.cut_fall(20.0, seed=13)
    spiky, where = ic.with_spikes(ic.standard(seed=13)[1:], count=3, seed=13)
    series = dg.prepare([cut, *spiky])
    assert [s.theta_dot0_guess is not None for s in series] == [True, False, False]
    assert [s.outliers.tolist() for s in series[1:]] == [w.tolist() for w in where]
    sim = dg.Simulator(series, nthread=1)
    try:
        pb = Problem(sim, [], SIGMA, 1e-3)
        assert pb.k == 3 + 1 and pb.labels[-1] == "theta_dot0[fall_cut]"
        assert pb.n == sum(s.n for s in series) - 3
        z = pb.to_z([], [float(s.theta[0]) for s in series])
        assert pb.theta_dot0(z) == [series[0].theta_dot0_guess, 0.0, 0.0]
        assert pb.residuals(z).shape == (pb.n,)
    finally:
        sim.close()
    # a candidate is also tried from the moving run's first samples (see screening)
    th0, dot0 = start.first_samples_start(series, [1.0, 2.0, 3.0], [0.5, 0.0, 0.0])
    assert th0 == [series[0].start.theta0, 2.0, 3.0] and dot0 == [series[0].theta_dot0_guess, 0.0, 0.0]
    assert abs(series[0].start.theta0 - cut.theta[0]) < 3 * SIGMA
    assert start.first_samples_start(series[1:], [2.0, 3.0], []) is None


# ---------------------------------------------------------------------------------------
# blind cases, end to end


@lru_cache(maxsize=None)
def diagnosed(case: str):
    """(diagnosis, what the case hid) for one blind case."""
    if case == "moving":
        cut, th0, v0 = ic.cut_fall(20.0)
        return dg.diagnose([cut, *ic.standard()[1:]]), {"theta0": th0, "theta_dot0": v0}
    if case == "encoder":  # by the analytic model, an independent one
        return dg.diagnose(ic.standard(model="analytic", noise_deg=ic.ENCODER[0], quantum_deg=ic.ENCODER[1])), {}
    if case == "spikes":
        ms, where = ic.with_spikes(ic.standard())
        return dg.diagnose(ms), {"outliers": [w.tolist() for w in where]}
    return dg.diagnose(ic.irregular()), {}


def check_named_and_explained(d: dg.Diagnosis) -> None:
    true = ic.hidden()
    assert [(e.name, e.where) for e in d.effects] == [(true.name, true.where)], d.verdict()
    assert d.effects[0].values["level"] == pytest.approx(true.values["level"], rel=PARAM_TOL)
    assert d.explained, d.verdict()


def test_spikes_are_set_aside_and_the_effect_is_named_and_explained(tmp_path):
    d, hid = diagnosed("spikes")
    check_named_and_explained(d)
    j = write(d, tmp_path, render=False)
    assert [r["outliers"] for r in j["runs"]] == hid["outliers"]
    assert sum(map(len, hid["outliers"])) == 10
    # the RMSE after is at the noise over the samples kept
    assert j["rmse_after_deg"] < 1.2 * j["noise_deg"]
    on_disk = json.loads((tmp_path / "diagnosis.json").read_text())
    assert on_disk["runs"] == j["runs"]


@pytest.mark.slow
def test_a_run_that_starts_moving_gets_its_theta_dot0_and_the_effect_is_named(tmp_path):
    d, hid = diagnosed("moving")
    check_named_and_explained(d)
    j = write(d, tmp_path, render=False)
    runs = j["runs"]
    assert runs[0]["theta_dot0"] == pytest.approx(hid["theta_dot0"], rel=0.02)
    assert runs[0]["theta0"] == pytest.approx(hid["theta0"], abs=3 * SIGMA)
    assert [r["theta_dot0"] for r in runs[1:]] == [0.0, 0.0]  # from rest, exactly
    assert j["updated_model_replay_max_abs_rad"] <= REPLAY_TOL  # the replay starts moving too


@pytest.mark.slow
def test_irregular_sample_times_are_diagnosed():
    d, _ = diagnosed("irregular")
    check_named_and_explained(d)
    assert d.noise.sigma == pytest.approx(math.hypot(SIGMA, math.radians(ic.QUANTUM_DEG) / math.sqrt(12)), rel=0.1)
    assert all(len(o) == 0 for o in d.outliers)


@pytest.mark.slow
def test_a_coarse_encoder_is_diagnosed():
    """A 12-bit encoder: σ̂ counts the quantum's error (the MAD alone came out 43 % low,
    and the true model failed the 1.5 × noise test)."""
    d, _ = diagnosed("encoder")
    check_named_and_explained(d)
    assert d.noise.sigma == pytest.approx(math.radians(math.hypot(ic.ENCODER[0], ic.ENCODER[1] / math.sqrt(12))),
                                          rel=0.1)
    assert "quantized" in d.noise.method


def test_runs_with_different_gravity_are_each_diagnosed_with_their_own(cli, tmp_path):
    """Issue 18, finding 18: a run's ``# gravity:`` is part of that run's model in the
    fits and in the replay of platform_updated.xml (which once took the first run's and
    failed with exit 1 after the whole fit): a fall at 9.81 and one at 1.62 m/s², made by
    the analytic model, leave the baseline at the noise, and the file replays both. The
    report says what each run's model adds, and that the second log's time (from 5 s) was
    shifted."""
    from platform_sim import data
    from platform_sim.sensor import Sensor
    from platform_sim.synthesis import make_measurement

    folder = tmp_path / "data"
    folder.mkdir()
    for k, g in enumerate((9.81, 1.62)):
        m = make_measurement("analytic", math.radians(-13.0), t_end=0.4, base=PAPER.replace(g=g),
                             sensor=Sensor.from_degrees(1000.0, ic.NOISE_DEG, 0.0, k), name=f"g{k}")
        if k == 1:  # and a log cut from a longer one: its time starts at 5 s
            m = data.Measurement(m.t + 5.0, m.theta, m.force, metadata=m.metadata)
        rows = "".join(f"{t!r},{th!r},{f!r}\n" for t, th, f in zip(m.t.tolist(), m.theta.tolist(), m.force.tolist()))
        (folder / f"g{k}.csv").write_text("".join(f"# {key}: {v}\n" for key, v in m.metadata.items() if key != "notes")
                                          + "t,theta,force\n" + rows)
    code, _, err = cli("diagnose", folder, "--out", tmp_path / "out", "--max-effects", "0", "--no-render", "--quiet")
    assert code == 0, err
    j = json.loads((tmp_path / "out" / "diagnosis.json").read_text())
    assert [r["gravity"] for r in j["runs"]] == [9.81, 1.62]
    assert j["updated_model_replay"]["passed"] and j["updated_model_replay_max_abs_rad"] <= REPLAY_TOL
    assert all(r["rmse_before_deg"] <= 1.2 * ic.NOISE_DEG for r in j["runs"]), j["runs"]
    assert "platform_sim_runs" in (tmp_path / "out" / "platform_updated.xml").read_text()
    report = (tmp_path / "out" / "report.md").read_text()
    assert "- g1: gravity 1.62 m/s²" in report and "g1.csv: its time starts at 5 s" in report
