"""``platform-sim stabilize``: the platform on a moving base, closed loop (CONVENTIONS §9).

Thin: parses the options, calls :mod:`platform_sim.stabilize.bench`, prints a summary;
progress on stderr unless ``--quiet``. A plant that leaves the mechanism's range, or that
MuJoCo cannot run, is a failed check: the outputs are written, then exit 1.
"""

from __future__ import annotations

import argparse
import math
import sys

from .. import outputs
from ..errors import CheckFailed
from ..stabilize import bench, controllers, sensors
from .argtypes import finite_number, name_value


_number = finite_number()


def _whole(text: str) -> int:
    """A whole number (``1e4`` is read as 10000)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not (math.isfinite(value) and value == int(value)):
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}")
    return int(value)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--disturbance", action="append", required=True, metavar="SPEC",
                        help="base motion, e.g. pitch_sine:amp_deg=1,freq_hz=2, bounce_sine:amp_mm=2,freq_hz=5, "
                             "pitch_chirp:amp_deg=A,f0_hz=F0,f1_hz=F1, gait[:freq_hz=2,pitch_deg=3,bounce_mm=5,"
                             "impact_deg=0.5], csv:FILE; repeatable, they add up")
    parser.add_argument("--controller", choices=controllers.CONTROLLERS, required=True,
                        help="hold (the holding force, no feedback), lqr or pid")
    parser.add_argument("--theta-ref-deg", type=_number, default=0.0, metavar="X",
                        help="reference angle of the camera [deg] (default 0)")
    parser.add_argument("--control-rate", type=_number, default=1000.0, metavar="HZ",
                        help="control rate [Hz] (default 1000; one period of computation delay)")
    parser.add_argument("--force-limit", type=_number, default=2.0, metavar="N",
                        help="motor force saturation [N] (default 2)")
    parser.add_argument("--sensor", choices=sensors.SENSORS, default="default",
                        help="ideal: the true state (the one period of computation delay stays); default: a platform "
                             "gyro with noise, bias and bandwidth, and the relative encoder")
    parser.add_argument("--model", metavar="FILE.xml",
                        help="design the controller on this MJCF model (e.g. platform_updated.xml from diagnose) "
                             "instead of the nominal model: its smooth effects and an actuator lag enter the "
                             "linearization, its dry friction is left out of it and compensated, an end stop out of "
                             "reach is left out; the plant stays the one of --effect")
    parser.add_argument("--no-friction-compensation", action="store_true",
                        help="with --model: do not compensate the dry friction the linear design leaves out")
    parser.add_argument("--gyro-rate", type=_number, metavar="HZ",
                        help="sampling rate of the default gyros [Hz], the control rate divided by a whole number "
                             "(default: the control rate)")
    parser.add_argument("--accelerometer", action="store_true",
                        help="with --sensor default: fuse a platform accelerometer (complementary filter, 0.05 Hz) "
                             "into the camera angle against the gyro's drift")
    parser.add_argument("--encoder-rate", type=_number, metavar="HZ",
                        help="sampling rate of the default relative encoder (4096 counts/rev) [Hz], the control rate "
                             "divided by a whole number (default: the control rate)")
    parser.add_argument("--follow", action="store_true",
                        help="with --sensor default: follow mode, the encoder's theta sets the camera angle below "
                             "0.05 Hz (the mechanism stays centred on theta_ref, the gyro's drift is bounded; the "
                             "camera follows the base's pitch below that corner)")
    parser.add_argument("--base-imu", action="store_true",
                        help="a base IMU (gyro) too, and base-rate feedforward in lqr and pid")
    parser.add_argument("--effect", action="append", default=[], metavar="SPEC",
                        help="a mechanism effect of the plant (CONVENTIONS §7), e.g. payload:mass=0.015,x=0.01,y=0; "
                             "the controller is designed on the nominal model, or on --model; repeatable")
    parser.add_argument("--gain", type=name_value, action="append", default=[], metavar="NAME=VALUE",
                        help="an LQR weight (q_angle, q_rate, q_integral, r, r_delta) or PID gain (kp, ki, kd); repeatable")
    parser.add_argument("--t-end", type=_number, default=2.0, metavar="S",
                        help=f"run length [s] (default 2, at most {bench.MAX_T_END:g}, at least 10 control periods)")
    parser.add_argument("--physics-step", type=_number, metavar="S",
                        help="physics step [s], at most 1 ms (default: the control period, in as few whole steps of at most 1 ms as it takes)")
    parser.add_argument("--seed", type=_whole, default=0, help="seed of the sensor noise, a whole number >= 0 (default 0)")
    parser.add_argument("--sweep", action="store_true",
                        help="also measure the attenuation against frequency (0.1 deg pitch, ideal sensor) over "
                             "the linear closed-loop prediction: rejection.png and metrics.json 'sweep'")
    parser.add_argument("--animate", action="store_true",
                        help="also write animation.gif: the mechanism on its moving base (first second, 5x slower)")
    parser.add_argument("--monte-carlo", type=_whole, metavar="N",
                        help=f"also run N plants (1 to {bench.MAX_PLANTS}) drawn from the parameter intervals of "
                             "--diagnosis: median, 95th percentile, worst and the share unstable")
    parser.add_argument("--diagnosis", metavar="FILE", help="a diagnosis.json of platform-sim diagnose (for --monte-carlo)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")


def run(args) -> int:
    outputs.check_out_dir(args.out)
    settings = bench.Settings(
        disturbances=tuple(args.disturbance), controller=args.controller, theta_ref=math.radians(args.theta_ref_deg),
        control_rate=args.control_rate, force_limit=args.force_limit, sensor=args.sensor,
        effects=tuple(args.effect), t_end=args.t_end, seed=args.seed, gains=dict(args.gain), sweep=args.sweep,
        monte_carlo=args.monte_carlo, diagnosis=args.diagnosis, model=args.model,
        friction_compensation=not args.no_friction_compensation, animate=args.animate, base_imu=args.base_imu,
        gyro_rate=args.gyro_rate, accelerometer=args.accelerometer, encoder_rate=args.encoder_rate,
        follow=args.follow, physics_step=args.physics_step,
    )

    def progress(line: str) -> None:
        if not args.quiet:
            print(f"stabilize: {line}", file=sys.stderr, flush=True)

    res = bench.run(settings, progress)
    names = bench.write(res, args.out, progress)
    m = res.metrics.get("steady", res.metrics)

    def show(v, unit=""):
        return "n/a" if v is None else f"{v:.4g}{unit}"

    print(f"{res.controller.name}, steady window: rate attenuation {show(m.get('attenuation_rate'))}, "
          f"jitter {show(m.get('platform_angle_jitter_rms_deg'), ' deg')}, "
          f"blur p95 {show(m.get('blur_px_p95_any_phase'), ' px')} (any phase); "
          f"force peak {show(res.metrics.get('force_peak_n'), ' N')}, "
          f"saturated {100 * (res.metrics.get('saturated_fraction') or 0):.1f} %")
    g = res.design.margins
    if g is not None:
        print(f"margins: gain {show(g.gain_margin_db, ' dB')}, phase {show(g.phase_margin_deg, ' deg')}, "
              f"delay {show(None if g.delay_margin_s is None else 1e3 * g.delay_margin_s, ' ms')}, "
              f"|S|max {show(g.s_max)}, crossover {show(g.crossover_hz, ' Hz')}")
    if res.monte_carlo is not None:
        mc = res.monte_carlo
        b = mc["summary"].get("blur_px_p95_any_phase")
        print(f"monte carlo, {mc['n']} plants: {mc['unstable']} unstable"
              + (f"; blur p95 median {b['p50']:.3g} px, 95th percentile {b['p95']:.3g} px, worst {b['worst']:.3g} px"
                 if b else ""))
    print(f"wrote {', '.join(names)} to {args.out}")
    if res.failure:
        raise CheckFailed(f"the plant failed: {res.failure}")
    return 0
