"""Rendering (issue 6): pictures that show the geometry, checked against the camera's projection.

Every picture test needs an offscreen OpenGL context (EGL by default); where there is
none they skip with the reason. The command-line error paths run without one.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.path import Path as MplPath
from scipy.ndimage import binary_dilation, binary_erosion
from scipy.spatial import ConvexHull

from platform_sim import PAPER, experiments, kinematics, render, simulation
from platform_sim.effects import make_effect

GL_OK, GL_REASON = render.available()
needs_gl = pytest.mark.skipif(not GL_OK, reason=f"no offscreen OpenGL here: {GL_REASON}")

W, H = 320, 240
DIFF_LEVEL = 8
"""A pixel differs when a channel differs by more than this (of 255): above the
multisampling noise of edges, far below any change of colour between roles."""
MARKERS = ("column_pivot_marker", "shaft_pin_marker", "motor_pivot_marker")
MOVING_BODIES = ("platform", "motor_body", "shaft")
PAYLOAD = dict(mass=0.015, x=0.012, y=0.005)


@pytest.fixture(scope="module")
def scene():
    return render.scene_model(width=W, height=H)


@pytest.fixture(scope="module")
def renderer(scene):
    if not GL_OK:
        pytest.skip(f"no offscreen OpenGL here: {GL_REASON}")
    with render.MechanismRenderer(scene, W, H, shadows=False) as r:
        yield r


def _geoms_of(model, bodies) -> list[str]:
    return [model.geom(i).name for i in range(model.ngeom) if model.body(model.geom_bodyid[i]).name in bodies]


def _mechanism_geoms(model) -> list[str]:
    return [model.geom(i).name for i in range(model.ngeom) if model.geom_bodyid[i] != 0]


def _hull_mask(uv: np.ndarray, width: int = W, height: int = H) -> np.ndarray:
    """Pixels whose centres lie in the convex hull of projected points, shape (H, W)."""
    poly = MplPath(uv[ConvexHull(uv).vertices])
    rows, cols = np.mgrid[0:height, 0:width]
    return poly.contains_points(np.stack([cols.ravel() + 0.5, rows.ravel() + 0.5], axis=1)).reshape(height, width)


def _region(model, data, geoms) -> np.ndarray:
    """The projected region of some geoms: the union of their bounding boxes' hulls."""
    mask = np.zeros((H, W), dtype=bool)
    for g in geoms:
        mask |= _hull_mask(render.project(render.geom_corners(model, data, g), model, data, W, H))
    return mask


def _differs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a.astype(int) - b.astype(int)).max(axis=-1) > DIFF_LEVEL


def _is_red(rgb) -> bool:
    r, g, b = (int(x) for x in rgb)
    return r > 150 and r > 2.5 * g and r > 2.5 * b


# ---------------------------------------------------------------------------------------
# the pictures


@needs_gl
def test_image_is_not_empty(scene, renderer):
    """At θ = 0 the mechanism covers at least 8 % of a 320x240 picture (13 % measured):
    pixels that differ from the same scene with the mechanism's geoms hidden."""
    data = simulation.assemble(scene, 0.0)
    img = renderer.render(data)
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    mech = np.array([scene.geom_bodyid[i] != 0 for i in range(scene.ngeom)])
    saved = scene.geom_group.copy()
    try:
        scene.geom_group[mech] = 5
        renderer.option.geomgroup[5] = 0
        background = renderer.render(data)
    finally:
        scene.geom_group[:] = saved
        renderer.option.geomgroup[5] = 1
    fraction = _differs(img, background).mean()
    assert fraction >= 0.08, fraction
    assert img.reshape(-1, 3).std(axis=0).min() > 10  # not uniform


@needs_gl
def test_pm13_differ_where_the_platform_is(scene, renderer):
    """θ = −13° against +13° (shadows off, so only geometry changes): ≥ 80 % of the
    platform's projected region changes (96 % measured), the platform region holds
    ≥ 40 % of all changed pixels (54 %), and every changed pixel lies within 2 px of the
    projected regions of the moving bodies (100 %)."""
    imgs, platform, moving = [], np.zeros((H, W), bool), np.zeros((H, W), bool)
    for deg in (-13.0, 13.0):
        data = simulation.assemble(scene, math.radians(deg))
        imgs.append(renderer.render(data))
        platform |= _region(scene, data, _geoms_of(scene, ("platform",)))
        moving |= _region(scene, data, _geoms_of(scene, MOVING_BODIES))
    changed = _differs(*imgs)
    assert (changed & platform).sum() / platform.sum() >= 0.80
    assert (changed & platform).sum() / changed.sum() >= 0.40
    assert not np.any(changed & ~binary_dilation(moving, iterations=2))


