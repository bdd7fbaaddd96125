"""``platform-sim linearize``: the state-space model about an equilibrium θ*
(``--model spatial``: of the spatial platform about home).

Prints A, B, the holding force F*, the natural frequency, the damping ratio and the
open-loop stability of θ* (see :mod:`platform_sim.linearize`), as text or, with
``--json``, as one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from .. import analytic, mechanism
from ..errors import InputError
from ..linearize import THETA_RANGE, StateSpace, linearize
from ..params import PAPER
from .argtypes import finite_number, name_value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--theta-deg", type=finite_number(" of degrees"), default=None, metavar="X",
                        help=f"equilibrium platform angle theta* [deg], |X| <= {math.degrees(THETA_RANGE):g} "
                             "(required with the planar model)")
    parser.add_argument("--model", choices=mechanism.NAMES, default="planar",
                        help="planar (default) or the spatial platform about home (docs/conventions.md §10)")
    parser.add_argument("--no-friction", action="store_true", help="the four viscous coefficients set to zero")
    parser.add_argument("--no-gravity", action="store_true", help="g = 0 (then F* = 0)")
    parser.add_argument("--one-body", action="store_true", help="the one-body model (motor body and shaft massless)")
    parser.add_argument("--c2", choices=("exact", "paper"), default="exact",
                        help="damp the shaft pin on theta_dot - alpha_dot (exact) or alpha_dot (eq. 22)")
    parser.add_argument("--param", type=name_value, action="append", default=[], metavar="NAME=VALUE",
                        help="override a Table 1 parameter (SI units), e.g. --param m_sh=0.02; repeatable")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")


def _model(args) -> analytic.Model:
    p = PAPER.replace(**dict(args.param)) if args.param else PAPER
    if args.no_friction:
        p = p.without_friction()
    if args.no_gravity:
        p = p.without_gravity()
    return analytic.Model(params=p, bodies=1 if args.one_body else 3, c2=args.c2)


def _has_friction(model: analytic.Model) -> bool:
    return any(getattr(model.params, c) > 0 for c in ("c1", "c2", "c3", "c4"))


def _finite_or_none(x: float):
    return None if not math.isfinite(x) else float(x)


def as_dict(ss: StateSpace, model: analytic.Model) -> dict:
    """The state-space model as plain JSON types (NaN → null)."""
    return {
        "theta_star_deg": math.degrees(ss.theta_star),
        "theta_star": ss.theta_star,
        "F_star": ss.F_star,
        "A": ss.A.tolist(),
        "B": ss.B.tolist(),
        "C": ss.C.tolist(),
        "D": ss.D.tolist(),
        "state": ["theta - theta_star [rad]", "theta_dot [rad/s]"],
        "input": "F - F_star [N]",
        "M": ss.M,
        "c_eff": ss.c_eff,
        "stiffness": ss.stiffness,
        "dS_dtheta": ss.Q_per_F,
        "eigenvalues": [[float(z.real) + 0.0, float(z.imag) + 0.0] for z in ss.eigenvalues],
        "wn": _finite_or_none(ss.wn),
        "zeta": _finite_or_none(ss.zeta),
        "stable": ss.stable,
        "stability": ss.stability,
        "model": {"bodies": model.bodies, "c2": model.c2, "friction": _has_friction(model), "g": model.params.g},
    }


def _matrix(m) -> str:
    return "[" + ", ".join("[" + ", ".join(f"{x:.10g}" for x in row) + "]" for row in m) + "]"


_VERDICT = {
    "asymptotically stable": "yes (asymptotically stable: both poles in Re < 0)",
    "marginally stable": "marginally (a pole on the imaginary axis, none in Re > 0)",
    "unstable": "no (unstable: a pole in Re > 0, or a double pole at 0)",
}


def _text(ss: StateSpace, model: analytic.Model) -> str:
    p = model.params
    friction = "on" if _has_friction(model) else "off"
    eig = ", ".join(f"{z.real + 0.0:.6g}{z.imag + 0.0:+.6g}j" for z in ss.eigenvalues)
    if math.isfinite(ss.wn):
        wn = f"{ss.wn:.6g} rad/s ({ss.wn / (2 * math.pi):.6g} Hz)"
        zeta = f"{ss.zeta:.6g}"
    else:
        wn = zeta = f"undefined (stiffness {ss.stiffness:.3g} N m/rad <= 0)"
    lines = [
        f"linearization about theta* = {math.degrees(ss.theta_star):g} deg "
        f"({model.bodies}-body model, c2 {model.c2}, friction {friction}, g = {p.g:g} m/s^2)",
        "state x = (theta - theta* [rad], theta_dot [rad/s]), input u = F - F* [N]",
        f"F* (holding force) = {ss.F_star:.10g} N",
        f"A = {_matrix(ss.A)}",
        f"B = {_matrix(ss.B)}",
        f"M = {ss.M:.10g} kg m^2, c_eff = {ss.c_eff:.10g} N m s/rad, "
        f"stiffness k = U'' - S'' F* = {ss.stiffness:.10g} N m/rad",
        f"eigenvalues = {eig} 1/s",
        f"natural frequency wn = {wn}",
        f"damping ratio zeta = {zeta}",
        f"open-loop stable: {_VERDICT[ss.stability]}",
    ]
    return "\n".join(lines)


def _linearize(args, model: analytic.Model) -> StateSpace:
    """:func:`linearize`, with parameters too large for floating point rejected as bad input."""
    given = " ".join(f"--param {k}={v:g}" for k, v in args.param) or "the parameters"
    try:
        with np.errstate(over="raise", invalid="raise", divide="raise"):
            ss = linearize(math.radians(args.theta_deg), model)
    except (OverflowError, FloatingPointError, ZeroDivisionError, np.linalg.LinAlgError) as exc:
        raise InputError(f"{given}: the linearization overflows ({type(exc).__name__}); "
                         "give values of the size of Table 1") from None
    if not all(np.all(np.isfinite(x)) for x in (ss.A, ss.B, ss.F_star)):
        raise InputError(f"{given}: the linearization is not finite (A, B or F* overflows); "
                         "give values of the size of Table 1")
    return ss


def run(args) -> int:
    if args.model == "spatial":
        from . import linearize_spatial

        return linearize_spatial.run(args)
    if args.theta_deg is None:
        raise InputError("platform-sim linearize: the following arguments are required: --theta-deg")
    model = _model(args)
    ss = _linearize(args, model)
    if args.json:
        print(json.dumps(as_dict(ss, model), indent=2))
    else:
        print(_text(ss, model))
    return 0
