"""The spatial platform through the commands: ``simulate``, ``render`` and ``linearize``
with ``--model spatial`` (docs/conventions.md §8, §10)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from platform_sim import render
from platform_sim.spatial import analytic, experiments, runfiles
from platform_sim.spatial.linearize import linearize

GL_OK, GL_REASON = render.available()
needs_gl = pytest.mark.skipif(not GL_OK, reason=f"no offscreen OpenGL here: {GL_REASON}")
SQUARE = "square:amp=0.05,freq_hz=10,offset=0.11"


def _simulate(cli, tmp_path, *argv, name="s.csv"):
    out = tmp_path / name
    code, stdout, err = cli("simulate", *argv, "--out", out)
    assert code == 0, err
    return runfiles.read_csv(out)


def test_simulate_spatial_runs_a_standard_experiment(cli, tmp_path):
    """simulate --model spatial with the hold forces from roll 10° is hold_roll10: the same
    rows as the standard experiment's MuJoCo run."""
    run = _simulate(cli, tmp_path, "--model", "spatial", "--roll-deg", "10", *["--leg-force", "hold"] * 3)
    ref = experiments.run_mujoco(experiments.standard("hold_roll10"))
    rows = ref.rows(1e-3)
    assert len(run.t) == len(rows) == 301
    np.testing.assert_allclose(np.degrees(run.euler), rows[:, 1:4], rtol=0, atol=1e-9)
    np.testing.assert_allclose(run.S, rows[:, 4:], rtol=0, atol=1e-14)


def test_simulate_spatial_models_agree_under_a_force_profile(cli, tmp_path):
    argv = ("--pitch-deg", "-6", "--leg-force", "hold", "--leg-force", SQUARE, "--leg-force", "0.1",
            "--t-end", "0.1", "--rate", "500")
    mj = _simulate(cli, tmp_path, "--model", "spatial", *argv, name="a.csv")
    an = _simulate(cli, tmp_path, "--model", "spatial-analytic", *argv, name="b.csv")
    assert len(mj.t) == len(an.t) == 51 and mj.t[1] == pytest.approx(2e-3)
    assert np.max(runfiles.euler_deg_close(np.degrees(mj.euler), np.degrees(an.euler))) <= 1e-4
    assert "square" in mj.meta["forces"]


@pytest.mark.parametrize("rate, step", [(4000, 2.5e-4), (3000, 1 / 3000), (400, 2.5e-3 / 3)])
def test_simulate_spatial_steps_mujoco_to_divide_the_sample_period(cli, tmp_path, rate, step):
    """Above 1 kHz, or at a period that is no whole number of milliseconds, MuJoCo steps at
    the largest step below 1 ms that divides the period; the run still agrees with the
    analytic model within the validation's 1e-4°."""
    from platform_sim.spatial.runs import sampled_timestep

    assert sampled_timestep(1 / rate, 1e-3) == pytest.approx(step, rel=1e-12)
    argv = ("--pitch-deg", "-6", "--leg-force", "hold", "--leg-force", SQUARE, "--leg-force", "0.1",
            "--t-end", "0.05", "--rate", str(rate))
    mj = _simulate(cli, tmp_path, "--model", "spatial", *argv, name="a.csv")
    an = _simulate(cli, tmp_path, "--model", "spatial-analytic", *argv, name="b.csv")
    assert len(mj.t) == len(an.t) == math.floor(0.05 * rate + 1e-9) + 1
    np.testing.assert_allclose(np.diff(mj.t), 1 / rate, rtol=0, atol=1.01e-6)  # t is written to the µs
    assert np.max(runfiles.euler_deg_close(np.degrees(mj.euler), np.degrees(an.euler))) <= 1e-4


def test_simulate_spatial_stops_as_section_10_says(cli, tmp_path):
    run = _simulate(cli, tmp_path, "--model", "spatial-analytic")  # F = 0 from home: yaw runs off
    assert abs(np.degrees(run.euler[-1, 2])) < 30 < abs(np.degrees(run.euler[-1, 2])) + 1
    assert "yaw" in run.meta["stop"]