@needs_gl
@pytest.mark.parametrize("theta_deg", [-25.0, -13.0, 0.0, 13.0, 25.0])
def test_shaft_tip_and_B_land_on_the_same_pixel(scene, renderer, theta_deg):
    """The shaft tip (via base → motor body → shaft) and the platform's B (via base →
    platform) project within 2 px of each other and of the closed-form B; in the picture
    the shaft_pin marker covers that pixel, and both the platform lug and the shaft rod
    show within 3–8 px of it: the shaft meets the platform at B."""
    theta = math.radians(theta_deg)
    data = simulation.assemble(scene, theta)
    tip = render.project(data.site("shaft_tip").xpos, scene, data, W, H)
    pin = render.project(data.site("platform_pin").xpos, scene, data, W, H)
    closed_form = render.project(np.array([PAPER.b * math.cos(theta), 0.0, PAPER.a + PAPER.b * math.sin(theta)]),
                                 scene, data, W, H)
    assert np.linalg.norm(tip - pin) < 2.0
    assert np.linalg.norm(tip - closed_form) < 2.0
    seg = renderer.render(data, segmentation=True)
    col, row = (int(x) for x in tip)
    assert seg[row, col] == scene.geom("shaft_pin_marker").id
    rows, cols = np.mgrid[0:H, 0:W]
    dist = np.hypot(cols + 0.5 - tip[0], rows + 0.5 - tip[1])
    ring = (dist >= 3) & (dist <= 8)
    assert np.any(seg[ring] == scene.geom("platform_lug").id)
    assert np.any(seg[ring] == scene.geom("shaft_rod").id)


def _image_axis_deg(mask: np.ndarray) -> float:
    """Direction of the principal axis of a pixel set, counter-clockwise from image right,
    in [0, 180) degrees."""
    rows, cols = np.nonzero(mask)
    pts = np.stack([cols, -rows], axis=1).astype(float)
    pts -= pts.mean(axis=0)
    axis = np.linalg.eigh(pts.T @ pts)[1][:, -1]
    return math.degrees(math.atan2(axis[1], axis[0])) % 180


@needs_gl
@pytest.mark.parametrize("theta_deg", [-25.0, -13.0, 0.0, 13.0, 25.0])
@pytest.mark.parametrize("geom,offset_deg,tol_deg", [("motor_housing", 90, 0.5), ("motor_arm", 0, 1.5),
                                                     ("shaft_rod", 90, 2.0)])
def test_motor_tilts_by_alpha(scene, renderer, theta_deg, geom, offset_deg, tol_deg):
    """In the picture, the motor arm D→C points along α and the housing and shaft along
    u = (−sin α, cos α), α from the closed form (measured: housing 0.2°, arm 1.0°, shaft
    1.5° at worst; the side view's perspective adds < 0.1°)."""
    theta = math.radians(theta_deg)
    alpha = math.degrees(float(kinematics.evaluate(theta, PAPER).alpha))
    seg = renderer.render(simulation.assemble(scene, theta), segmentation=True)
    got = _image_axis_deg(seg == scene.geom(geom).id)
    want = (alpha + offset_deg) % 180
    assert abs((got - want + 90) % 180 - 90) < tol_deg


@needs_gl
@pytest.mark.parametrize("marker", MARKERS)
@pytest.mark.parametrize("theta_deg", [-25.0, 0.0, 25.0])
def test_projected_marker_lands_on_its_red_pixel(scene, renderer, marker, theta_deg):
    """The projected centre of each joint marker's camera-facing disc falls on a pixel of
    that marker (segmentation) that is red in the picture, and the marker's visible
    pixels centre within 2 px of the projection (0.3 px measured)."""
    data = simulation.assemble(scene, math.radians(theta_deg))
    g = data.geom(marker)
    axis = np.array(g.xmat).reshape(3, 3)[:, 2]
    ends = [g.xpos + s * scene.geom(marker).size[1] * axis for s in (-1, 1)]
    cam, _ = render.camera_pose(scene, data)
    front = min(ends, key=lambda e: np.linalg.norm(e - cam))
    uv = render.project(front, scene, data, W, H)
    col, row = (int(x) for x in uv)
    seg = renderer.render(data, segmentation=True)
    img = renderer.render(data)
    gid = scene.geom(marker).id
    assert seg[row, col] == gid
    assert _is_red(img[row, col]), img[row, col]
    rows, cols = np.nonzero(seg == gid)
    assert np.hypot(cols.mean() + 0.5 - uv[0], rows.mean() + 0.5 - uv[1]) < 2.0


