"""Offscreen pictures of the mechanism: PNG snapshots and animations (issue 6).

The picture shows that the geometry is right: the shaft meets the platform at B, and
the motor body tilts the way α says. Every frame is the MuJoCo model of
``models/scene.xml`` assembled at θ by :func:`platform_sim.simulation.assemble` (the loop
closed by the closed-form kinematics), seen through the scene's fixed ``side`` camera.

Rendering is headless. ``MUJOCO_GL`` picks the OpenGL backend (``egl``, ``osmesa`` or
``glfw``); when nothing is set, this module sets ``egl`` before MuJoCo's GL is first
used. The GL context is created here, from that variable at first use, rather than by
``mujoco.Renderer``, whose backend is fixed when ``mujoco`` is first imported (usually
long before this module, and before any chance to set the variable). Where the backend
cannot start, :class:`RenderUnavailable` (a ``RuntimeError``: the CLI exits 2 with one
line) says why.

Pixel coordinates throughout: (column, row) in pixels, origin at the top-left corner of
the image, the centre of pixel (i, j) at (i + 0.5, j + 0.5).
"""

from __future__ import annotations

import os

if not os.environ.get("MUJOCO_GL"):  # before anything below can touch MuJoCo's GL
    os.environ["MUJOCO_GL"] = "egl"

import contextlib
import gc
import importlib
import math
import sys
import warnings
from functools import lru_cache
from pathlib import Path
from typing import Callable, Iterable, Sequence

import mujoco
import numpy as np

from . import kinematics, mjcf, simulation
from .reference import THETA_STOP
from .errors import InputError
from .outputs import atomic_file, atomic_path
from .params import PAPER, Params

CAMERA = "side"
"""The fixed camera of ``models/scene.xml``."""
DEFAULT_WIDTH, DEFAULT_HEIGHT = 640, 480
"""Default image size [px]."""
FRAMED_ASPECT = 4.0 / 3.0
"""The aspect ratio the ``side`` camera's fovy frames the ±25° motion for. Narrower
images get a wider fovy, so that the horizontal field (the mechanism's long side) is
kept; wider images keep the fovy and show more floor either side."""
MAX_SIZE = 4096
"""Largest width or height [px] (the offscreen framebuffer is made this large at most)."""
ANIMATION_FORMATS = (".gif", ".mp4")

ROLES = (
    ("base", "base"),
    ("column", "column"),
    ("platform", "platform"),
    ("motor body", "motor_body"),
    ("shaft", "shaft"),
    ("joint", "joint_marker"),
)
"""(legend label, material name in ``models/platform.xml``) of each role."""

_BACKEND_MODULES = {"egl": "mujoco.egl", "osmesa": "mujoco.osmesa", "glfw": "mujoco.glfw"}
_GLFW_ALIASES = ("glfw", "enable", "enabled", "on", "true", "1")


class RenderUnavailable(InputError, RuntimeError):
    """No offscreen OpenGL context could be made (no EGL device, no OSMesa, no display): exit 2."""


# ---------------------------------------------------------------------------------------
# the OpenGL context


def gl_backend() -> str:
    """The backend ``MUJOCO_GL`` names: ``egl``, ``osmesa`` or ``glfw``.

    Raises:
        RenderUnavailable: rendering is switched off, or the value is not a backend.
    """
    value = os.environ.get("MUJOCO_GL", "").strip().lower() or "egl"
    if value in _GLFW_ALIASES:
        return "glfw"
    if value in _BACKEND_MODULES:
        return value
    if value in ("disable", "disabled", "off", "false", "0"):
        raise RenderUnavailable(f"rendering is switched off (MUJOCO_GL={value})")
    raise RenderUnavailable(f"MUJOCO_GL={value!r} is not an OpenGL backend (egl, osmesa or glfw)")


