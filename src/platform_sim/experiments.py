"""The standard experiments of paper §5 (docs/conventions.md §5), run on either model.

An :class:`Experiment` says what is done to the platform (start angle, force, gravity,
friction, load). :func:`run_mujoco` and :func:`run_analytic` run it on the MuJoCo model
and on the analytic model with the same parameters and the same effects, and return the
platform angle on the MuJoCo step grid, so that the two can be compared sample by sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

import numpy as np

from . import analytic, mjcf, simulation
from . import effects as fx
from .effects import make_effect
from .params import PAPER, Params
from .reference import PUSH_FORCE, THETA_LIMIT
from .trace import Trace


@dataclass(frozen=True)
class Experiment:
    """One run of the platform from rest.

    Attributes:
        name: identifier, e.g. ``push_gravity_friction``.
        theta0: start angle [rad].
        force: constant motor force [N], or a function of t [s] → force [N].
        gravity: gravity on.
        friction: the viscous friction of Table 1 on.
        payloads: extra point masses on the platform (the paper's "larger load").
        t_end: end time [s]; None runs until |θ| = 25°.
    """

    name: str
    theta0: float
    force: float | Callable = 0.0
    gravity: bool = True
    friction: bool = True
    payloads: tuple[analytic.Payload, ...] = ()
    t_end: float | None = None

    def params(self, base: Params = PAPER) -> Params:
        """The parameters of this experiment (friction and gravity switched)."""
        p = base if self.friction else base.without_friction()
        return p if self.gravity else p.without_gravity()


def payload_effects(payloads: Iterable[analytic.Payload]) -> list:
    """The catalogue's ``payload`` effects for these point masses."""
    return [make_effect("payload", None, mass=pl.mass, x=pl.x, y=pl.y) for pl in payloads]


def build_mujoco(exp: Experiment, base: Params = PAPER, effects: Sequence = ()):
    """The compiled MuJoCo model for ``exp`` (with its payloads and ``effects``)."""
    return mjcf.build_model(exp.params(base), effects=[*payload_effects(exp.payloads), *effects])


def run_mujoco(exp: Experiment, base: Params = PAPER, effects: Sequence = (), model=None) -> Trace:
    """Runs ``exp`` on the MuJoCo model; θ at every step until |θ| = 25° or t_end."""
    p = exp.params(base)
    model = build_mujoco(exp, base, effects) if model is None else model
    run = simulation.simulate(model, exp.theta0, exp.force, p=p, t_end=exp.t_end)
    extra = {k: getattr(run, k) for k in ("alpha", "S", "loop_gap", "energy", "force")}
    return Trace(run.t, run.theta, run.dtheta, extra)


def analytic_model(
    exp: Experiment, base: Params = PAPER, *, bodies: int = 3, c2: str = "exact", eq44_sign: int = 1,
    effects: Sequence = (),
) -> analytic.Model:
    """The analytic model for ``exp``, with the same payloads and effects as MuJoCo's."""
    model = analytic.Model(
        params=exp.params(base), bodies=bodies, c2=c2, eq44_sign=eq44_sign, payloads=exp.payloads
    )
    return fx.on_analytic(model, effects)


def run_analytic(
    exp: Experiment, t: np.ndarray | None = None, base: Params = PAPER, *, bodies: int = 3,
    c2: str = "exact", eq44_sign: int = 1, effects: Sequence = (),
) -> Trace:
    """Integrates ``exp`` on the analytic model, reported at the times ``t`` [s]."""
    model = analytic_model(exp, base, bodies=bodies, c2=c2, eq44_sign=eq44_sign, effects=effects)
    return analytic.simulate(model, exp.theta0, exp.force, t_end=exp.t_end, t_eval=t)


def standard_experiments() -> list[Experiment]:
    """Every dynamic experiment of docs/conventions.md §5, named ``kind_gravity_friction``.

    ``fall`` from −13° (also with the "larger load" of Fig. 4), and ``push`` / ``pull``
    from ∓13° at ±0.2 N, each with gravity off/on and friction off/on (Figs. 5 and 6).
    """
    exps = [
        Experiment("fall", -THETA_LIMIT),
        Experiment("fall_load_20g", -THETA_LIMIT, payloads=(analytic.Payload(0.020, 0.0, 0.010),)),
        Experiment("fall_load_50g", -THETA_LIMIT, payloads=(analytic.Payload(0.050, 0.0, 0.010),)),
    ]
    for kind, theta0, force in (("push", -THETA_LIMIT, PUSH_FORCE), ("pull", THETA_LIMIT, -PUSH_FORCE)):
        for gravity in (False, True):
            for friction in (False, True):
                name = f"{kind}_{'gravity' if gravity else 'nogravity'}_{'friction' if friction else 'nofriction'}"
                exps.append(Experiment(name, theta0, force, gravity=gravity, friction=friction))
    return exps


def standard(name: str) -> Experiment:
    """The standard experiment called ``name`` (see :func:`standard_experiments`).

    Raises:
        KeyError: no standard experiment has that name.
    """
    for exp in standard_experiments():
        if exp.name == name:
            return exp
    raise KeyError(f"no standard experiment {name!r} (known: {', '.join(e.name for e in standard_experiments())})")