@pytest.mark.parametrize("size", [(640, 480), (400, 400), (480, 640), (800, 400)])
@pytest.mark.parametrize("theta_deg", [-25.0, 0.0, 25.0])
def test_camera_frames_the_whole_motion(size, theta_deg):
    """Over θ = ±25° every mechanism geom's bounding box projects inside the picture
    with a 2 % margin, and at 4:3 or narrower the mechanism spans ≥ 70 % of the width
    (the fovy widens for narrow images; 83–89 % measured). No GL needed."""
    w, h = size
    model = render.scene_model(width=w, height=h)
    data = simulation.assemble(model, math.radians(theta_deg))
    uv = np.concatenate([render.project(render.geom_corners(model, data, g), model, data, w, h)
                         for g in _mechanism_geoms(model)])
    u, v = uv[:, 0] / w, uv[:, 1] / h
    assert u.min() >= 0.02 and u.max() <= 0.98 and v.min() >= 0.02 and v.max() <= 0.98
    if w / h <= render.FRAMED_ASPECT + 1e-9:
        assert u.max() - u.min() >= 0.70


@needs_gl
@pytest.mark.parametrize("theta_deg", [-13.0, 25.0])
def test_payload_shows(theta_deg):
    """A payload (15 g at (12, 5) mm on the platform) adds a green body: at least 15 %
    of its projected disc is seen (21–42 % measured; the rest is behind the plate), its
    inner pixels are green, and the picture differs there from the one without it."""
    effect = make_effect("payload", None, **PAYLOAD)
    model = render.scene_model(effects=[effect], width=W, height=H)
    data = simulation.assemble(model, math.radians(theta_deg))
    name = "payload_0_visual"
    with render.MechanismRenderer(model, W, H) as r:
        seg = r.render(data, segmentation=True)
        img = r.render(data)
    seen = seg == model.geom(name).id
    cam, _ = render.camera_pose(model, data)
    focal = (H / 2) / math.tan(math.radians(model.cam_fovy[model.camera(render.CAMERA).id]) / 2)
    disc = math.pi * (focal * model.geom(name).size[0] / np.linalg.norm(data.geom(name).xpos - cam)) ** 2
    assert seen.sum() >= 0.15 * disc
    inner = binary_erosion(seen)  # edge pixels blend with their neighbours
    rgb = img[inner].astype(int)
    assert inner.sum() >= 5
    assert np.all((rgb[:, 1] > 1.5 * rgb[:, 0]) & (rgb[:, 1] > 1.5 * rgb[:, 2]))  # green
    plain = render.render_configuration(math.radians(theta_deg), width=W, height=H, labels=False)
    with_payload = render.render_configuration(math.radians(theta_deg), effects=[effect], width=W, height=H,
                                               labels=False)
    assert _differs(plain, with_payload)[seen].mean() > 0.9


@needs_gl
def test_render_run_replays_the_configurations_deterministically():
    """render_run gives one frame per sample, each equal to render_configuration at that θ."""
    thetas = np.radians([-13.0, 0.0, 20.0])
    frames = render.render_run([0.0, 0.05, 0.1], thetas, width=W, height=H, labels=False)
    assert len(frames) == 3
    for frame, theta in zip(frames, thetas):
        np.testing.assert_array_equal(frame, render.render_configuration(theta, width=W, height=H, labels=False))


@needs_gl
def test_snapshot_pair(tmp_path):
    """One PNG, (2W + 4) x H, read back equal to what was returned; each half is closer
    to its own configuration than to the other one."""
    from PIL import Image

    start, end = math.radians(-13.0), math.radians(25.0)
    path = tmp_path / "pair.png"
    img = render.snapshot_pair(start, end, path, width=W, height=H, times=(0.0, 0.12))
    back = np.asarray(Image.open(path).convert("RGB"))
    assert back.shape == (H, 2 * W + 4, 3)
    np.testing.assert_array_equal(back, img)
    left, right = back[:, :W].astype(int), back[:, W + 4:].astype(int)
    ref = [render.render_configuration(t, width=W, height=H, labels=False).astype(int) for t in (start, end)]
    assert np.abs(left - ref[0]).mean() < np.abs(left - ref[1]).mean() / 3
    assert np.abs(right - ref[1]).mean() < np.abs(right - ref[0]).mean() / 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pair.png"]