_CONTEXT: dict = {}


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _gl_context():
    """The process's GL context, made current; created and probed on first use, then kept.

    One context serves every renderer: MuJoCo's offscreen framebuffer lives in the
    ``MjrContext`` of each renderer, not in the GL context, so the context's own
    (default) framebuffer is never drawn to and is made small.
    A failure is remembered, so that a missing backend is reported once, fast.
    """
    backend = gl_backend()
    if backend not in _CONTEXT:
        failure = None
        # A context whose constructor failed is freed with the exception's traceback, and
        # mujoco.osmesa's __del__ then fails too (it reads an attribute the constructor
        # never set): Python would print that as "Exception ignored" with a traceback,
        # at exit. It is freed here, inside this block, with that report silenced.
        unraisable, sys.unraisablehook = sys.unraisablehook, lambda report: None
        try:
            try:
                with warnings.catch_warnings():  # GLFW warns on stderr before it fails
                    warnings.simplefilter("ignore")
                    module = importlib.import_module(_BACKEND_MODULES[backend])
                    ctx = module.GLContext(64, 64)  # OSMesa allocates this; EGL ignores it
                    if not getattr(ctx, "_context", True):  # GLFW without a display: a NULL window
                        raise RuntimeError("no window could be created (no display)")
                    ctx.make_current()
                    # The probe: MuJoCo's own GL set-up on an empty model.
                    mujoco.MjrContext(mujoco.MjModel.from_xml_string("<mujoco/>"),
                                      mujoco.mjtFontScale.mjFONTSCALE_100).free()
                _CONTEXT[backend] = ctx
            except Exception as exc:  # a GL stack that fails raises anything: ImportError, AttributeError, ...
                failure = f"offscreen rendering is unavailable with MUJOCO_GL={backend} ({_one_line(exc)})"
                ctx = None
            if failure is not None:
                gc.collect()  # the failed context, if a reference cycle still holds it
        finally:
            sys.unraisablehook = unraisable
        if failure is not None:
            _CONTEXT[backend] = RenderUnavailable(failure)
    ctx = _CONTEXT[backend]
    if isinstance(ctx, RenderUnavailable):
        raise ctx
    ctx.make_current()
    return ctx


def check_available() -> None:
    """Raises :class:`RenderUnavailable` (one line, naming the backend) if no GL context can be made."""
    _gl_context()


def available() -> tuple[bool, str]:
    """(True, backend) if rendering works here, else (False, the reason)."""
    try:
        check_available()
    except RenderUnavailable as exc:
        return False, str(exc)
    return True, gl_backend()


# ---------------------------------------------------------------------------------------
# the scene model and the renderer


def check_size(width: int, height: int) -> None:
    """Raises InputError unless 16 <= width, height <= MAX_SIZE."""
    for name, value in (("width", width), ("height", height)):
        if not isinstance(value, (int, np.integer)) or not 16 <= value <= MAX_SIZE:
            raise InputError(f"image {name} must be an integer from 16 to {MAX_SIZE} px, got {value!r}")


def framed_fovy(fovy: float, aspect: float) -> float:
    """The vertical field of view [deg] that keeps the horizontal field of ``fovy`` at
    :data:`FRAMED_ASPECT` for an image of aspect ``aspect`` (width / height)."""
    if aspect >= FRAMED_ASPECT:
        return fovy
    half = math.atan(math.tan(math.radians(fovy) / 2) * FRAMED_ASPECT / aspect)
    return math.degrees(2 * half)


def _fit_shaft_rod(spec: mujoco.MjSpec, params: Params) -> None:
    """Sets the (visual) shaft rod's length so that its back end stays inside the motor
    housing over the stroke of |θ| <= 25°: the rod then slides in the housing rather than
    floating free of it. Its back end is at C + (S − L) u, the housing spans C ± h u."""
    kin = kinematics.evaluate(np.linspace(-THETA_STOP, THETA_STOP, 101), params)
    length = float(kin.S.min() + kin.S.max()) / 2  # centres the stroke in the housing
    spec.geom("shaft_rod").fromto = [0, 0, 0, 0, 0, -length]


