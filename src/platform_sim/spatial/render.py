"""Offscreen pictures and animations of the spatial platform (``render --model spatial``).

Every frame is ``models/scene3d.xml`` with the platform at an orientation and the legs
closed by the inverse kinematics (:func:`platform_sim.spatial.simulation.assemble`), seen
through the scene's ``three_quarter`` camera, with the point letters (A, B_i, D_i), a
caption and the legend of role colours. The GL context, the renderer and the file writers
are :mod:`platform_sim.render`'s.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import mujoco
import numpy as np

from .. import render as base
from . import mjcf, simulation
from . import rotations as rot
from .params import SPATIAL, SpatialParams

CAMERA = "three_quarter"


def scene_model(sp: SpatialParams = SPATIAL, width: int = base.DEFAULT_WIDTH,
                height: int = base.DEFAULT_HEIGHT) -> mujoco.MjModel:
    """The compiled spatial scene for images of this size (the fovy keeps the horizontal
    field of a 4:3 image, as :func:`platform_sim.render.framed_fovy`)."""
    base.check_size(width, height)
    spec = mjcf.load_spec(sp, scene=True)
    spec.visual.global_.offwidth, spec.visual.global_.offheight = int(width), int(height)
    cam = spec.camera(CAMERA)
    cam.fovy = base.framed_fovy(float(cam.fovy), width / height)
    return spec.compile()


def points(model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, np.ndarray]:
    """A (the ball), B0..B2 (the pins) and D0..D2 (the universal joints), world [m]."""
    out = {"A": np.array(data.body("platform").xpos)}
    for i in range(3):
        out[f"B{i}"] = np.array(data.site(f"platform_pin_{i}").xpos)
        out[f"D{i}"] = np.array(data.joint(f"pan_{i}").xanchor)
    return out


def caption(R: np.ndarray, t: float | None = None) -> str:
    r, p, y = (math.degrees(a) + 0.0 for a in rot.to_euler(R))
    text = f"roll {r:+.1f}°  pitch {p:+.1f}°  yaw {y:+.1f}°"
    return text if t is None else f"t = {t:.3f} s   {text}"


def annotate(img: np.ndarray, model: mujoco.MjModel, data: mujoco.MjData, text: str = "",
             legend: bool = True) -> np.ndarray:
    """The point letters, a caption and the legend of role colours on a copy of ``img``."""
    from PIL import Image, ImageDraw

    height, width = img.shape[:2]
    pil = Image.fromarray(img)
    draw = ImageDraw.Draw(pil)
    size = max(9, round(height / 32))
    pts = points(model, data)
    uv = base.project(np.stack(list(pts.values())), model, data, width, height, CAMERA)
    font = base._font(size)
    for name, (u, v) in zip(pts, uv):
        if np.isfinite(u) and np.isfinite(v):
            draw.text((u + 0.4 * size, v - 1.3 * size), name, font=font, fill=(0, 0, 0),
                      stroke_width=max(1, size // 8), stroke_fill=(255, 255, 255))
    base.caption_and_legend(draw, model, width, size, text, legend)
    return np.asarray(pil, dtype=np.uint8).copy()


def render_orientation(R, sp: SpatialParams = SPATIAL, width: int = base.DEFAULT_WIDTH,
                       height: int = base.DEFAULT_HEIGHT, *, labels: bool = True) -> np.ndarray:
    """The platform at orientation R, legs closed; RGB, shape (height, width, 3), uint8.

    Raises:
        LoopClosureError: a leg cannot close at R.
        RenderUnavailable: no offscreen OpenGL here.
    """
    model = scene_model(sp, width, height)
    data = simulation.assemble(model, np.asarray(R, dtype=float), sp)
    with base.MechanismRenderer(model, width, height, camera=CAMERA) as r:
        img = r.render(data)
    return annotate(img, model, data, caption(R)) if labels else img


def render_run(times: Sequence[float], quats: np.ndarray, sp: SpatialParams = SPATIAL,
               width: int = base.DEFAULT_WIDTH, height: int = base.DEFAULT_HEIGHT, *, labels: bool = True,
               progress: Callable[[int, int], None] | None = None) -> list[np.ndarray]:
    """One frame per orientation of a run (the three-degree-of-freedom mechanism is fixed
    by its orientation, so assembling at each sample replays the run exactly).

    Args:
        times: sample times [s], shape (n,).  quats: orientations (w, x, y, z), (n, 4).
    """
    model = scene_model(sp, width, height)
    frames = []
    with base.MechanismRenderer(model, width, height, camera=CAMERA) as r:
        for t, q in zip(times, quats):
            R = rot.quat_to_matrix(q)
            data = simulation.assemble(model, R, sp)
            img = r.render(data)
            frames.append(annotate(img, model, data, caption(R, float(t))) if labels else img)
            if progress is not None:
                progress(len(frames), len(times))
    return frames


def playback(t: np.ndarray, quats: np.ndarray, fps: float, slowdown: float, max_frames: int | None = None):
    """The run at an animation's frame times: (frame times [s], orientations (m, 4)), the
    quaternions interpolated component-wise and normalized (the samples are close)."""
    tf, _ = base.playback_samples(t, np.zeros_like(t), fps, slowdown, max_frames=max_frames)
    q = np.stack([np.interp(tf, t, quats[:, k]) for k in range(4)], -1)
    return tf, q / np.linalg.norm(q, axis=1, keepdims=True)
