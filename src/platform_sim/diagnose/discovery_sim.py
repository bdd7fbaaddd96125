"""The discovered term in the MuJoCo model (:mod:`.discovery` step 4): the affine part as
an actuator of the spec, the whole term simulated forward, and the output-error refinement
of its coefficients."""

from __future__ import annotations

import math
from typing import Sequence

import mujoco
import numpy as np
from scipy.optimize import least_squares

from .. import effects as fx
from .. import kinematics, simulation
from .budget import Budget
from .candidates import dynamic, effect_key
from .discovery_library import Term, Vars, cogging_terms
from .rollouts import SampleGrid, build_spec, controls, measured, sampled, start_state
from .runs import Series

REFINE_NFEV = 8
"""Most evaluations of the output-error refinement's residual (each one simulates every run)."""
ACTUATOR = "discovered_affine"
"""Name of the actuator that carries the affine part in the MJCF."""
TEXT = "platform_sim_discovered"
"""Name of the custom text that describes the whole discovered term in the MJCF."""


def affine_part(selected: Sequence[tuple[Term, float]]) -> np.ndarray | None:
    """(c0, c1, c2) of the terms MuJoCo's affine bias carries, or None if none is selected."""
    c = np.zeros(3)
    hit = False
    for term, coef in selected:
        if term.affine is not None:
            c[term.affine] += coef
            hit = True
    return c if hit else None


def add_to_spec(spec: mujoco.MjSpec, selected: Sequence[tuple[Term, float]], text: str | None = None) -> None:
    """Adds the affine part of the discovered term to the spec as a ``general`` actuator
    on ``column_pivot`` (gain 0, bias c0 + c1 q + c2 q̇: its force does not depend on its
    control) and, with ``text``, the description of the whole term as a custom text."""
    c = affine_part(selected)
    if c is not None:
        spec.add_actuator(name=ACTUATOR, target="column_pivot", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[0.0] * 10,
                          biastype=mujoco.mjtBias.mjBIAS_AFFINE, biasprm=list(c) + [0.0] * 7)
    if text is not None:
        spec.add_text(name=TEXT, data=text)


class _TermForce:
    """The non-affine terms as a per-step applied force (a :data:`stepping.Hook`): a
    column-pivot term as a torque on that joint, a slide term as a force on
    ``shaft_slide`` (its generalized force is then S' times it, with no kinematics to
    evaluate per step)."""

    def __init__(self, terms: Sequence[tuple[Term, float]], rest_length: dict[int, float]):
        self.terms = terms
        self.rest_length = rest_length  # S(0) [m] by id of the model
        self._where: dict[int, tuple] = {}

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        where = self._where.get(id(model))
        if where is None:
            col, sl = model.joint("column_pivot"), model.joint("shaft_slide")
            where = self._where[id(model)] = (int(col.qposadr[0]), int(col.dofadr[0]), int(sl.qposadr[0]),
                                              {"column_pivot": int(col.dofadr[0]), "shaft_slide": int(sl.dofadr[0])},
                                              int(model.actuator("motor").id))
        q_col, v_col, q_sl, dofs, motor = where
        v = Vars(float(data.qpos[q_col]), float(data.qvel[v_col]), float(data.qpos[q_sl]), 1.0,
                 self.rest_length[id(model)], float(data.ctrl[motor]))
        data.qfrc_applied[:] = 0.0
        for t, c in self.terms:
            data.qfrc_applied[dofs[t.acts_on]] += c * float(t.fn(v))


