"""``platform-sim simulate``: one experiment, written as a measurement CSV (docs/conventions.md §8).

    platform-sim simulate --model {mujoco,analytic,analytic-1body} --theta0-deg X
        [--force N | --force-profile SPEC] [--t-end S] [--no-gravity] [--no-friction] [--effect SPEC]...
        [--payload mass=M,x=X,y=Y]...
        [--rate HZ] [--noise-deg SIGMA] [--quantum-deg Q] [--seed N]
        [--name NAME] [--hide-effects] --out FILE.csv

The platform starts at rest at θ0 with the force F held from t = 0. Without --t-end the
run ends at |θ| = 25° (or at ``synthesis.T_MAX`` = 5 s); a start or a pose beyond the
mechanism's reach (|θ| > 90°, past vertical) is refused. The true θ is sampled by the
sensor (:mod:`sensor`) and written in the format of docs/conventions.md §6, with the metadata ``name``, ``gravity``
and ``notes`` (the full command line, and the effects). ``--hide-effects`` keeps the
command line and effects out of the file, for blind test data. ``--force-profile`` replaces
the constant force by a step, square wave, chirp, PRBS or a CSV of (t, force)
(:mod:`force_profiles`), updated at the sample times and held between them; it and a
nonzero ``--force`` exclude each other (the profiles take an ``offset``). ``--payload``
is a known load: applied to the model like ``--effect payload:...`` and stated in the
file's ``payload`` metadata (docs/conventions.md §6), which every command applies to the
run; an ``--effect payload:...`` stays unstated (hidden with ``--hide-effects``).
"""

from __future__ import annotations

import argparse
import math
import shlex

from .. import effects as fx, force_profiles
from ..data import MIN_SAMPLES, parse_payloads, write_csv
from ..errors import InputError
from ..outputs import check_out_file
from ..sensor import Sensor
from ..synthesis import MODELS, T_END_MAX, T_MAX, make_measurement
from ..spatial.runs import MODELS as SPATIAL_MODELS
from . import simulate_spatial

# tests/test_diagnose.py and validation/benchmarks/bench_diagnose.py still import
# make_measurement from here; new code imports it from platform_sim.synthesis.


def add_arguments(parser) -> None:
    parser.add_argument("--model", choices=(*MODELS, *SPATIAL_MODELS), default="mujoco",
                        help="mujoco (default), the analytic three-body or one-body model; spatial or "
                             "spatial-analytic: the three-legged platform (docs/conventions.md §10)")
    parser.add_argument("--theta0-deg", type=float, default=None, metavar="X",
                        help="initial platform angle [deg] (required with the planar models); the platform starts at rest")
    parser.add_argument("--force", type=float, default=0.0, metavar="N", help="constant motor force [N] (default 0)")
    parser.add_argument("--force-profile", default=None, metavar="SPEC",
                        help="a time-varying force instead: step:level=L,at=T | square:amp=A,freq_hz=F | "
                             "chirp:amp=A,f0_hz=F0,f1_hz=F1[,t1=T] | prbs:amp=A,period=P[,seed=S] "
                             "(each [,offset=F0]) | csv:FILE (columns t, force); updated at the sample times")
    parser.add_argument("--t-end", type=float, default=None, metavar="S",
                        help=f"end time [s], at most {T_END_MAX:g}; default: until |theta| = 25 deg, or at "
                             f"{T_MAX:g} s if it never gets there. A run whose platform would pass vertical "
                             "(|theta| > 90 deg) is refused")
    parser.add_argument("--no-gravity", action="store_true", help="switch gravity off")
    parser.add_argument("--no-friction", action="store_true", help="switch the viscous friction of Table 1 off")
    parser.add_argument("--effect", action="append", default=[], metavar="SPEC",
                        help="an effect, name[@where]:param=value,... (repeatable; docs/conventions.md §7)")
    parser.add_argument("--payload", action="append", default=[], metavar="mass=M,x=X,y=Y",
                        help="a known load on the platform [kg, m in its frame] (repeatable): applied to the model "
                             "and written to the file's payload metadata, which every command applies to the run")
    parser.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="sample rate [Hz] (default 1000)")
    parser.add_argument("--noise-deg", type=float, default=0.0, metavar="SIGMA",
                        help="standard deviation of the Gaussian angle noise [deg] (default 0)")
    parser.add_argument("--quantum-deg", type=float, default=0.0, metavar="Q",
                        help="angle quantization step [deg] (default 0: none)")
    parser.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the noise (default 0)")
    parser.add_argument("--name", default=None, help="experiment name in the metadata (default: the file's stem)")
    parser.add_argument("--hide-effects", action="store_true",
                        help="leave the command line and effects out of the file's notes (blind data)")
    simulate_spatial.add_arguments(parser)
    parser.add_argument("--out", required=True, metavar="FILE.csv", help="the measurement file to write")


