"""``end_stop@column_pivot:lower,upper``: hard stops of the platform (docs/conventions.md §7).

MuJoCo: joint range with limits, ``solreflimit`` = (END_STOP_TIMECONST, 1),
``solimplimit`` END_STOP_SOLIMP | analytic model: the same soft-limit law in θ
(``analytic.EndStop``).
"""

from __future__ import annotations

import dataclasses
import math

import mujoco

from .. import analytic
from ..errors import InputError
from .declare import END_STOP, Bounds, Crossval
from .joints import timestep
from .registry import EffectKind, ParamInfo

END_STOP_TIMECONST = 1e-3
"""solreflimit time constant of ``end_stop`` [s] (10 steps of 0.1 ms; damping ratio 1):
stiff (MuJoCo's default is 20 ms), yet resolved by RK4 at 0.1 ms. At 0.5 ms the impacts
of the standard runs agree with the analytic stop to only ~7e-3°, at 1 ms to ~1.5e-3°."""
END_STOP_SOLIMP = (1e-4, 0.9999, 2e-3, 0.5, 2.0)
"""solimplimit of ``end_stop``: the impedance rises from ~0 at contact to 0.9999 at 2 mrad
(0.11°) of penetration. A constant impedance switches the stop force on at once, and
MuJoCo's fixed-step RK4 then resolves contact only to first order in the timestep
(~0.03° error after one bounce at 0.1 ms); with the ramp the force rises smoothly and
the impact is resolved to ~1e-4°. The standard runs overshoot their stop by up to ~0.24°."""
STOP_CLEARANCE = 0.005
"""An end stop is fitted at least this far beyond every run's initial angle [rad]: the
platform starts at rest, so no stop holds it at t = 0."""
CROSSVAL_T_END = 0.3
"""Its cross-validation runs end here [s]: held at a stop, they never reach 25°."""


def _stop_validate(v) -> None:
    if not v["lower"] < v["upper"]:
        raise InputError(f"effect end_stop: need lower < upper, got lower = {v['lower']:g} >= upper = {v['upper']:g} rad")


def _stop_spec(spec, params, where, v) -> None:
    joint = spec.joint(where)
    if joint.limited == mujoco.mjtLimited.mjLIMITED_TRUE:
        raise InputError("effect end_stop given twice")
    joint.range = [v["lower"], v["upper"]]
    joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    joint.solref_limit = [max(END_STOP_TIMECONST, 2 * timestep(spec)), 1.0]
    joint.solimp_limit = list(END_STOP_SOLIMP)


def _stop_analytic(model, where, v):
    if model.end_stops:
        raise InputError("effect end_stop given twice")
    stop = analytic.EndStop(v["lower"], v["upper"], END_STOP_TIMECONST, 1.0, *END_STOP_SOLIMP)
    return dataclasses.replace(model, end_stops=(stop,))


def _start_problem(v, theta0: float) -> str | None:
    if v["lower"] < theta0 < v["upper"]:
        return None
    return f"theta0 = {math.degrees(theta0):g} deg is not between the stops " \
           f"({math.degrees(v['lower']):g}, {math.degrees(v['upper']):g}) deg"


def _stop_bounds(params, bounds, ctx) -> list[Bounds]:
    """The lower and the upper stop's bounds, leaving every initial angle free."""
    lo_pi, hi_pi = params
    th0_min, th0_max = ctx.theta0_range
    lo = Bounds(lo_pi.lower, max(lo_pi.lower + 1e-9, min(lo_pi.upper, th0_min - STOP_CLEARANCE)))
    hi = Bounds(min(hi_pi.upper - 1e-9, max(hi_pi.lower, th0_max + STOP_CLEARANCE)), hi_pi.upper)
    return [lo, hi]


def _stop_grid(params, bounds, ctx) -> list[dict[str, float]]:
    """Each stop at, or just inside, the measured extreme of θ, the other out of reach;
    empty when there is no room between the data and the bounds."""
    lo_b, hi_b = bounds
    th_min, th_max = ctx.theta_range
    uppers = [u for u in (th_max - d for d in (0.0, 0.005, 0.02)) if hi_b.lo <= u <= hi_b.hi]
    lowers = [v for v in (th_min + d for d in (0.0, 0.005, 0.02)) if lo_b.lo <= v <= lo_b.hi]
    neutral = {pi.name: pi.neutral for pi in params}
    grid = [{"lower": neutral["lower"], "upper": u} for u in uppers]
    grid += [{"lower": v, "upper": neutral["upper"]} for v in lowers]
    grid += [{"lower": v, "upper": u} for v, u in zip(lowers[:1], uppers[:1])]
    return grid


STOP = EffectKind(
    name="end_stop",
    doc="hard stops of the platform",
    section="7",
    params=(
        # ±0.45 rad lies beyond the 25° end of the standard runs: out of reach.
        # Plausible: each stop on its own side of level, anywhere out to ±0.45 rad.
        ParamInfo("lower", "rad", -0.45, 0.45, 0.2, neutral=-0.45, doc="lower stop angle",
                  plausible=(-0.45, 0.0)),
        ParamInfo("upper", "rad", -0.45, 0.45, 0.2, neutral=0.45, doc="upper stop angle",
                  plausible=(0.0, 0.45)),
    ),
    joints=("column_pivot",),
    validate=_stop_validate,
    spec_fn=_stop_spec,
    analytic_fn=_stop_analytic,
    once=True,
    start_problem=_start_problem,
    narrow=_stop_bounds,
    grid=_stop_grid,
    signature=None,  # a contact force, switched on by the stop's place: no fixed basis
    crossval=Crossval({"column_pivot": {"lower": -0.24, "upper": 0.24}}, END_STOP, t_end=CROSSVAL_T_END),
)
