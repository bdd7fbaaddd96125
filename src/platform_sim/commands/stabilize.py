"""``platform-sim stabilize``: the platform on a moving base, closed loop (CONVENTIONS §9).

Thin: parses the options, calls :mod:`platform_sim.stabilize.bench`, prints a summary.
"""

from __future__ import annotations

import argparse
import math

from .. import outputs
from ..stabilize import bench, controllers, sensors
from .argtypes import finite_number, name_value


_number = finite_number()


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
                        help="ideal: the true state; default: a platform gyro with noise, bias and bandwidth, "
                             "and the relative encoder")
    parser.add_argument("--model", metavar="FILE.xml",
                        help="design the controller on this MJCF model (e.g. platform_updated.xml from diagnose) "
                             "instead of the nominal model; the plant stays the one of --effect")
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
                             "the controller is still designed on the nominal model; repeatable")
    parser.add_argument("--gain", type=name_value, action="append", default=[], metavar="NAME=VALUE",
                        help="an LQR weight (q_angle, q_rate, q_integral, r) or PID gain (kp, ki, kd); repeatable")
    parser.add_argument("--t-end", type=_number, default=2.0, metavar="S", help="run length [s] (default 2)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")
    parser.add_argument("--sweep", action="store_true",
                        help="also measure the attenuation against frequency (0.1 deg pitch, ideal sensor) over "
                             "the linear closed-loop prediction: rejection.png and metrics.json 'sweep'")
    parser.add_argument("--animate", action="store_true",
                        help="also write animation.gif: the mechanism on its moving base (first second, 5x slower)")
    parser.add_argument("--monte-carlo", type=int, default=0, metavar="N",
                        help="also run N plants drawn from the parameter intervals of --diagnosis, in one batch")
    parser.add_argument("--diagnosis", metavar="FILE", help="a diagnosis.json of platform-sim diagnose (for --monte-carlo)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")


def run(args) -> int:
    outputs.check_out_dir(args.out)
    settings = bench.Settings(
        disturbances=tuple(args.disturbance), controller=args.controller, theta_ref=math.radians(args.theta_ref_deg),
        control_rate=args.control_rate, force_limit=args.force_limit, sensor=args.sensor,
        effects=tuple(args.effect), t_end=args.t_end, seed=args.seed, gains=dict(args.gain), sweep=args.sweep,
        monte_carlo=args.monte_carlo, diagnosis=args.diagnosis, model=args.model, animate=args.animate, base_imu=args.base_imu, gyro_rate=args.gyro_rate, accelerometer=args.accelerometer,
        encoder_rate=args.encoder_rate, follow=args.follow,
    )
    res = bench.run(settings)
    names = bench.write(res, args.out)
    m = res.metrics
    def show(v, unit=""):
        return "n/a" if v is None else f"{v:.4g}{unit}"

    print(f"{res.controller.name}: rate attenuation {show(m['attenuation_rate'])}, "
          f"blur p95 {show(m['blur_px_p95'], ' px')}, "
          f"force peak {m['force_peak_n']:.3g} N, saturated {100 * m['saturated_fraction']:.1f} %")
    if res.monte_carlo is not None:
        b = res.monte_carlo["summary"]["blur_px_p95"]
        print(f"monte carlo, {res.monte_carlo['n']} plants: blur p95 median {b['p50']:.3g} px, worst {b['max']:.3g} px")
    print(f"wrote {', '.join(names)} to {args.out}")
    return 0