def command_line(args: argparse.Namespace) -> str:
    """The command line that reproduces this run, every option spelt out."""
    argv = ["platform-sim", "simulate", "--model", args.model, "--theta0-deg", repr(args.theta0_deg),
            "--force", repr(args.force)]
    if args.force_profile is not None:
        argv += ["--force-profile", args.force_profile]
    if args.t_end is not None:
        argv += ["--t-end", repr(args.t_end)]
    argv += ["--no-gravity"] * args.no_gravity + ["--no-friction"] * args.no_friction
    for spec in args.effect:
        argv += ["--effect", spec]
    for spec in args.payload:
        argv += ["--payload", spec]
    argv += ["--rate", repr(args.rate), "--noise-deg", repr(args.noise_deg), "--quantum-deg", repr(args.quantum_deg),
             "--seed", str(args.seed)]
    if args.name is not None:
        argv += ["--name", args.name]
    argv += ["--out", str(args.out)]
    return shlex.join(argv)


def _payload(spec: str) -> list:
    try:
        return parse_payloads(spec)
    except InputError as exc:
        raise InputError(f"--payload {spec!r}: {str(exc).split(': ', 1)[-1]}") from None


def run(args: argparse.Namespace) -> int:
    if args.model in SPATIAL_MODELS:
        return simulate_spatial.run(args)
    if args.theta0_deg is None:
        raise InputError("platform-sim simulate: the following arguments are required: --theta0-deg")
    if args.leg_force or any((args.roll_deg, args.pitch_deg, args.yaw_deg)):
        raise InputError("--leg-force, --roll-deg, --pitch-deg and --yaw-deg are options of the spatial models "
                         "(--model spatial or spatial-analytic)")
    out = check_out_file(args.out, "--out")
    effects = [fx.parse_effect(spec) for spec in args.effect]
    payloads = [load for spec in args.payload for load in _payload(spec)]
    if args.seed < 0:
        raise InputError(f"--seed must be >= 0, got {args.seed}")
    sensor = Sensor.from_degrees(args.rate, args.noise_deg, args.quantum_deg, args.seed)
    force = args.force
    if args.force_profile is not None:
        if args.force != 0:
            raise InputError("--force and --force-profile exclude each other (give the profile an offset)")
        force = force_profiles.parse(args.force_profile, hold=1.0 / args.rate, t_end=args.t_end)
    if args.hide_effects:
        notes = "simulated by platform-sim; the model and its effects are withheld (blind data)"
    else:
        notes = f"command: {command_line(args)}\neffects: {'; '.join(map(str, effects)) or 'none'}"
    m = make_measurement(
        args.model, math.radians(args.theta0_deg), force, t_end=args.t_end,
        gravity=not args.no_gravity, friction=not args.no_friction, effects=effects, sensor=sensor,
        name=args.name or out.stem, notes=notes, payloads=payloads,
    )
    if m.n < MIN_SAMPLES:
        raise InputError(f"the run gives only {m.n} samples at {args.rate:g} Hz (need {MIN_SAMPLES}): raise --rate or --t-end")
    write_csv(out, m)
    print(f"wrote {out}: {m.n} samples, t = 0 .. {m.t[-1]:.4g} s, "
          f"theta {math.degrees(m.theta.min()):.3f} .. {math.degrees(m.theta.max()):.3f} deg")
    return 0
