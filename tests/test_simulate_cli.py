"""``platform-sim simulate`` (docs/conventions.md §8) and the demo data set in validation/data/."""

from __future__ import annotations

import json
import math
import shlex
from pathlib import Path

import numpy as np
import pytest

from platform_sim import data, effects
from platform_sim import synthesis as sim
from platform_sim.sensor import Sensor

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "validation" / "data"


def _run(cli, tmp_path, *argv, name="m.csv"):
    out = tmp_path / name
    code, stdout, err = cli("simulate", *argv, "--out", out)
    assert code == 0, err
    return data.read_csv(out), out


@pytest.mark.parametrize("model", ["mujoco", "analytic"])
@pytest.mark.parametrize("argv,t_end,theta_deg", [
    # docs/conventions.md §4 (three-body, exact c2, friction on), given to 1e-6 deg.
    (("--theta0-deg", "-13", "--force", "0.2"), 0.1, 8.696694),
    (("--theta0-deg", "13", "--force", "-0.2"), 0.1, -7.099081),
    (("--theta0-deg", "-13"), 0.05, -10.937497),
    (("--theta0-deg", "-13", "--force", "0.2", "--no-gravity"), 0.1, -0.044520),
])
def test_reference_values(cli, tmp_path, model, argv, t_end, theta_deg):
    m, _ = _run(cli, tmp_path, "--model", model, *argv, "--t-end", str(t_end))
    assert m.t[-1] == pytest.approx(t_end, abs=1e-12) and m.n == round(t_end * 1000) + 1
    assert math.degrees(m.theta[-1]) == pytest.approx(theta_deg, abs=1e-6)


def test_one_body_model_is_the_paper_s_approximation(cli, tmp_path):
    three, _ = _run(cli, tmp_path, "--model", "analytic", "--theta0-deg", "-13", "--force", "0.2", name="a.csv")
    one, _ = _run(cli, tmp_path, "--model", "analytic-1body", "--theta0-deg", "-13", "--force", "0.2", name="b.csv")
    n = min(three.n, one.n)
    assert np.degrees(np.max(np.abs(three.theta[:n] - one.theta[:n]))) > 1.0  # Fig. 7: far apart


def test_runs_until_25_degrees_without_t_end(cli, tmp_path):
    m, _ = _run(cli, tmp_path, "--theta0-deg", "-13", "--force", "0.2")
    assert np.all(np.abs(m.theta) <= math.radians(25)) and math.degrees(m.theta[-1]) > 24.5


def test_effects_agree_between_the_models(cli, tmp_path):
    argv = ("--theta0-deg", "13", "--force", "-0.2", "--effect", "actuator_lag:tau=0.005",
            "--effect", "coulomb_friction@shaft_pin:level=2e-4")
    mj, _ = _run(cli, tmp_path, "--model", "mujoco", *argv, name="a.csv")
    an, _ = _run(cli, tmp_path, "--model", "analytic", *argv, name="b.csv")
    assert mj.n == an.n and np.degrees(np.max(np.abs(mj.theta - an.theta))) <= 1e-4


def test_repeated_effects_are_all_applied(cli, tmp_path):
    specs = ["payload:mass=0.02,x=0,y=0.01", "base_tilt:angle=0.02"]
    m, _ = _run(cli, tmp_path, "--theta0-deg", "-13", *sum((["--effect", s] for s in specs), []))
    fx = [effects.parse_effect(s) for s in specs]
    both = sim.make_measurement("mujoco", math.radians(-13), effects=fx)
    one = sim.make_measurement("mujoco", math.radians(-13), effects=fx[:1])
    np.testing.assert_array_equal(m.theta, both.theta)
    n = min(one.n, both.n)
    assert np.degrees(np.max(np.abs(one.theta[:n] - both.theta[:n]))) > 0.5


