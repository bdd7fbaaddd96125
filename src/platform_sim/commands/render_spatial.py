"""``platform-sim render --model spatial``: a PNG of the spatial platform at an orientation,
or an animation of a spatial standard experiment (run on MuJoCo) or of a spatial run CSV."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from .. import render
from ..errors import InputError


def _orientation(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(x) for x in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) and abs(v) <= 90 for v in values):
        raise InputError(f"--orientation-deg must be ROLL,PITCH,YAW in degrees, each within ±90, got {text!r}")
    return values


def _run_of(name: str):
    """(t [s], quaternions (n, 4)) of a spatial standard experiment or a spatial run CSV."""
    from ..spatial import experiments, rotations, runfiles

    names = [e.name for e in experiments.STANDARD]
    if name in names:
        trace = experiments.run_mujoco(experiments.standard(name))
        return trace.t, trace.quat
    path = Path(name)
    if name.strip() and (path.suffix.lower() == ".csv" or path.exists()):
        if not path.is_file():
            raise InputError(f"--experiment {name!r}: {'not a regular file' if path.exists() else 'no such file'}")
        run = runfiles.read_csv(path)
        return run.t, rotations.matrix_to_quat(rotations.from_euler(*run.euler.T))
    raise InputError(f"unknown spatial experiment {name!r} (one of {', '.join(names)}; or a spatial run .csv file)")


def run(args, check_out, animation_out, progress_fn, max_frames: int) -> int:
    from ..spatial import render as spatial_render
    from ..spatial import rotations

    if args.model != "spatial":
        raise InputError("--orientation-deg is for --model spatial (the planar platform takes --theta-deg)")
    if args.theta_deg is not None:
        raise InputError("--theta-deg is for the planar platform; the spatial one takes --orientation-deg")
    if args.effect:
        raise InputError("--effect is not available for the spatial platform")
    labels = not args.no_labels
    if args.orientation_deg is not None:
        roll, pitch, yaw = _orientation(args.orientation_deg)
        out = check_out(args.out, (".png",), "a picture")
        render.check_available()
        R = rotations.from_euler(*(math.radians(a) for a in (roll, pitch, yaw)))
        img = spatial_render.render_orientation(R, width=args.width, height=args.height, labels=labels)
        render.save_png(img, out)
        print(f"wrote {out} ({args.width}x{args.height} px, roll {roll:g}, pitch {pitch:g}, yaw {yaw:g} deg)")
        return 0
    out = animation_out(args)
    t, quats = _run_of(args.experiment)
    tf, qf = spatial_render.playback(np.asarray(t, float), np.asarray(quats, float), args.fps, args.slowdown,
                                     max_frames=max_frames)
    progress = None if args.quiet else progress_fn
    frames = spatial_render.render_run(tf, qf, width=args.width, height=args.height, labels=labels,
                                       progress=progress)
    if progress:
        print(f"writing {out}", file=sys.stderr, flush=True)
    render.save_animation(frames, out, args.fps)
    print(f"wrote {out} ({len(frames)} frames at {args.fps:g} fps, {t[-1] - t[0]:.3f} s of run "
          f"slowed {args.slowdown:g}x)")
    return 0
