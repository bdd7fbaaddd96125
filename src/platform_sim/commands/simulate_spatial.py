"""``platform-sim simulate --model spatial|spatial-analytic``: one spatial run as a run CSV.

    platform-sim simulate --model spatial [--roll-deg X] [--pitch-deg Y] [--yaw-deg Z]
        [--leg-force SPEC --leg-force SPEC --leg-force SPEC] [--t-end S] [--rate HZ]
        [--no-gravity] [--no-friction] [--name NAME] --out FILE.csv

The columns are those of ``validate --model spatial``'s run files: t, roll, pitch, yaw
[deg], S0, S1, S2 [m], one row per sample at --rate (:mod:`platform_sim.spatial.runfiles`).
"""

from __future__ import annotations

import math
import shlex

import numpy as np

from ..errors import InputError
from ..outputs import check_out_file
from ..spatial import runfiles, runs, stops

PLANAR_ONLY = {"theta0_deg": None, "force": 0.0, "force_profile": None, "effect": [], "noise_deg": 0.0,
               "quantum_deg": 0.0, "hide_effects": False}
"""Options of the planar models, with the value that means "not given"."""


def add_arguments(parser) -> None:
    """The spatial options (they are also listed, and refused, with the planar models)."""
    for axis in ("roll", "pitch", "yaw"):
        parser.add_argument(f"--{axis}-deg", type=float, default=0.0, metavar="X",
                            help=f"spatial: start {axis} [deg] (default 0); R = Rz(yaw) Ry(pitch) Rx(roll)")
    parser.add_argument("--leg-force", action="append", default=[], metavar="SPEC",
                        help="spatial: one leg's force, given three times (legs 0, 1, 2): a number [N], "
                             "'hold' (F*, the equal force that holds home) or a force profile as --force-profile")


def run(args) -> int:
    for name, unset in PLANAR_ONLY.items():
        if getattr(args, name) != unset:
            raise InputError(f"--{name.replace('_', '-')} is an option of the planar models; the spatial model "
                             "takes --roll-deg, --pitch-deg, --yaw-deg and --leg-force")
    out = check_out_file(args.out, "--out")
    t_end = stops.T_END if args.t_end is None else args.t_end
    rate = args.rate
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"--rate must be a positive number of Hz, got {rate!r}")
    forces, labels = runs.leg_forces(args.leg_force, rate=rate, t_end=t_end)
    trace, period = runs.simulate(args.model, *(math.radians(a) for a in (args.roll_deg, args.pitch_deg, args.yaw_deg)),
                                  forces, t_end=t_end, rate=rate, gravity=not args.no_gravity,
                                  friction=not args.no_friction)
    argv = ["platform-sim", "simulate", "--model", args.model, "--roll-deg", repr(args.roll_deg),
            "--pitch-deg", repr(args.pitch_deg), "--yaw-deg", repr(args.yaw_deg)]
    for spec in args.leg_force:
        argv += ["--leg-force", spec]
    argv += ["--t-end", repr(t_end), "--rate", repr(rate)] + ["--no-gravity"] * args.no_gravity \
        + ["--no-friction"] * args.no_friction + ["--out", str(args.out)]
    notes = [f"model: {args.model}", f"command: {shlex.join(argv)}",
             f"start: roll {args.roll_deg:g}, pitch {args.pitch_deg:g}, yaw {args.yaw_deg:g} deg, at rest",
             f"forces: {'; '.join(labels)} (legs 0-2)", f"stop: {stops.describe(trace.stop, float(trace.t[-1]))}"]
    n = runfiles.write_csv(out, args.name or out.stem, trace, notes, period)
    e = np.degrees(trace.euler)
    print(f"wrote {out}: {n} samples, t = 0 .. {trace.t[-1]:.4g} s; roll {e[:, 0].min():.3f} .. {e[:, 0].max():.3f}, "
          f"pitch {e[:, 1].min():.3f} .. {e[:, 1].max():.3f}, yaw {e[:, 2].min():.3f} .. {e[:, 2].max():.3f} deg; "
          f"{stops.describe(trace.stop, float(trace.t[-1]))}")
    return 0