@pytest.mark.parametrize("argv, message", [
    (["--model", "spatial", "--theta0-deg", "3"], "--theta0-deg is an option of the planar models"),
    (["--model", "spatial", "--leg-force", "0.1"], "give it three times"),
    (["--model", "spatial", "--rate", "0"], "--rate must be a positive number"),
    (["--model", "spatial", *["--leg-force", "wobble:x=1"] * 3], "--leg-force for leg 0"),
    (["--model", "spatial", "--roll-deg", "120"], "--roll-deg must be a finite angle"),
    (["--model", "spatial", "--t-end", "1e9"], "--t-end must be in"),
    (["--roll-deg", "3", "--theta0-deg", "1"], "options of the spatial models"),
    (["--model", "spatial", "--leg-force", "1e11", *["--leg-force", "0"] * 2],
     "MuJoCo warned: Nan, Inf or huge value in CTRL"),
])
def test_simulate_spatial_bad_input(cli, tmp_path, argv, message):
    code, _, err = cli("simulate", *argv, "--out", tmp_path / "x.csv")
    assert code == 2 and message in err and err.count("\n") == 1
    assert not (tmp_path / "x.csv").exists()


def test_linearize_spatial_about_home(cli):
    code, out, _ = cli("linearize", "--model", "spatial", "--json")
    assert code == 0
    d = json.loads(out)
    ss = linearize()
    np.testing.assert_allclose(d["A"], ss.A, rtol=1e-12)
    assert d["yaw_rate"] > 0 and d["tilt_stable"] and not d["yaw_stable"]
    np.testing.assert_allclose(d["F_star"], experiments.holding_force(), rtol=1e-12)
    # B = M⁻¹ J_Sᵀ (exact); A's stiffness column against a finite difference of ω̇ in yaw.
    T = analytic.terms(np.eye(3), np.zeros(3))
    np.testing.assert_allclose(np.array(d["B"])[3:], np.linalg.solve(T.M, T.per_force), rtol=1e-12)
    h = 1e-5
    fd = (analytic.angular_acceleration(np.array([[1, -h, 0], [h, 1, 0], [0, 0, 1.0]]), np.zeros(3), ss.F_star)
          - analytic.angular_acceleration(np.array([[1, h, 0], [-h, 1, 0], [0, 0, 1.0]]), np.zeros(3), ss.F_star)) / (2 * h)
    assert np.array(d["A"])[5, 2] == pytest.approx(fd[2], rel=1e-6)
    code, text, _ = cli("linearize", "--model", "spatial")
    assert code == 0 and "yaw mode: +" in text and "unstable" in text


def test_linearize_spatial_rejects_planar_options(cli):
    code, _, err = cli("linearize", "--model", "spatial", "--theta-deg", "2")
    assert code == 2 and "options of the planar model" in err
    code, _, err = cli("linearize")
    assert code == 2 and "required: --theta-deg" in err


@needs_gl
def test_render_spatial_picture_and_animation(cli, tmp_path):
    from PIL import Image

    code, _, err = cli("render", "--model", "spatial", "--orientation-deg", "10,-5,8", "--width", "320",
                       "--height", "240", "--out", tmp_path / "p.png")
    assert code == 0, err
    img = np.asarray(Image.open(tmp_path / "p.png"))
    assert img.shape == (240, 320, 3)
    # Every role's colour is in the picture (the legend alone would not make this many).
    for material in ("platform", "motor_body"):
        from platform_sim.spatial import render as spatial_render

        rgba = spatial_render.scene_model(width=320, height=240).material(material).rgba[:3]
        near = np.all(np.abs(img.astype(int) - np.round(255 * rgba)) < 40, axis=-1)
        assert near.sum() > 300, material
    code, _, err = cli("render", "--model", "spatial", "--experiment", "push_all", "--fps", "10", "--slowdown", "2",
                       "--width", "160", "--height", "120", "--quiet", "--out", tmp_path / "a.gif")
    assert code == 0, err
    assert Image.open(tmp_path / "a.gif").n_frames >= 4


def test_render_spatial_bad_input(cli, tmp_path):
    code, _, err = cli("render", "--model", "spatial", "--orientation-deg", "1,2", "--out", tmp_path / "p.png")
    assert code == 2 and "ROLL,PITCH,YAW" in err
    code, _, err = cli("render", "--model", "spatial", "--experiment", "fall", "--out", tmp_path / "a.gif")
    assert code == 2 and "unknown spatial experiment" in err
    assert not any(tmp_path.iterdir())