def test_metadata_and_notes_reproduce_the_file(cli, tmp_path):
    argv = ["--model", "mujoco", "--theta0-deg", "-13", "--force", "0.2", "--effect",
            "coulomb_friction@column_pivot:level=3e-4", "--noise-deg", "0.02", "--quantum-deg", "0.005",
            "--seed", "5"]
    m, out = _run(cli, tmp_path, *argv, name="push_1.csv")
    assert m.name == "push_1" and m.gravity == 9.81 and np.all(m.force == 0.2)
    command, effect_line = m.metadata["notes"].split("\n")
    assert effect_line == "effects: coulomb_friction@column_pivot:level=0.0003"
    again = shlex.split(command.removeprefix("command: "))
    assert again[:2] == ["platform-sim", "simulate"] and again[-2:] == ["--out", str(out)]
    again[-1] = str(tmp_path / "again.csv")
    code, _, err = cli(*again[1:])
    assert code == 0, err
    assert (tmp_path / "again.csv").read_bytes().replace(b"again.csv", b"push_1.csv").replace(
        b"# name: again", b"# name: push_1") == out.read_bytes()


def test_gravity_metadata_and_name(cli, tmp_path):
    m, _ = _run(cli, tmp_path, "--theta0-deg", "-13", "--force", "0.2", "--no-gravity", "--name", "push_g0")
    assert m.name == "push_g0" and m.gravity == 0.0


def test_hidden_effects_leave_no_trace(cli, tmp_path):
    _, out = _run(cli, tmp_path, "--theta0-deg", "-13", "--effect", "actuator_offset:force=0.01", "--hide-effects")
    text = out.read_text()
    assert "actuator" not in text and "offset" not in text and "--effect" not in text
    assert "withheld" in data.read_csv(out).metadata["notes"]


def test_seed_noise_quantization_and_rate(cli, tmp_path):
    # A load that makes the platform swing about an equilibrium, inside ±25° for 1 s.
    base = ("--theta0-deg", "-13", "--effect", "payload:mass=0.02,x=0.01,y=0.01", "--t-end", "1.0")
    clean, _ = _run(cli, tmp_path, *base, name="clean.csv")
    assert np.degrees(np.ptp(clean.theta)) > 10 and np.all(np.abs(clean.theta) < math.radians(25))
    noisy = [_run(cli, tmp_path, *base, "--noise-deg", "0.02", "--seed", s, "--name", "n", name=f"n{k}.csv")[1]
             for k, s in enumerate(("1", "1", "2"))]
    assert noisy[0].read_bytes() == noisy[1].read_bytes().replace(b"n1.csv", b"n0.csv")
    assert not np.array_equal(data.read_csv(noisy[0]).theta, data.read_csv(noisy[2]).theta)
    resid = data.read_csv(noisy[0]).theta - clean.theta
    assert np.degrees(np.std(resid)) == pytest.approx(0.02, rel=0.1)
    assert abs(np.degrees(np.mean(resid))) < 4 * 0.02 / math.sqrt(resid.size)
    q, _ = _run(cli, tmp_path, *base, "--quantum-deg", "0.005", name="q.csv")
    steps = np.degrees(q.theta) / 0.005
    np.testing.assert_allclose(steps, np.round(steps), rtol=0, atol=1e-6)
    assert np.degrees(np.max(np.abs(q.theta - clean.theta))) <= 0.0025 + 1e-12
    slow, _ = _run(cli, tmp_path, *base, "--rate", "250", name="slow.csv")
    assert slow.n == 251 and np.allclose(np.diff(slow.t), 0.004, rtol=1e-9)
    np.testing.assert_allclose(slow.theta, clean.theta[::4], rtol=0, atol=1e-15)


def test_sensor_bias_shifts_theta0(cli, tmp_path):
    m, _ = _run(cli, tmp_path, "--theta0-deg", "-13", "--effect", "sensor_bias:offset=0.01", "--t-end", "0.01")
    assert m.theta[0] == pytest.approx(math.radians(-13) + 0.01, abs=1e-15)


