"""``platform-sim stabilize`` end to end: files, keys, metrics against their definitions,
and bad input (one line, exit 2, nothing written)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from platform_sim.stabilize import metrics as metrics_mod

PITCH = "pitch_sine:amp_deg=1,freq_hz=2"
KEYS = ("base_rate_rms_dps", "platform_rate_rms_dps", "attenuation_rate", "platform_angle_rms_deg",
        "blur_px_p95", "force_rms_n", "force_peak_n", "saturated_fraction")


@pytest.fixture(scope="module")
def lqr_run(tmp_path_factory):
    from platform_sim.cli import main

    out = tmp_path_factory.mktemp("stab") / "lqr"
    code = main(["stabilize", "--disturbance", PITCH, "--controller", "lqr", "--sensor", "ideal",
                 "--t-end", "1", "--out", str(out)])
    assert code == 0
    return out


def _trajectory(folder):
    data = np.genfromtxt(folder / "trajectory.csv", delimiter=",", names=True)
    assert data.dtype.names == ("t", "psi", "theta", "phi", "phi_dot", "force")
    return data


def test_outputs_and_keys(lqr_run):
    names = {p.name for p in lqr_run.iterdir()}
    assert {"trajectory.csv", "metrics.json", "report.md", "angles.png", "force.png", "blur.png"} <= names
    m = json.loads((lqr_run / "metrics.json").read_text())
    for key in KEYS:
        assert key in m
    c = m["controller"]
    assert (c["name"], c["control_rate_hz"], c["force_limit_n"]) == ("lqr", 1000.0, 2.0)
    assert len(c["K"]) == 4 and {"q_angle", "q_rate", "q_integral", "r"} <= set(c)
    tr = _trajectory(lqr_run)
    assert tr["t"].size == 1000  # one row per control period
    np.testing.assert_allclose(np.diff(tr["t"]), 1e-3, rtol=1e-9)
    np.testing.assert_allclose(tr["phi"], tr["theta"] + tr["psi"], atol=1e-9)


def test_metrics_follow_their_definitions(lqr_run):
    m = json.loads((lqr_run / "metrics.json").read_text())
    tr = _trajectory(lqr_run)
    # The base's rate RMS of A sin(2πft) over whole periods is A 2πf / √2 (the driven
    # base follows the prescribed ψ̇ to about 1e-5 relative).
    assert m["base_rate_rms_dps"] == pytest.approx(1.0 * 2 * math.pi * 2 / math.sqrt(2), rel=1e-4)
    rate = math.degrees(math.sqrt(np.mean(tr["phi_dot"] ** 2)))
    assert m["platform_rate_rms_dps"] == pytest.approx(rate, rel=1e-6)
    assert m["attenuation_rate"] == pytest.approx(rate / m["base_rate_rms_dps"], rel=1e-6)
    assert m["force_peak_n"] == pytest.approx(np.abs(tr["force"]).max(), rel=1e-8)
    steady = m["steady"]
    # The steady window: from 0.25 s over whole periods of the 2 Hz pitch (0.5 s) whose
    # exposures end within the run: [0.25, 0.75) of a 1 s run.
    assert (steady["from_s"], steady["to_s"]) == pytest.approx((0.25, 0.75), abs=1e-12)
    late = (tr["t"] >= steady["from_s"] - 1e-9) & (tr["t"] < steady["to_s"] - 1e-9)
    assert steady["platform_rate_rms_dps"] == pytest.approx(math.degrees(math.sqrt(np.mean(tr["phi_dot"][late] ** 2))),
                                                            rel=1e-6)
    assert steady["base_rate_rms_dps"] == pytest.approx(1.0 * 2 * math.pi * 2 / math.sqrt(2), rel=1e-4)
    # Over 1 s the start (the camera starts with the base's rate) weighs in the whole-run RMS.
    assert steady["attenuation_rate"] < m["attenuation_rate"]


def test_goal_pitch_2hz_with_the_default_sensor(cli, tmp_path):
    """§9 goal: for a 1° 2 Hz pitch, inertial-rate attenuation ≤ 0.05 within the force
    limit, with the default sensor model and 1 kHz control (default 2 s run), over the
    steady window (issue 19, item 4); the gyro's noise then sets the camera's rate
    (≈ 0.010). Over the whole of this short run the figure is about 0.05: at t = 0 the
    camera turns with the base (§9), and that first 10 ms holds most of the run's
    squared rate."""
    code, _, err = cli("stabilize", "--disturbance", PITCH, "--controller", "lqr", "--out", tmp_path / "goal")
    assert code == 0, err
    m = json.loads((tmp_path / "goal" / "metrics.json").read_text())
    assert m["steady"]["attenuation_rate"] <= 0.02
    assert m["saturated_fraction"] == 0 and m["force_peak_n"] < 2.0
    tr = _trajectory(tmp_path / "goal")
    square = tr["phi_dot"] ** 2
    assert square[tr["t"] < 0.01].sum() > 0.8 * square.sum()


def test_hold_applies_the_holding_force(cli, tmp_path):
    code, out, err = cli("stabilize", "--disturbance", PITCH, "--controller", "hold", "--sensor", "ideal",
                         "--t-end", "0.3", "--out", tmp_path / "hold")
    assert code == 0, err
    tr = _trajectory(tmp_path / "hold")
    m = json.loads((tmp_path / "hold" / "metrics.json").read_text())
    np.testing.assert_allclose(tr["force"], m["controller"]["holding_force_n"], rtol=0, atol=1e-11)
    assert m["controller"]["holding_force_n"] == pytest.approx(-0.066491, abs=1e-6)  # DERIVATION.md §8, θ* = 0


def test_blur_of_a_constant_rate():
    """φ turning at ω sweeps f tan(ω · 10 ms) pixels in every frame."""
    t = np.arange(0, 1.0 + 1e-9, 1e-3)
    w = 0.05
    blur = metrics_mod.frame_blur(t, w * t)
    assert blur.px.size == 30  # frames at j/30 s whose exposure ends by 1 s
    np.testing.assert_allclose(blur.px, 600 * math.tan(w * 0.01), rtol=1e-9)


def test_gyro_at_its_own_rate():
    """A 500 Hz gyro under a 1 kHz loop: the controller reads each sample twice, a period
    of extra delay every other sample. The default LQR, which takes two extra periods,
    hardly notices (the camera's rate within 5 %, no saturation); designed without the
    weight on its command's change (r_delta = 0), which takes none, it fights the stale
    samples: the camera's rate triples and the force saturates in a third of the run
    (docs/stabilize.md, "Sensors", quotes it)."""
    from platform_sim.stabilize import bench

    runs = {}
    for name, gyro, gains in (("fast", None, {}), ("slow", 500.0, {}), ("fast0", None, {"r_delta": 0.0}),
                              ("slow0", 500.0, {"r_delta": 0.0})):
        r = bench.run(bench.Settings(disturbances=("pitch_sine:amp_deg=1,freq_hz=10",), controller="lqr", t_end=0.5,
                                     gyro_rate=gyro, gains=gains))
        runs[name] = bench.metrics_json(r)
    rate = {k: m["steady"]["platform_rate_rms_dps"] for k, m in runs.items()}
    assert runs["slow"]["sensor"]["gyro_rate_hz"] == 500.0
    assert rate["slow"] == pytest.approx(rate["fast"], rel=0.05) and runs["slow"]["saturated_fraction"] == 0
    assert rate["slow0"] > 3 * rate["fast0"]
    assert runs["slow0"]["saturated_fraction"] > 0.3 > 0.01 > runs["fast0"]["saturated_fraction"]


def test_same_seed_same_outputs(cli, tmp_path):
    args = ("stabilize", "--disturbance", "gait", "--controller", "pid", "--t-end", "0.3")
    assert cli(*args, "--out", tmp_path / "a")[0] == 0
    assert cli(*args, "--out", tmp_path / "b")[0] == 0
    assert (tmp_path / "a" / "trajectory.csv").read_bytes() == (tmp_path / "b" / "trajectory.csv").read_bytes()
    assert cli(*args, "--seed", "3", "--out", tmp_path / "c")[0] == 0
    assert (tmp_path / "a" / "trajectory.csv").read_bytes() != (tmp_path / "c" / "trajectory.csv").read_bytes()


BAD = [
    (["--disturbance", "wobble:amp_deg=1", "--controller", "lqr"], "unknown disturbance"),
    (["--disturbance", "pitch_sine:amp_deg=1,freq_hz=-1", "--controller", "lqr"], "freq_hz must be >= 0"),
    (["--disturbance", PITCH, "--controller", "bangbang"], "invalid choice"),
    (["--disturbance", PITCH, "--controller", "lqr", "--gain", "kp=3"], "unknown parameter 'kp'"),
    (["--disturbance", PITCH, "--controller", "lqr", "--force-limit", "0"], "force limit"),
    (["--disturbance", PITCH, "--controller", "lqr", "--physics-step", "3e-4"], "whole number of physics steps"),
    (["--disturbance", PITCH, "--controller", "lqr", "--physics-step", "2e-3"], "up to 0.001"),
    (["--disturbance", PITCH, "--controller", "lqr", "--t-end", "nan"], "finite"),
    (["--disturbance", PITCH, "--controller", "lqr", "--theta-ref-deg", "40"], "working range"),
    (["--disturbance", PITCH, "--controller", "lqr", "--effect", "sensor_bias:offset=0.01"], "measurement"),
    (["--disturbance", PITCH, "--controller", "lqr", "--effect", "nonsense:x=1"], "unknown effect"),
    (["--disturbance", PITCH, "--controller", "lqr", "--effect", "load_friction@column_pivot:arm=4e-4"],
     "which the closed-loop bench does not run"),
    (["--controller", "lqr"], "--disturbance"),
    (["--disturbance", PITCH, "--controller", "lqr", "--gyro-rate", "300"], "divided by a whole number"),
    (["--disturbance", PITCH, "--controller", "hold", "--base-imu"], "hold has no feedforward"),
    (["--disturbance", PITCH, "--controller", "lqr", "--encoder-rate", "300"], "encoder rate 300 Hz"),
    (["--disturbance", PITCH, "--controller", "lqr", "--follow", "--accelerometer"], "choose one"),
    # issue 18, findings 10, 11, 15, 16, 20
    (["--disturbance", PITCH, "--controller", "lqr", "--gain", "q_angle=1e300"], "no stabilizing gain"),
    (["--disturbance", PITCH, "--controller", "lqr", "--seed", "-1"], "--seed must be a whole number"),
    (["--disturbance", PITCH, "--controller", "lqr", "--seed", "1.5"], "expected a whole number"),
    (["--disturbance", "gait", "--controller", "lqr", "--control-rate", "10000", "--t-end", "120"], "physics steps"),
    (["--disturbance", PITCH, "--controller", "lqr", "--control-rate", "0.5"], "holds 1 control periods"),
    (["--disturbance", PITCH, "--controller", "lqr", "--t-end", "0.0005"], "holds 0.5 control periods"),
    (["--disturbance", PITCH, "--controller", "lqr", "--gyro-rate", "0"], "--gyro-rate must be a positive"),
    (["--disturbance", PITCH, "--controller", "lqr", "--encoder-rate", "0"], "--encoder-rate must be a positive"),
    (["--disturbance", PITCH, "--controller", "lqr", "--force-limit", "1e9"], "force limit"),
]


@pytest.mark.parametrize("args, message", BAD, ids=[m for _, m in BAD])
def test_bad_input_one_line_exit_2(cli, tmp_path, args, message):
    out = tmp_path / "out"
    code, _, err = cli("stabilize", *args, "--out", out)
    assert code == 2
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_plant_effect_changes_the_plant_not_the_design(cli, tmp_path):
    args = ("stabilize", "--disturbance", PITCH, "--controller", "hold", "--sensor", "ideal", "--t-end", "0.1")
    assert cli(*args, "--out", tmp_path / "nominal")[0] == 0
    assert cli(*args, "--effect", "payload:mass=0.015,x=0.012,y=0.005", "--out", tmp_path / "payload")[0] == 0
    a, b = _trajectory(tmp_path / "nominal"), _trajectory(tmp_path / "payload")
    np.testing.assert_array_equal(a["force"], b["force"])  # the same F* (designed on the nominal model)
    assert np.abs(a["theta"] - b["theta"]).max() > 1e-4  # a heavier platform moves differently


DIAGNOSIS = {
    "effects": [
        {"name": "payload", "where": None, "params": {"mass": 0.015, "x": 0.012, "y": 0.005},
         "stderr": {"mass": 0.003, "x": 0.001, "y": 0.001}, "delta_bic": -50.0},
        {"name": "sensor_bias", "where": None, "params": {"offset": 0.001}, "stderr": {"offset": 1e-4}, "delta_bic": -5.0},
    ],
    "rmse_before_deg": 1.0, "rmse_after_deg": 0.1, "noise_deg": 0.1, "candidates": [],
}


def test_monte_carlo_over_the_diagnosis_intervals(cli, tmp_path):
    diag = tmp_path / "diagnosis.json"
    diag.write_text(json.dumps(DIAGNOSIS))
    code, out, err = cli("stabilize", "--disturbance", PITCH, "--controller", "lqr", "--sensor", "ideal", "--t-end", "0.3",
                         "--monte-carlo", "6", "--diagnosis", diag, "--out", tmp_path / "mc")
    assert code == 0, err
    assert "stabilize: monte carlo: plants 1 to 6 of 6 done\n" in err  # progress on stderr
    assert (tmp_path / "mc" / "montecarlo.png").is_file()
    mc = json.loads((tmp_path / "mc" / "metrics.json").read_text())["monte_carlo"]
    assert mc["n"] == 6 and len(mc["plants"]) == 6 and mc["unstable"] == 0 and mc["share_unstable"] == 0
    pm = mc["margins"]["phase_margin_deg"]
    assert pm["worst"] <= pm["p50"] and pm["n"] == 6  # a margin's worst is its smallest
    # The plant effects only (the sensor bias is a measurement effect); masses drawn around 15 g.
    masses = [float(p["effects"][0].split("mass=")[1].split(",")[0]) for p in mc["plants"]]
    assert all(len(p["effects"]) == 1 for p in mc["plants"]) and len(set(masses)) == 6
    assert 0.005 < min(masses) and max(masses) < 0.025
    s = mc["summary"]["platform_angle_rms_deg"]
    assert s["p5"] <= s["p50"] <= s["p95"] <= s["worst"]
    assert s["worst"] > s["p5"]  # the plants differ


def test_monte_carlo_results_do_not_depend_on_the_worker_processes(tmp_path, monkeypatch):
    """Batches of 3 plants: two worker processes (each batch on one thread) give the
    plants one process gives (the batches in rollout's threads), entry for entry."""
    from platform_sim.stabilize import bench, montecarlo

    diag = tmp_path / "diagnosis.json"
    diag.write_text(json.dumps(DIAGNOSIS))
    monkeypatch.setattr(montecarlo, "CHUNK", 3)
    s = bench.Settings(disturbances=(PITCH,), controller="lqr", t_end=0.1, monte_carlo=6, diagnosis=str(diag))
    runs = {}
    for processes in (1, 2):
        monkeypatch.setattr(montecarlo, "workers", lambda nbatch, p=processes: p)
        runs[processes] = bench.run(s).monte_carlo
    assert len(runs[1]["plants"]) == 6 and runs[1]["plants"] == runs[2]["plants"]


@pytest.mark.parametrize("extra, message", [
    (["--monte-carlo", "4"], "needs --diagnosis"),
    (["--diagnosis", "d.json"], "read by --monte-carlo N only"),
    (["--monte-carlo", "4", "--diagnosis", "/nonexistent/diagnosis.json"], "cannot read: no such diagnosis file"),
    (["--monte-carlo", "4", "--diagnosis", "/dev/zero"], "/dev/zero: is a character device, not a diagnosis file"),
    (["--monte-carlo", "0", "--diagnosis", "d.json"], "from 1 to 20000, got 0"),
    (["--monte-carlo", "1e12", "--diagnosis", "d.json"], "from 1 to 20000, got 1000000000000"),
    (["--monte-carlo", "20000", "--diagnosis", "d.json", "--t-end", "10"], "plant-steps"),
])
def test_bad_monte_carlo(cli, tmp_path, extra, message):
    code, _, err = cli("stabilize", "--disturbance", PITCH, "--controller", "lqr", *extra, "--out", tmp_path / "o")
    assert code == 2 and message in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_animation_of_the_moving_base(cli, tmp_path):
    """The GIF, its progress line; a later run into the same folder without --animate
    removes it (issue 18, finding 9) and leaves the user's own files."""
    from PIL import Image

    out = tmp_path / "anim"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    code, _, err = cli("stabilize", "--disturbance", "gait", "--controller", "hold", "--sensor", "ideal",
                       "--t-end", "0.2", "--animate", "--out", out)
    assert code == 0, err
    assert "stabilize: animation" in err
    with Image.open(out / "animation.gif") as im:
        # 0.2 s played 5× slower at 25 frame/s, both ends included (Pillow may merge identical frames).
        assert 2 <= im.n_frames <= 26
    code, _, err = cli("stabilize", "--disturbance", PITCH, "--controller", "lqr", "--t-end", "0.05", "--quiet",
                       "--out", out)
    assert code == 0 and err == ""
    assert not (out / "animation.gif").exists() and (out / "notes.txt").read_text() == "mine"
    assert (out / "bode.png").is_file()


@pytest.mark.parametrize("args, message", [
    (["--disturbance", "pitch_sine:amp_deg=60,freq_hz=5", "--controller", "lqr"], "outside the mechanism's range"),
    (["--disturbance", "pitch_chirp:amp_deg=1,f0_hz=0,f1_hz=1e9", "--controller", "pid"], "MuJoCo warned"),
])
def test_a_plant_that_leaves_its_range_is_a_failed_check(cli, tmp_path, args, message):
    """Issue 18, findings 2 and 3: θ beyond ±25° (the platform spinning round the column)
    or a MuJoCo warning (it resets the simulation) fails the run, exit 1; the outputs
    say so and the trajectory stops before the failure."""
    out = tmp_path / "o"
    code, _, err = cli("stabilize", *args, "--t-end", "0.3", "--quiet", "--out", out)
    assert code == 1 and err.startswith("check failed: the plant failed:") and message in err
    assert err.count("\n") == 1
    m = json.loads((out / "metrics.json").read_text())
    assert m["pass"] is False and message in m["failure"]
    tr = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True, ndmin=1)
    assert np.all(np.isfinite(tr["theta"])) and np.all(np.abs(tr["theta"]) <= math.radians(25))
    assert "Check failed" in (out / "report.md").read_text()


def test_monte_carlo_counts_the_plants_the_margins_say_are_unstable(cli, tmp_path):
    """Plants whose drawn actuator gain exceeds the design's gain margin are unstable (their
    own linear loop says so); those within it are not; the share is reported."""
    diag = tmp_path / "d.json"
    diag.write_text(json.dumps({"effects": [{"name": "actuator_gain", "where": None, "params": {"gain": 2.5},
                                             "stderr": {"gain": 0.5}}]}))
    code, _, err = cli("stabilize", "--disturbance", PITCH, "--controller", "lqr", "--sensor", "ideal", "--t-end", "0.1",
                       "--quiet", "--monte-carlo", "10", "--diagnosis", diag, "--out", tmp_path / "o")
    assert code == 0, err
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    gm, mc = m["design"]["margins"]["gain_margin"], m["monte_carlo"]
    gains = [float(p["effects"][0].split("gain=")[1]) for p in mc["plants"]]
    for g, p in zip(gains, mc["plants"]):
        if g > 0:
            assert p["unstable"] is (g > gm), (g, gm)
    assert 0 < mc["unstable"] < 10 and mc["share_unstable"] == mc["unstable"] / 10