def simulate_term(series: Sequence[Series], effects: Sequence[fx.Effect], theta0: Sequence[float], dt: float,
                  selected: Sequence[tuple[Term, float]], affine_only: bool = False,
                  dtheta0: Sequence[float] | None = None) -> list[np.ndarray]:
    """The measured θ [rad] of every run on the MuJoCo model with ``effects`` and the
    discovered term, from θ0 [rad] and θ̇0 [rad/s] (default: rest), on timestep dt [s],
    through :func:`platform_sim.simulation.rollout_runs` and diagnose's post-processing
    (:func:`.rollouts.sampled`, NaN from where a run diverges).

    The affine part is the actuator :func:`add_to_spec` adds; the other terms are applied
    each step by :class:`_TermForce`. With ``affine_only`` they are left out: what
    platform_updated.xml carries.
    """
    rest = [] if affine_only else [(t, c) for t, c in selected if t.affine is None]
    by_params: dict = {}

    def key(s):  # one model per run's parameters and known loads
        return s.params, tuple(effect_key(e) for e in s.known)

    for s in series:
        if key(s) not in by_params:
            spec = build_spec(s.params, [*s.known, *dynamic(effects)], dt)
            add_to_spec(spec, selected)
            by_params[key(s)] = spec.compile()
    models = [by_params[key(s)] for s in series]
    grids = [SampleGrid(s, dt) for s in series]
    w0 = [0.0] * len(series) if dtheta0 is None else [float(w) for w in dtheta0]
    states0 = np.stack([start_state(m, th, w, s.params) for m, th, w, s in zip(models, theta0, w0, series)])
    hook = None
    if rest:
        hook = _TermForce(rest, {id(m): kinematics.rest_length(p) for (p, _), m in by_params.items()})
    with simulation.collect_warnings():
        runs, _ = simulation.rollout_runs(models, states0, controls(grids, models[0].nu),
                                          mujoco.MjData(models[0]), before_step=hook)
    return [measured(sampled(run, g), s, effects) for run, g, s in zip(runs, grids, series)]


class _OutOfTime(Exception):
    pass


def refine(series: Sequence[Series], effects: Sequence[fx.Effect], theta0: Sequence[float], dt: float,
           selected: Sequence[tuple[Term, float]], sigma: float, max_nfev: int = REFINE_NFEV,
           dtheta0: Sequence[float] | None = None, budget: Budget | None = None
           ) -> tuple[list[tuple[Term, float]], list[float]]:
    """The term's coefficients (and a cogging pitch) and every run's θ(0) refitted by least
    squares on θ simulated forward (:func:`simulate_term`, θ̇(0) held), from the
    equation-error fit: that fit sees θ̈ through the spline, which flattens the fast parts
    (a cogging ripple), and its θ(0) is not the one the model needs. Once the budget has
    run out (None: unbounded) the best point so far is returned.

    Returns:
        (the selected terms with refitted coefficients, θ(0) per run [rad]).
    """
    terms = [t for t, _ in selected]
    c0 = np.array([c for _, c in selected])
    pitch = next((t.pitch for t in terms if t.pitch is not None), None)
    scale = np.where(np.abs(c0) > 0, np.abs(c0), 1.0)
    nrun = len(series)

    def unpack(z):
        ts = terms
        if pitch is not None:
            pair = cogging_terms(pitch * math.exp(z[-1]))
            ts = [pair[0] if t.pitch is not None and t.name.startswith("sin") else
                  pair[1] if t.pitch is not None else t for t in terms]
        return list(zip(ts, z[: len(terms)] * scale)), list(np.asarray(theta0) + z[len(terms): len(terms) + nrun])

    best = [math.inf, None]

    def resid(z):
        if budget is not None and budget.spent("discovery's refinement"):
            raise _OutOfTime
        sel, th0 = unpack(z)
        pr = simulate_term(series, effects, th0, dt, sel, dtheta0=dtheta0)
        r = np.concatenate([((p - s.theta) / sigma)[s.keep] for p, s in zip(pr, series)])
        r = np.where(np.isfinite(r), r, 1e3)
        if float(r @ r) < best[0]:
            best[:] = [float(r @ r), np.array(z)]
        return r

    z0 = np.concatenate([c0 / scale, np.zeros(nrun), [0.0] if pitch is not None else []])
    try:
        least_squares(resid, z0, method="trf", x_scale="jac", diff_step=1e-4, max_nfev=max_nfev)
    except _OutOfTime:
        pass
    return unpack(z0 if best[1] is None else best[1])