@pytest.mark.parametrize("argv,message", [
    (["--theta0-deg", "0", "--effect", "stiction:level=1"],
     "error: bad effect 'stiction:level=1': unknown effect 'stiction' (known: coulomb_friction, viscous_friction, "
     "payload, actuator_gain, actuator_offset, actuator_lag, sensor_bias, base_tilt, end_stop, stribeck_friction, "
     "joint_stiffness, sensor_scale, sensor_delay, load_friction)"),
    (["--theta0-deg", "-13", "--payload", "mass=0.05,x=0"],
     "error: --payload 'mass=0.05,x=0': load 1 'mass=0.05,x=0': missing parameter(s) y"),
    (["--theta0-deg", "0", "--effect", "coulomb_friction@elbow:level=1e-4"],
     "error: bad effect 'coulomb_friction@elbow:level=1e-4': effect coulomb_friction: unknown joint 'elbow' "
     "(one of column_pivot, motor_pivot, shaft_slide, shaft_pin)"),
    (["--theta0-deg", "0", "--effect", "viscous_friction@motor_pivot:c=1e-4"],
     "error: bad effect 'viscous_friction@motor_pivot:c=1e-4': unknown parameter 'c' (known: coef)"),
    (["--theta0-deg", "0", "--effect", "payload:mass=0.01,x=0.01"],
     "error: bad effect 'payload:mass=0.01,x=0.01': effect payload: missing parameter(s) y"),
    (["--theta0-deg", "0", "--effect", "payload:mass=-0.01,x=0,y=0"],
     "error: bad effect 'payload:mass=-0.01,x=0,y=0': effect payload: mass = -0.01 kg is not physical "
     "(need >= 0 and <= 1)"),
    (["--theta0-deg", "0", "--effect", "actuator_lag:tau=0"],
     "error: bad effect 'actuator_lag:tau=0': effect actuator_lag: tau = 0 s is not physical (need > 0 and <= 0.5)"),
    (["--theta0-deg", "0", "--effect", "coulomb_friction@column_pivot:level=-1e-4"],
     "error: bad effect 'coulomb_friction@column_pivot:level=-1e-4': effect coulomb_friction: level = -0.0001 N m "
     "is not physical (need >= 0 and <= 0.02)"),
    (["--theta0-deg", "0", "--effect", "actuator_lag:tau=0.01", "--effect", "actuator_lag:tau=0.02"],
     "error: effect actuator_lag given twice (one first-order lag only)"),
    (["--theta0-deg", "-13", "--effect", "end_stop@column_pivot:lower=-0.1,upper=0.1"],
     "error: effect end_stop@column_pivot:lower=-0.1,upper=0.1: theta0 = -13 deg is not between the stops "
     "(-5.72958, 5.72958) deg"),
    (["--theta0-deg", "30"], "error: --theta0-deg 30: the run ends at |theta| = 25 deg; start inside it or give --t-end"),
    (["--theta0-deg", "nan"], "error: --theta0-deg must be a finite angle, got nan"),
    # Finding 17: a 300° pose was written (the loop's closed form is periodic in θ).
    (["--model", "analytic", "--theta0-deg", "300", "--t-end", "0.1"],
     "error: --theta0-deg 300: no pose of the mechanism (|theta| <= 90 deg: the platform would lie past vertical)"),
    (["--theta0-deg", "-13", "--force", "0.2", "--t-end", "0.5"],
     "error: the run leaves the mechanism's reach |theta| <= 90 deg at t = 0.22..."),  # (theta = 90.0x deg, ...)
    (["--theta0-deg", "0", "--t-end", "-1"], "error: --t-end must be > 0 and <= 60 s, got -1.0"),
    (["--theta0-deg", "0", "--rate", "0"], "error: sample rate must be > 0 and <= 10000 Hz, got 0.0"),
    (["--theta0-deg", "0", "--noise-deg", "-0.1"], "error: sensor noise must be a finite number >= 0 deg, got -0.1"),
    (["--theta0-deg", "0", "--seed", "-3"], "error: --seed must be >= 0, got -3"),
    (["--theta0-deg", "0", "--t-end", "1", "--rate", "5"],
     "error: the run gives only 6 samples at 5 Hz (need 10): raise --rate or --t-end"),
    # argparse's own wording varies between Python versions: a prefix ("...") is checked.
    (["--theta0-deg", "0", "--model", "lumped"], "error: platform-sim simulate: argument --model: invalid choice: ..."),
    (["--force", "0.2"], "error: platform-sim simulate: the following arguments are required: --theta0-deg"),
])
def test_bad_arguments_exit_2_with_one_line_and_write_nothing(cli, tmp_path, argv, message):
    out = tmp_path / "sub" / "m.csv"
    code, stdout, err = cli("simulate", *argv, "--out", out)
    assert code == 2
    if message.endswith("..."):
        assert err.startswith(message[:-3])
    else:
        assert err.strip() == message
    assert err.count("\n") == 1 and not out.exists()