def scene_model(
    params: Params = PAPER, effects: Iterable = (), width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT
) -> mujoco.MjModel:
    """The compiled scene (mechanism, floor, lights, ``side`` camera) for images of this size.

    Args:
        params: the parameters (the geometry a, b, c, d, e is what shows).
        effects: effects to apply (see :mod:`platform_sim.effects`); a payload adds a body.
        width, height: the image size [px]; the offscreen buffer and the camera's fovy
            are set for it (see :data:`FRAMED_ASPECT`).
    """
    check_size(width, height)
    spec = mjcf.load_spec(params, scene=True, effects=list(effects))
    _fit_shaft_rod(spec, params)
    spec.visual.global_.offwidth = int(width)
    spec.visual.global_.offheight = int(height)
    cam = spec.camera(CAMERA)
    cam.fovy = framed_fovy(float(cam.fovy), width / height)
    return spec.compile()


class MechanismRenderer:
    """Renders a scene model through its fixed camera, offscreen.

    Use as a context manager, or call :meth:`close`.

    Attributes:
        model: the scene model (from :func:`scene_model`).
        width, height: image size [px].
        option: the ``MjvOption`` used (geom groups, frames, ...), editable.
        camera: the camera's name.
        shadows: the scene's lights cast shadows.
    """

    def __init__(self, model: mujoco.MjModel, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT,
                 camera: str = CAMERA, shadows: bool = True):
        check_size(width, height)
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ValueError(
                f"image {width}x{height} px exceeds the model's offscreen buffer "
                f"{model.vis.global_.offwidth}x{model.vis.global_.offheight} (build it with scene_model)"
            )
        self.model, self.width, self.height, self.camera = model, int(width), int(height), camera
        self.shadows = shadows
        _gl_context()
        self.option = mujoco.MjvOption()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = model.camera(camera).id
        self._scene = mujoco.MjvScene(model, maxgeom=1000)
        self._pert = mujoco.MjvPerturb()
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)

    def render(self, data: mujoco.MjData, *, segmentation: bool = False) -> np.ndarray:
        """The picture of ``data`` (forward kinematics must be current).

        Args:
            data: the state to show (e.g. from :func:`platform_sim.simulation.assemble`).
            segmentation: return which geom each pixel shows instead of colours.

        Returns:
            RGB image, shape (height, width, 3), uint8, row 0 at the top; or, with
            ``segmentation``, geom ids, shape (height, width), int, −1 where no geom is.
        """
        _gl_context()
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        mujoco.mjv_updateScene(self.model, data, self.option, self._pert, self._cam,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows and not segmentation
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = segmentation
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = segmentation
        mujoco.mjr_render(self._rect, self._scene, self._con)
        rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(rgb, None, self._rect, self._con)
        rgb = np.flipud(rgb)  # OpenGL's row 0 is the bottom
        if not segmentation:
            return np.ascontiguousarray(rgb)
        # IDCOLOR writes (segid + 1) in the 24 bits of the colour; 0 is the background.
        rgb = rgb.astype(np.int64)
        segid = rgb[..., 0] + 256 * rgb[..., 1] + 65536 * rgb[..., 2] - 1
        geom = np.full(segid.shape, -1, dtype=np.int64)
        valid = (segid >= 0) & (segid < self._scene.ngeom)
        objtype = np.array([g.objtype for g in self._scene.geoms[: self._scene.ngeom]], dtype=np.int64)
        objid = np.array([g.objid for g in self._scene.geoms[: self._scene.ngeom]], dtype=np.int64)
        is_geom = np.zeros(segid.shape, dtype=bool)
        is_geom[valid] = objtype[segid[valid]] == int(mujoco.mjtObj.mjOBJ_GEOM)
        geom[is_geom] = objid[segid[is_geom]]
        return geom

    def close(self) -> None:
        """Frees the GL resources."""
        if self._con is not None:
            with contextlib.suppress(RenderUnavailable):
                _gl_context()
                self._con.free()
            self._con = None

    def __enter__(self) -> "MechanismRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ---------------------------------------------------------------------------------------
# the camera's projection


def camera_pose(model: mujoco.MjModel, data: mujoco.MjData, camera: str = CAMERA) -> tuple[np.ndarray, np.ndarray]:
    """(position [m] shape (3,), rotation shape (3, 3)) of the camera in world axes.

    The rotation's columns are the camera's x (image right), y (image up) and z (out of
    the image, towards the viewer: the camera looks along −z), as MuJoCo's cam_xmat.
    """
    cam = data.camera(camera)
    return np.array(cam.xpos), np.array(cam.xmat).reshape(3, 3)


def project(points: np.ndarray, model: mujoco.MjModel, data: mujoco.MjData, width: int, height: int,
            camera: str = CAMERA) -> np.ndarray:
    """Pixel coordinates of world points in the camera's image.

    A pinhole of vertical field of view ``model.cam_fovy`` at the camera's pose
    (``data.cam_xpos`` / ``cam_xmat``), the horizontal field set by the aspect ratio, as
    MuJoCo's renderer does for a camera without intrinsics.

    Args:
        points: world points [m], shape (..., 3).
        model, data: the scene model and its state (forward kinematics current).
        width, height: image size [px].

    Returns:
        (column, row) [px], shape (..., 2); NaN for points behind the camera.
    """
    pos, rot = camera_pose(model, data, camera)
    local = (np.asarray(points, dtype=float) - pos) @ rot  # camera axes
    depth = -local[..., 2]
    tan_half = math.tan(math.radians(float(model.cam_fovy[model.camera(camera).id])) / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_ndc = local[..., 0] / depth / (tan_half * width / height)
        y_ndc = local[..., 1] / depth / tan_half
    uv = np.stack([(x_ndc + 1) / 2 * width, (1 - y_ndc) / 2 * height], axis=-1)
    uv[depth <= 0] = np.nan
    return uv


def mechanism_points(model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, np.ndarray]:
    """The points of docs/conventions.md §1 in world coordinates [m], each shape (3,).

    O (base origin), A (column pivot), B (the platform's pin; the shaft tip coincides
    when the loop is closed), C (motor body centre of mass), D (motor pivot).
    """
    motor = data.body("motor_body")
    return {
        "O": np.array(data.body("base").xpos),
        "A": np.array(data.body("platform").xpos),
        "B": np.array(data.site("platform_pin").xpos),
        "C": np.array(data.xipos[model.body("motor_body").id]),
        "D": np.array(motor.xpos),
    }


def geom_corners(model: mujoco.MjModel, data: mujoco.MjData, geom: str) -> np.ndarray:
    """The 8 corners of a geom's bounding box in world coordinates [m], shape (8, 3).

    Boxes are exact; capsules and cylinders use their local half-sizes (radius, radius,
    half-length + radius), spheres their radius.
    """
    g = model.geom(geom)
    size = np.array(g.size, dtype=float)
    kind = int(g.type[0])
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        half = size
    elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        half = np.array([size[0], size[0], size[1] + size[0]])
    elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        half = np.array([size[0], size[0], size[1]])
    elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        half = np.full(3, size[0])
    else:
        raise ValueError(f"geom {geom!r}: bounding box of type {kind} not supported")
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    gd = data.geom(geom)
    return gd.xpos + (signs * half) @ np.array(gd.xmat).reshape(3, 3).T


# ---------------------------------------------------------------------------------------
# annotation: point labels, caption, legend


@lru_cache(maxsize=8)
def _font(size: int):
    from PIL import ImageFont

    try:  # matplotlib ships DejaVu Sans, which has θ and α
        import matplotlib

        return ImageFont.truetype(os.path.join(matplotlib.get_data_path(), "fonts", "ttf", "DejaVuSans.ttf"), size)
    except OSError:
        return ImageFont.load_default(size=size)


def _role_colours(model: mujoco.MjModel) -> list[tuple[str, tuple[int, int, int]]]:
    out = []
    for label, material in ROLES:
        rgba = model.material(material).rgba
        out.append((label, tuple(int(round(255 * c)) for c in rgba[:3])))
    payloads = [model.geom(i) for i in range(model.ngeom) if model.geom(i).name.startswith("payload")]
    if payloads:
        out.append(("payload", tuple(int(round(255 * c)) for c in payloads[0].rgba[:3])))
    return out


def annotate(img: np.ndarray, model: mujoco.MjModel, data: mujoco.MjData, caption: str = "",
             legend: bool = True, camera: str = CAMERA) -> np.ndarray:
    """Draws the point letters O, A, B, C, D, a caption (top left) and the legend of role
    colours (top right) on a copy of ``img`` (shape (H, W, 3), uint8)."""
    from PIL import Image, ImageDraw

    height, width = img.shape[:2]
    pil = Image.fromarray(img)
    draw = ImageDraw.Draw(pil)
    size = max(9, round(height / 30))
    font = _font(size)
    pts = mechanism_points(model, data)
    uv = project(np.stack(list(pts.values())), model, data, width, height, camera)
    # Letters sit up-left of their point (right of D and C, which are on the right),
    # so that the joint markers themselves stay visible.
    offsets = {"O": (-1.2, 0.1), "A": (-1.3, -1.3), "B": (0.3, -1.5), "C": (0.6, -0.5), "D": (0.6, -0.2)}
    for (name, _), (u, v) in zip(pts.items(), uv):
        if not (np.isfinite(u) and np.isfinite(v)):
            continue
        du, dv = offsets[name]
        draw.text((u + du * size, v + dv * size), name, font=font, fill=(0, 0, 0),
                  stroke_width=max(1, size // 8), stroke_fill=(255, 255, 255))
    caption_and_legend(draw, model, width, size, caption, legend)
    return np.asarray(pil, dtype=np.uint8).copy()


def caption_and_legend(draw, model: mujoco.MjModel, width: int, size: int, caption: str = "",
                       legend: bool = True) -> None:
    """Draws a caption (top left) and the legend of role colours (top right) with a
    ``PIL.ImageDraw`` of an image ``width`` px wide, letters ``size`` px high."""
    pad = max(3, size // 3)
    if caption:
        draw.text((pad, pad), caption, font=_font(size), fill=(0, 0, 0),
                  stroke_width=max(1, size // 8), stroke_fill=(255, 255, 255))
    if legend:
        small = _font(max(8, round(size * 0.8)))
        entries = _role_colours(model)
        line = round(small.size * 1.3)
        text_w = max(draw.textlength(label, font=small) for label, _ in entries)
        x0 = width - pad - text_w - line
        draw.rectangle([x0 - pad, pad // 2, width - pad // 2, pad + line * len(entries) + pad // 2],
                       fill=(255, 255, 255), outline=(160, 160, 160))
        y = pad
        for label, colour in entries:
            draw.rectangle([x0, y + 1, x0 + line - 4, y + line - 3], fill=colour, outline=(0, 0, 0))
            draw.text((x0 + line, y), label, font=small, fill=(0, 0, 0))
            y += line


def _caption(theta: float, t: float | None = None) -> str:
    text = f"θ = {math.degrees(theta):+.1f}°"
    return text if t is None else f"t = {t:.3f} s   {text}"


# ---------------------------------------------------------------------------------------
# the functions the CLI and the reports call


def render_configuration(
    theta: float, params: Params = PAPER, effects: Iterable = (), width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT, *, labels: bool = True, caption: str | None = None,
) -> np.ndarray:
    """The mechanism assembled at θ, seen by the ``side`` camera.

    Args:
        theta: platform angle [rad].
        params: the parameters (geometry).
        effects: effects of :mod:`platform_sim.effects` (a payload shows as a body).
        width, height: image size [px].
        labels: draw the point letters, the caption and the legend of role colours.
        caption: the caption (default ``θ = ±x.x°``).

    Returns:
        RGB image, shape (height, width, 3), uint8.

    Raises:
        kinematics.LoopClosureError: the loop cannot close at θ.
        RenderUnavailable: no offscreen OpenGL here.
    """
    model = scene_model(params, effects, width, height)
    data = simulation.assemble(model, float(theta), params)
    with MechanismRenderer(model, width, height) as r:
        img = r.render(data)
    if labels:
        img = annotate(img, model, data, _caption(theta) if caption is None else caption)
    return img


def render_run(
    times: Sequence[float], thetas: Sequence[float], params: Params = PAPER, effects: Iterable = (),
    width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT, *, labels: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> list[np.ndarray]:
    """One frame per sample of a run: the mechanism assembled at each θ.

    The configuration of the one-degree-of-freedom loop is fixed by θ, so a run is
    replayed exactly by assembling at each of its angles. Pick the samples to show
    with :func:`playback_samples`.

    Args:
        times: sample times [s], shape (n,) (used for the captions).
        thetas: platform angles [rad], shape (n,).
        params, effects, width, height, labels: as :func:`render_configuration`.
        progress: called as ``progress(done, n)`` after each frame.

    Returns:
        n RGB frames, each shape (height, width, 3), uint8.
    """
    times, thetas = np.asarray(times, dtype=float), np.asarray(thetas, dtype=float)
    if times.shape != thetas.shape or times.ndim != 1:
        raise ValueError(f"times and thetas must be 1-D of one length, got {times.shape} and {thetas.shape}")
    model = scene_model(params, effects, width, height)
    frames = []
    with MechanismRenderer(model, width, height) as r:
        for t, theta in zip(times, thetas):
            data = simulation.assemble(model, float(theta), params)
            img = r.render(data)
            frames.append(annotate(img, model, data, _caption(theta, t)) if labels else img)
            if progress is not None:
                progress(len(frames), len(times))
    return frames


def playback_samples(t: np.ndarray, theta: np.ndarray, fps: float = 25.0, slowdown: float = 20.0,
                     max_frames: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The run resampled at the frame times of an animation played ``slowdown`` times slower
    than real time at ``fps`` frames per second.

    Args:
        t: sample times [s], increasing, shape (n,).  theta: angles [rad], shape (n,).
        fps: frames per second of the animation.  slowdown: animation time / run time.
        max_frames: most frames allowed, checked before any is made (None: no limit).

    Returns:
        (frame times [s], θ interpolated linearly at them [rad]); the first and the last
        sample of the run are always frames.
    """
    t, theta = np.asarray(t, dtype=float), np.asarray(theta, dtype=float)
    if not (fps > 0 and slowdown > 0 and math.isfinite(fps) and math.isfinite(slowdown)):
        raise InputError(f"fps and slowdown must be positive, got {fps!r} and {slowdown!r}")
    if t.size == 0:
        raise InputError("the run has no samples")
    too_many = f"frames (> {max_frames}): lower --fps or --slowdown"
    frames = (t[-1] - t[0]) * fps * slowdown  # may be inf: checked before anything is allocated
    if max_frames is not None and frames > max_frames:
        raise InputError(f"the animation would have {frames:.4g} {too_many}")
    step = 1.0 / (fps * slowdown)
    n = int(math.floor((t[-1] - t[0]) / step + 1e-9)) + 1
    tf = t[0] + step * np.arange(n)
    if tf[-1] < t[-1] - 1e-12:
        tf = np.append(tf, t[-1])
    if max_frames is not None and len(tf) > max_frames:
        raise InputError(f"the animation would have {len(tf)} {too_many}")
    return tf, np.interp(tf, t, theta)


def save_png(img: np.ndarray, path: str | os.PathLike) -> Path:
    """Writes an RGB image (shape (H, W, 3), uint8) as PNG, atomically; returns the path."""
    from PIL import Image

    img = _check_image(img)
    path = Path(path)
    with atomic_file(path, "wb") as fh:
        Image.fromarray(img).save(fh, format="PNG")
    return path


def save_animation(frames: Sequence[np.ndarray], path: str | os.PathLike, fps: float = 25.0) -> Path:
    """Writes frames as an animation, atomically; the format follows the suffix.

    ``.gif`` is written with Pillow (looping; Pillow merges identical consecutive frames
    into one, adding their durations, so the timing stays exact); ``.mp4`` (H.264,
    yuv420p) needs ``imageio-ffmpeg``.

    Args:
        frames: RGB frames of one size, each shape (H, W, 3), uint8.
        path: output file, ``.gif`` or ``.mp4``.
        fps: frames per second.

    Returns:
        The path.

    Raises:
        InputError: no frames, frames of different sizes, an unknown suffix, or MP4
            without imageio-ffmpeg.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    check_animation_path(path)
    if not len(frames):
        raise InputError("no frames to write")
    frames = [_check_image(f) for f in frames]
    if len({f.shape for f in frames}) != 1:
        raise InputError("animation frames differ in size")
    if not (fps > 0 and math.isfinite(fps)):
        raise InputError(f"fps must be positive, got {fps!r}")
    if suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        with atomic_file(path, "wb") as fh:
            images[0].save(fh, format="GIF", save_all=True, append_images=images[1:],
                           duration=max(10, round(1000 / fps)), loop=0)
        return path
    import imageio_ffmpeg

    h, w = frames[0].shape[:2]
    # H.264 in yuv420p needs even sizes: repeat the last row/column where odd.
    pad = ((0, h % 2), (0, w % 2), (0, 0))
    with atomic_path(path, suffix=".tmp.mp4") as tmp:  # ffmpeg picks the format from the suffix
        writer = imageio_ffmpeg.write_frames(str(tmp), (w + w % 2, h + h % 2), fps=fps, codec="libx264",
                                             pix_fmt_out="yuv420p", macro_block_size=1,
                                             ffmpeg_log_level="error", output_params=["-threads", "1"])
        writer.send(None)
        try:
            for f in frames:
                writer.send(np.ascontiguousarray(np.pad(f, pad, mode="edge")))
        finally:
            writer.close()
    return path


def mp4_available() -> bool:
    """True if ``imageio-ffmpeg`` (and so MP4 output) is importable."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def check_animation_path(path: str | os.PathLike) -> None:
    """Raises InputError unless ``path`` ends in .gif, or in .mp4 where MP4 can be written."""
    suffix = Path(path).suffix.lower()
    if suffix not in ANIMATION_FORMATS:
        raise InputError(f"animation {str(path)!r} must end in .gif or .mp4")
    if suffix == ".mp4" and not mp4_available():
        raise InputError(f"writing {str(path)!r} needs imageio-ffmpeg (not installed); write a .gif instead")


def _check_image(img: np.ndarray) -> np.ndarray:
    img = np.asarray(img)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"expected an RGB image of shape (H, W, 3), uint8; got {img.shape} {img.dtype}")
    return img


def snapshot_pair(
    theta_start: float, theta_end: float, path: str | os.PathLike, effects: Iterable = (), *,
    params: Params = PAPER, width: int = 480, height: int = 360,
    titles: tuple[str, str] = ("start", "end"), times: tuple[float, float] | None = None,
) -> np.ndarray:
    """Writes one PNG with the configurations at θ_start and θ_end side by side.

    For the reports of ``validate`` and ``diagnose``: the start and the end of an
    experiment, with the effects of the (updated) model applied, so that e.g. a payload
    shows.

    Args:
        theta_start, theta_end: platform angles [rad].
        path: the PNG to write (atomically).
        effects: effects of :mod:`platform_sim.effects` to apply to the model.
        params: the parameters.
        width, height: size of each half [px]; the PNG is (2·width + 4) × height.
        titles: the caption prefix of each half.
        times: the times of the two configurations [s], added to the captions.

    Returns:
        The written image, shape (height, 2·width + 4, 3), uint8.
    """
    effects = list(effects)
    model = scene_model(params, effects, width, height)
    halves = []
    with MechanismRenderer(model, width, height) as r:
        for k, theta in enumerate((theta_start, theta_end)):
            data = simulation.assemble(model, float(theta), params)
            img = r.render(data)
            caption = f"{titles[k]}: {_caption(theta, None if times is None else times[k])}"
            halves.append(annotate(img, model, data, caption, legend=(k == 1)))
    gap = np.full((height, 4, 3), 255, dtype=np.uint8)
    combined = np.concatenate([halves[0], gap, halves[1]], axis=1)
    save_png(combined, path)
    return combined
