"""``platform-sim render``: a PNG of the mechanism at θ, or an animation of a run.

    platform-sim render --theta-deg X --out FILE.png
    platform-sim render --experiment NAME|FILE.csv --out FILE.gif|FILE.mp4
    platform-sim render --model spatial --orientation-deg ROLL,PITCH,YAW --out FILE.png
    platform-sim render --model spatial --experiment NAME|FILE.csv --out FILE.gif|FILE.mp4

Offscreen (``MUJOCO_GL=egl`` unless set otherwise); see :mod:`platform_sim.render`.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from .. import effects as effects_mod
from .. import experiments, mechanism, outputs, render
from ..reference import THETA_STOP
from ..errors import InputError
from ..outputs import check_out_file

MAX_FRAMES = 2000
"""Most frames an animation may have (lower --fps or --slowdown beyond)."""


def add_arguments(parser) -> None:
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--theta-deg", type=float, metavar="X",
                      help=f"write a PNG of the mechanism assembled at θ = X° (|X| <= {math.degrees(THETA_STOP):g})")
    what.add_argument("--orientation-deg", metavar="ROLL,PITCH,YAW",
                      help="with --model spatial: write a PNG of the spatial platform at this orientation [deg]")
    what.add_argument("--experiment", metavar="NAME|CSV",
                      help="write an animation of a standard experiment (run on the MuJoCo model: "
                           f"{', '.join(_standard())}) or of a measurement CSV (its θ(t) replayed)")
    parser.add_argument("--model", choices=mechanism.NAMES, default="planar",
                        help="planar (default) or the spatial platform (docs/conventions.md §10; its standard "
                             "experiments or run CSVs with --experiment)")
    parser.add_argument("--out", required=True, metavar="FILE",
                        help="output: .png with --theta-deg; .gif (or .mp4 with imageio-ffmpeg) with --experiment")
    parser.add_argument("--width", type=int, default=render.DEFAULT_WIDTH, help="image width [px] (default: %(default)s)")
    parser.add_argument("--height", type=int, default=render.DEFAULT_HEIGHT, help="image height [px] (default: %(default)s)")
    parser.add_argument("--fps", type=float, default=25.0, help="animation frames per second (default: %(default)s)")
    parser.add_argument("--slowdown", type=float, default=20.0,
                        help="animation time per run time: the runs last tenths of a second (default: %(default)s)")
    parser.add_argument("--effect", action="append", default=[], metavar="SPEC",
                        help="an effect on the model, e.g. payload:mass=0.015,x=0.012,y=0.005 (repeatable)")
    parser.add_argument("--no-labels", action="store_true", help="no point letters, caption or legend")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr while an animation renders")


def _standard() -> dict:
    """The standard experiments by name (the one list in :mod:`platform_sim.experiments`)."""
    return {e.name: e for e in experiments.standard_experiments()}


def _check_out(out: str, suffixes: tuple[str, ...], what: str) -> Path:
    """``--out`` as a Path; fails before any work if it has the wrong suffix or cannot be written."""
    path = check_out_file(out, "--out")
    if path.suffix.lower() not in suffixes:
        raise InputError(f"--out {str(path)!r}: {what} must end in {' or '.join(suffixes)}")
    return path


def _animation_out(args) -> Path:
    """An animation's ``--out``, once ``--fps``, ``--slowdown``, the path and the renderer
    are checked (both platforms), before any work."""
    if not (math.isfinite(args.fps) and 0 < args.fps <= 100):
        raise InputError(f"--fps must be in (0, 100], got {args.fps!r}")
    if not (math.isfinite(args.slowdown) and args.slowdown > 0):
        raise InputError(f"--slowdown must be positive, got {args.slowdown!r}")
    out = _check_out(args.out, render.ANIMATION_FORMATS, "an animation")
    render.check_animation_path(out)
    render.check_available()
    return out


def _run_of(name: str, effects: list):
    """(t [s], θ [rad], effects to show) of a standard experiment or a measurement CSV."""
    standard = _standard()
    if name in standard:
        exp = standard[name]
        shown = [*experiments.payload_effects(exp.payloads), *effects]
        trace = experiments.run_mujoco(exp, effects=effects)
        return trace.t, trace.theta, shown
    path = Path(name)
    if name.strip() and (path.suffix.lower() == ".csv" or path.exists()):
        from ..data import read_csv

        if not path.is_file():
            raise InputError(f"--experiment {name!r}: {'not a regular file' if path.exists() else 'no such file'}")
        m = read_csv(path)
        # The run's known loads (its payload metadata) are part of its model.
        return np.asarray(m.t, dtype=float), np.asarray(m.theta, dtype=float), [*m.payloads, *effects]
    raise InputError(f"unknown experiment {name!r} (one of {', '.join(standard)}; or a measurement .csv file)")


def _progress(done: int, total: int) -> None:
    """Frames rendered so far on stderr: one updated line on a terminal, else every 10 %."""
    outputs.checkpoint()
    if sys.stderr.isatty():
        print(f"\rrendering frame {done}/{total}", end="\n" if done == total else "", file=sys.stderr, flush=True)
    elif done == total or done % max(1, math.ceil(total / 10)) == 0:
        print(f"rendered {done}/{total} frames", file=sys.stderr, flush=True)


def run(args) -> int:
    render.check_size(args.width, args.height)
    if args.model == "spatial" or args.orientation_deg is not None:
        from . import render_spatial

        return render_spatial.run(args, _check_out, _animation_out, _progress, MAX_FRAMES)
    effects = [effects_mod.parse_effect(s) for s in args.effect]
    labels = not args.no_labels
    if args.theta_deg is not None:
        limit = math.degrees(THETA_STOP)
        if not (math.isfinite(args.theta_deg) and abs(args.theta_deg) <= limit):
            raise InputError(f"--theta-deg must be a finite angle within ±{limit:g}° "
                             f"(the range the camera frames), got {args.theta_deg!r}")
        out = _check_out(args.out, (".png",), "a picture")
        render.check_available()
        img = render.render_configuration(math.radians(args.theta_deg), effects=effects,
                                          width=args.width, height=args.height, labels=labels)
        render.save_png(img, out)
        print(f"wrote {out} ({args.width}x{args.height} px, theta = {args.theta_deg:g} deg)")
        return 0

    out = _animation_out(args)
    t, theta, shown = _run_of(args.experiment, effects)
    tf, thf = render.playback_samples(t, theta, args.fps, args.slowdown, max_frames=MAX_FRAMES)
    progress = (lambda done, total: outputs.checkpoint()) if args.quiet else _progress
    frames = render.render_run(tf, thf, effects=shown, width=args.width, height=args.height, labels=labels,
                               progress=progress)
    if not args.quiet:
        print(f"writing {out}", file=sys.stderr, flush=True)
    render.save_animation(frames, out, args.fps)
    print(f"wrote {out} ({len(frames)} frames at {args.fps:g} fps, {t[-1] - t[0]:.3f} s of run "
          f"slowed {args.slowdown:g}x)")
    return 0