def test_playback_samples_keep_the_ends():
    """Frames every 1/(fps·slowdown) s of run time, the last sample included."""
    t = np.arange(0, 0.1234, 1e-4)
    theta = np.sin(t)
    tf, thf = render.playback_samples(t, theta, fps=10, slowdown=20)
    assert tf[0] == 0 and tf[-1] == t[-1]
    assert np.allclose(np.diff(tf[:-1]), 1 / 200)
    assert len(tf) == math.floor(t[-1] * 200) + 2
    np.testing.assert_allclose(thf, np.sin(tf), atol=1e-8)


# ---------------------------------------------------------------------------------------
# the command


@needs_gl
def test_cli_png(cli, tmp_path):
    from PIL import Image

    out = tmp_path / "x.png"
    code, stdout, err = cli("render", "--theta-deg", "-13", "--out", out, "--width", 160, "--height", 120)
    assert (code, err) == (0, "")
    assert Image.open(out).size == (160, 120)


@needs_gl
@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_cli_animation(cli, tmp_path, suffix):
    """A standard experiment's animation has one frame per 1/(fps·slowdown) s of the run;
    the progress on stderr counts those frames (``--quiet``: none)."""
    if suffix == ".mp4" and not render.mp4_available():
        pytest.skip("imageio-ffmpeg is not installed: no MP4")
    out = tmp_path / f"push{suffix}"
    quiet = suffix == ".mp4"
    code, _, err = cli("render", "--experiment", "push_gravity_friction", "--out", out,
                       "--width", 96, "--height", 72, "--fps", 5, "--no-labels", *["--quiet"] * quiet)
    exp = {e.name: e for e in experiments.standard_experiments()}["push_gravity_friction"]
    trace = experiments.run_mujoco(exp)
    n = len(render.playback_samples(trace.t, trace.theta, 5, 20)[0])
    assert code == 0
    if quiet:
        assert err == ""
    else:
        lines = err.splitlines()
        assert lines[-2:] == [f"rendered {n}/{n} frames", f"writing {out}"]
        assert 1 < len(lines) - 1 <= 11 and all(line.startswith("rendered ") for line in lines[:-1])
    if suffix == ".gif":
        from PIL import Image

        gif = Image.open(out)
        assert (gif.n_frames, gif.size, _gif_duration_ms(gif)) == (n, (96, 72), n * 200)
    else:
        assert out.read_bytes()[4:8] == b"ftyp" and out.stat().st_size > 1000
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]


BAD = [
    (["--theta-deg", "nan"], "x.png", "--theta-deg must be a finite angle"),
    (["--theta-deg", "40"], "x.png", "--theta-deg must be a finite angle within ±25°"),
    (["--theta-deg", "1"], "x.jpg", "a picture must end in .png"),
    (["--experiment", "fall"], "x.png", "an animation must end in .gif or .mp4"),
    (["--experiment", "no_such_run"], "x.gif", "unknown experiment 'no_such_run'"),
    (["--theta-deg", "1"], "file.txt/x.png", "file.txt' is not a folder"),
    (["--theta-deg", "1"], "adir.png", "adir.png' is a folder"),
    (["--theta-deg", "1", "--width", "0"], "x.png", "image width must be an integer from 16"),
    (["--experiment", "fall", "--fps", "0"], "x.gif", "--fps must be in (0, 100]"),
    (["--theta-deg", "1", "--effect", "nonsense:mass=1"], "x.png", "unknown effect 'nonsense'"),
    (["--theta-deg", "1", "--experiment", "fall"], "x.png", "not allowed with argument"),
    ([], "x.png", "one of the arguments --theta-deg --orientation-deg --experiment is required"),
]


@pytest.mark.parametrize("args,out,message", BAD, ids=[b[2][:30] for b in BAD])
def test_cli_bad_input(cli, tmp_path, args, out, message):
    """Bad input: exit 2, one line on stderr naming the problem, nothing written."""
    (tmp_path / "file.txt").write_text("not a folder")
    (tmp_path / "adir.png").mkdir()
    before = sorted(p.name for p in tmp_path.rglob("*"))
    code, stdout, err = cli("render", *args, "--out", tmp_path / out)
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert message in err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


UNAVAILABLE = {
    "egl device absent": {"MUJOCO_GL": "egl", "MUJOCO_EGL_DEVICE_ID": "99"},
    "egl without pyopengl-egl": {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "osmesa"},
    "gl switched off": {"MUJOCO_GL": "disable"},
}


