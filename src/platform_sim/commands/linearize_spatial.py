"""``platform-sim linearize --model spatial``: the spatial platform's linear model about home.

Prints A (6 × 6), B (6 × 3), the holding forces F* and the poles, with the yaw mode's and
the tilt modes' verdicts (:mod:`platform_sim.spatial.linearize`), as text or, with
``--json``, as one JSON object.
"""

from __future__ import annotations

import json
import math

import numpy as np

from ..errors import InputError
from ..spatial import analytic
from ..spatial.linearize import linearize
from ..spatial.params import SPATIAL


def _model(args) -> analytic.Model:
    if args.theta_deg is not None or args.one_body or args.c2 != "exact":
        raise InputError("--theta-deg, --one-body and --c2 are options of the planar model; "
                         "the spatial one is linearized about home")
    try:
        p = SPATIAL.replace(**dict(args.param)) if args.param else SPATIAL
    except InputError:
        raise
    except TypeError as exc:
        raise InputError(f"--param: {exc}") from None
    if args.no_friction:
        p = p.without_friction()
    if args.no_gravity:
        p = p.without_gravity()
    return analytic.Model(p)


def as_dict(ss, model: analytic.Model) -> dict:
    return {
        "model": "spatial", "about": "home (R = I), at rest",
        "state": ["phi_x [rad]", "phi_y [rad]", "phi_z [rad]", "omega_x [rad/s]", "omega_y [rad/s]", "omega_z [rad/s]"],
        "input": ["F0 - F0* [N]", "F1 - F1* [N]", "F2 - F2* [N]"],
        "A": ss.A.tolist(), "B": ss.B.tolist(), "F_star": ss.F_star.tolist(),
        "eigenvalues": [[float(z.real) + 0.0, float(z.imag) + 0.0] for z in ss.eigenvalues],
        "yaw_rate": ss.yaw_rate, "tilt_max_real_part": ss.tilt_real_max,
        "yaw_stable": bool(ss.yaw_rate < 0), "tilt_stable": bool(ss.tilt_real_max < 0),
        "g": model.params.planar.g, "beta_deg": math.degrees(model.params.beta),
    }


def _matrix(m) -> str:
    return "\n".join("  [" + ", ".join(f"{x:+.8e}" for x in row) + "]" for row in m)


def run(args) -> int:
    model = _model(args)
    ss = linearize(np.eye(3), model)
    if not (np.all(np.isfinite(ss.A)) and np.all(np.isfinite(ss.B))):
        raise InputError("the linearization is not finite: give parameters of the size of Table 1")
    if args.json:
        print(json.dumps(as_dict(ss, model), indent=2))
        return 0
    eig = ", ".join(f"{z.real + 0.0:.6g}{z.imag + 0.0:+.6g}j" for z in ss.eigenvalues)
    print("\n".join([
        f"linearization of the spatial platform about home (beta = {math.degrees(model.params.beta):g} deg, "
        f"g = {model.params.planar.g:g} m/s^2)",
        "state x = (phi [rad], omega [rad/s]): phi the rotation vector of R (world axes), omega the body "
        "angular velocity; input u = F - F* [N], one per leg",
        f"F* (holding forces) = ({', '.join(f'{f:.10g}' for f in ss.F_star)}) N",
        "A =", _matrix(ss.A), "B =", _matrix(ss.B),
        f"eigenvalues = {eig} 1/s",
        f"yaw mode: {ss.yaw_rate:+.6g} 1/s ({'stable' if ss.yaw_rate < 0 else 'unstable: yaw runs off under F*'})",
        f"tilt modes: largest real part {ss.tilt_real_max:+.6g} 1/s "
        f"({'stable' if ss.tilt_real_max < 0 else 'not asymptotically stable'})",
    ]))
    return 0