def test_out_must_not_be_a_folder(cli, tmp_path):
    code, _, err = cli("simulate", "--theta0-deg", "0", "--out", tmp_path)
    assert code == 2 and err.strip() == f"error: --out {str(tmp_path)!r} is a folder; give a file name"


def test_library_sensor_matches_the_command(cli, tmp_path):
    m, _ = _run(cli, tmp_path, "--theta0-deg", "-13", "--noise-deg", "0.02", "--quantum-deg", "0.005", "--seed", "9")
    lib = sim.make_measurement("mujoco", math.radians(-13), sensor=Sensor.from_degrees(1000, 0.02, 0.005, 9))
    np.testing.assert_array_equal(m.theta, lib.theta)


# ---------------------------------------------------------------------------------------
# the demo data set


def _manifest():
    return json.loads((DEMO / "manifest.json").read_text())


def test_demo_data_set_is_what_its_manifest_says(tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location("regenerate", DEMO / "regenerate.py")
    regen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(regen)
    assert regen.main(["--out", str(tmp_path)]) == 0
    manifest = _manifest()
    assert sorted(manifest["files"]) == sorted(p.name for p in DEMO.glob("*.csv")) == ["fall.csv", "pull.csv", "push.csv"]
    markdown = (DEMO / "MANIFEST.md").read_text()
    for name, line in manifest["files"].items():
        assert (tmp_path / name).read_bytes() == (DEMO / name).read_bytes(), name
        assert line in markdown
        assert "--noise-deg 0.02 --quantum-deg 0.005" in line and "--rate 1000" in line
        for hidden in manifest["hidden_effects"]:
            assert f"--effect {hidden}" in line


def test_demo_data_set_hides_its_effect_and_loads():
    ds = data.read_dataset(DEMO)
    assert data.names(ds) == ["fall", "pull", "push"]
    hidden = {effects.parse_effect(s).name for s in _manifest()["hidden_effects"]}
    for m in ds:
        text = m.path.read_text()
        assert not any(h in text for h in hidden) and "column_pivot" not in text
        assert m.gravity == 9.81 and m.rate == pytest.approx(1000, rel=1e-9) and m.n >= 100


def test_a_known_load_is_applied_and_stated_a_hidden_one_is_not(cli, tmp_path):
    """--payload is the effect payload (the same run) and is written to the file's
    # payload: metadata; --effect payload: with --hide-effects leaves no trace."""
    from platform_sim import data

    load = "mass=0.05,x=0.0,y=0.01"
    for name, extra in (("known", ["--payload", load]), ("hidden", ["--effect", f"payload:{load}", "--hide-effects"])):
        code, _, err = cli("simulate", "--model", "analytic", "--theta0-deg", "-13", "--t-end", "0.05", *extra,
                           "--out", tmp_path / f"{name}.csv")
        assert code == 0, err
    known, hidden = (data.read_csv(tmp_path / f"{n}.csv") for n in ("known", "hidden"))
    assert known.metadata["payload"] == load and "payload" not in hidden.metadata
    assert [dict(e.values) for e in known.payloads] == [{"mass": 0.05, "x": 0.0, "y": 0.01}]
    assert (known.theta == hidden.theta).all() and "payload" not in (tmp_path / "hidden.csv").read_text()