@pytest.mark.parametrize("env", UNAVAILABLE.values(), ids=UNAVAILABLE.keys())
def test_cli_without_gl_exits_2_in_one_line(tmp_path, env):
    """With no usable backend, ``render`` exits 2 with one line naming it, and writes nothing.
    (MUJOCO_GL=osmesa cannot be used for this here: without libOSMesa, ``import mujoco``
    itself fails with PyOpenGL's AttributeError, before any of this package runs.)"""
    full = {k: v for k, v in os.environ.items() if k not in ("PYOPENGL_PLATFORM", "MUJOCO_EGL_DEVICE_ID")}
    full.update(env)
    out = tmp_path / "x.png"
    proc = subprocess.run([sys.executable, "-m", "platform_sim", "render", "--theta-deg", "0", "--out", str(out)],
                          env=full, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("error: "), proc.stderr
    assert f"MUJOCO_GL={env['MUJOCO_GL']}" in proc.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []


@needs_gl
def test_egl_is_chosen_when_nothing_is_set_even_after_mujoco_import():
    """With MUJOCO_GL unset, importing the render module sets it to egl, and a picture
    can be made even when mujoco was imported first (its own GL choice then was glfw)."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    code = ("import os, mujoco; assert 'MUJOCO_GL' not in os.environ\n"
            "from platform_sim import render\n"
            "img = render.render_configuration(0.0, width=64, height=48, labels=False)\n"
            "print(os.environ['MUJOCO_GL'], img.shape, int(img.std() > 10))")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split("\n")[0] == "egl (48, 64, 3) 1"


def _gif_duration_ms(gif) -> int:
    total = 0
    for k in range(gif.n_frames):
        gif.seek(k)
        total += gif.info["duration"]
    return total


def _write_measurement(path: Path, t: np.ndarray, theta: np.ndarray) -> None:
    rows = "\n".join(f"{a:.6f},{b:.9f},0.0" for a, b in zip(t, theta))
    path.write_text(f"# platform-sim measurement v1\n# name: {path.stem}\nt,theta,force\n{rows}\n")


@needs_gl
def test_cli_animation_of_a_measurement_csv(cli, tmp_path):
    """A measurement CSV is replayed: one frame per 1/(fps·slowdown) s of its θ(t)."""
    from PIL import Image

    t = np.arange(0, 0.05 + 1e-9, 1e-3)
    theta = np.radians(-13.0) + 2.0 * t**2  # any smooth θ(t) within the loop's range
    csv = tmp_path / "run.csv"
    _write_measurement(csv, t, theta)
    out = tmp_path / "run.gif"
    code, _, err = cli("render", "--experiment", csv, "--out", out, "--width", 64, "--height", 48,
                       "--fps", 10, "--slowdown", 100, "--no-labels", "--quiet")
    assert (code, err) == (0, "")
    n = len(render.playback_samples(t, theta, 10, 100)[0])
    assert n == 51
    assert _gif_duration_ms(Image.open(out)) == n * 100  # Pillow merges repeated frames, adding their time


def test_cli_bad_measurement_csv(cli, tmp_path):
    """A CSV the reader rejects: exit 2, one line naming the file, no output."""
    csv = tmp_path / "bad.csv"
    csv.write_text("t,theta\n0,abc\n")
    code, _, err = cli("render", "--experiment", csv, "--out", tmp_path / "x.gif")
    assert code == 2 and err.count("\n") == 1 and "bad.csv" in err, err
    assert not (tmp_path / "x.gif").exists()


def test_a_measurement_csv_is_shown_with_its_known_load(tmp_path):
    """render --experiment FILE.csv: the run's # payload: metadata is part of the model it
    shows (conventions §6), before any --effect."""
    from platform_sim import effects as fx
    from platform_sim.commands import render as render_cmd

    t = np.arange(0, 0.05 + 1e-9, 1e-3)
    csv = tmp_path / "run.csv"
    rows = "\n".join(f"{a!r},{b!r},0.0" for a, b in zip(t.tolist(), (np.radians(-13.0) + 2.0 * t**2).tolist()))
    csv.write_text(f"# name: run\n# payload: mass=0.05,x=0,y=0.01\nt,theta,force\n{rows}\n")
    extra = fx.parse_effect("coulomb_friction@column_pivot:level=1e-4")
    _, _, shown = render_cmd._run_of(str(csv), [extra])
    assert [str(e) for e in shown] == ["payload:mass=0.05,x=0,y=0.01", str(extra)]
