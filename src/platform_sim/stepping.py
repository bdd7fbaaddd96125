"""The one workaround for what MuJoCo 4.0.1 lacks: dry friction that depends on the rate or
on the load.

``stribeck_friction`` (docs/conventions.md §7b) has the level
kinetic + (static − kinetic) · exp(−(v/speed)²) at the rate v across its joint. MuJoCo's
``frictionloss`` is one level per joint (or tendon), and none of its passive elements
falls with speed (see :mod:`platform_sim.rig_effects`). So a model that carries a
Stribeck effect is stepped here, in a Python loop over ``mujoco.mj_step``, setting the
joint's ``frictionloss`` before each step to the level at the rate of mid-step: the
frictionloss constraint then holds the joint at rest up to ``static`` and lets it slide
at the level of its current speed. The mid-step rate comes from the acceleration, which
near rest (below ``BAND`` speeds) is computed with ``mj_forward`` at the current level,
so that a break-away is seen in its first step, and elsewhere from the last step.
Measured on the demo's first 0.2 s against 0.1 ms steps, for static = 2.5 kinetic =
1.5e-3 N m: 0.026 noise sigmas at 1 ms (1.2 with the level of the step's start held over
the step, 0.21 with the mid-step rate from the last step alone; splitting the steps where
the level moves gave 0.007, but makes θ jump with the parameters, which finite
differences cannot take), so Stribeck fits run on diagnose's 1 ms step. Every MuJoCo run goes through
:func:`platform_sim.simulation.rollout_runs`, which calls :func:`rollout` here for such
models and ``mujoco.rollout`` for all others, so the simulator, ``simulate``, the
cross-validation and ``diagnose`` see one representation.

The compiled model carries what the loop needs (and ``platform_updated.xml`` carries it
too): the joint's ``frictionloss`` holds ``kinetic`` (plus any other dry friction there),
and a custom numeric ``stribeck_friction@<joint>_<n>`` holds (static, kinetic, speed);
the loop adds (static − kinetic) · exp(−(v/speed)²) to the compiled level.

The same loop carries ``load_friction`` (docs/conventions.md §7c), dry friction whose level
is arm · |F_J| at a pin, F_J the force the pin transmits, which MuJoCo has no element for
either: a custom numeric ``load_friction@<joint>_<n>`` holds the arm, and before each step
the loop runs ``mj_forward`` (and ``mj_rnePostConstraint`` at a hinge) at the current
level, takes F_J from MuJoCo's constraint forces (:class:`platform_sim.reactions.PinForce`,
its names resolved once per model) and sets
the level to arm · |F_J| at mid-step (extrapolated from the last two steps'; held at the
step's start's it was 2.8e-4° off the 0.1 ms run at diagnose's 1 ms step, now ≤ 1.6e-5°
as for ``coulomb_friction``).

The same loop steps a model with a force that depends on the state each step (a
:data:`Hook`, which ``mujoco.rollout`` cannot call): diagnose's discovered terms
(:mod:`platform_sim.diagnose.discovery_sim`), so that they too are simulated with any
Stribeck effect found.

The loop reproduces ``mujoco.rollout``'s records (state after each step, sensors at its
start) and is bit-identical to it when the excess is zero (tests/test_rig_effects.py).
Where a trajectory's Stribeck joints all turn faster than ``CUT`` speeds, the excess is
left out (below exp(−36) of it) and ``mujoco.rollout`` steps those stretches, in threads:
for diagnose's models (the solver started cold each step) the result is the loop's to
the bit (:func:`rollout`). A load friction is stepped in Python throughout.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple, Sequence

import mujoco
import numpy as np

from . import reactions

FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
NEGLIGIBLE = 1e-3
"""An excess static − kinetic below this fraction of static is left out (the model runs
on ``mujoco.rollout``, in threads): it moves θ by far less than any sensor resolves, and
fits of Stribeck friction to data without it spend their evaluations there."""
BAND = 3.0
"""Below this many Stribeck speeds the acceleration is computed (``mj_forward``) rather
than taken from the last step."""
CUT = 6.0
"""Beyond this many Stribeck speeds the excess (below exp(−36) ≈ 2e-16 of static −
kinetic: round-off) is left out, so that the model is the compiled one there and
``mujoco.rollout`` steps it."""
STRETCH = 100
"""Steps of one stretch of :func:`rollout`: run in C where the joints stay fast."""
FAST_MARGIN = 1.5
"""A stretch is tried in C when every Stribeck joint starts it beyond this many times
``CUT`` speeds (a stretch that slows below ``CUT`` is stepped again in Python)."""
PREFIX = "stribeck_friction@"
"""Name prefix of the custom numeric elements that mark a Stribeck effect."""
LOAD_PREFIX = "load_friction@"
"""Name prefix of the custom numeric elements that mark a ``load_friction`` (its arm)."""
LOAD_START_SWEEPS = 4
"""Sweeps of the load-friction level at a trajectory's first step (it starts from 0)."""


def numeric_name(where: str, spec: mujoco.MjSpec) -> str:
    """A fresh numeric name for one more Stribeck effect at joint ``where`` in ``spec``."""
    label = f"{PREFIX}{where}_"
    return f"{label}{sum(1 for n in spec.numerics if n.name.startswith(label))}"


class _Joint(NamedTuple):
    """How one joint's level is set each step (plain Python numbers: the loop is hot)."""

    array: np.ndarray
    """The model's frictionloss array holding the joint's level (dof or tendon)."""
    index: int
    base: float
    """The compiled level [N m, N]: kinetic plus any other dry friction there."""
    rate: tuple[tuple[int, float], ...]
    """(dof, coefficient) pairs: the rate across the joint is Σ coefficient · qvel[dof]."""
    excess: tuple[tuple[float, float], ...]
    """(static − kinetic, speed) of each Stribeck effect there."""
    where: str = ""
    arm: float = 0.0
    """Σ arm of the ``load_friction`` effects there [m]: the level rises by arm · |F_J|."""
    band: float = 0.0
    """``BAND`` times the largest Stribeck speed: below, the acceleration is computed."""
    cut: float = 0.0
    """``CUT`` times the largest Stribeck speed: beyond, the excess is left out."""
    pin: reactions.PinForce | None = None
    """Reads |F_J| at the joint (a load friction there), resolved once per model."""


def _effects(model: mujoco.MjModel) -> dict[str, tuple[list, float]]:
    """joint → (the Stribeck excesses, Σ load_friction arm) its custom numerics mark."""
    by_joint: dict[str, tuple[list, float]] = {}
    for i in range(model.nnumeric):
        num = model.numeric(i)
        for prefix in (PREFIX, LOAD_PREFIX):
            if num.name.startswith(prefix):
                where = num.name[len(prefix):].rsplit("_", 1)[0]
                items, arm = by_joint.get(where, ([], 0.0))
                if prefix == PREFIX:
                    static, kinetic, speed = (float(x) for x in num.data)
                    if static - kinetic > NEGLIGIBLE * static:
                        items.append((static - kinetic, speed))
                else:
                    arm += float(num.data[0])
                by_joint[where] = (items, arm)
    return {w: v for w, v in by_joint.items() if v[0] or v[1] > 0}


def _plan(model: mujoco.MjModel) -> list[_Joint]:
    """The Stribeck and load-friction joints of a compiled model (empty: ``mujoco.rollout``
    will do)."""
    out = []
    for where, (items, arm) in _effects(model).items():
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, where) >= 0:
            ten = model.tendon(where)
            adr, num = int(model.tendon_adr[ten.id]), int(model.tendon_num[ten.id])
            rate = tuple((int(model.jnt_dofadr[model.wrap_objid[w]]), float(model.wrap_prm[w]))
                         for w in range(adr, adr + num))
            array, index = model.tendon_frictionloss, int(ten.id)
        else:
            dof = int(model.joint(where).dofadr[0])
            rate, array, index = ((dof, 1.0),), model.dof_frictionloss, dof
        top = max((sp for _, sp in items), default=0.0)
        pin = reactions.PinForce(model, where) if arm > 0 else None
        out.append(_Joint(array, index, float(array[index]), rate, tuple(items), where, arm, BAND * top, CUT * top,
                          pin))
    return out


def _rate(rate, qvel) -> float:
    return sum(c * qvel[d] for d, c in rate)


def _excess(j: _Joint, v: float) -> float:
    """The Stribeck level above the compiled one at rate v."""
    return sum(drop * math.exp(-((v / speed) ** 2)) for drop, speed in j.excess)


def needs_stepping(model: mujoco.MjModel) -> bool:
    """The model carries a Stribeck effect whose static level exceeds its kinetic one
    (by more than ``NEGLIGIBLE``), or a ``load_friction`` (read from its numerics alone:
    this is asked of every batch, and :func:`_plan` also resolves each pin's reader)."""
    return bool(_effects(model))


def _load_levels(m: mujoco.MjModel, data: mujoco.MjData, plan: Sequence[_Joint], loads: list[float],
                 v_now: Sequence[float], sweeps: int, rne: bool) -> None:
    """Sets ``loads`` (one per joint of ``plan``) to arm · |F_J| [N m, N] at the current
    state: ``mj_forward`` with the levels they give, the pin forces from
    each joint's :class:`~platform_sim.reactions.PinForce`, ``sweeps`` times (the level enters
    the force it is computed from, weakly: arm |dF_J/dlevel| ≲ 0.1). ``rne``: some pin
    reads ``cfrc_int`` (:attr:`~platform_sim.reactions.PinForce.needs_rne`)."""
    for _ in range(sweeps):
        for j, v, ld in zip(plan, v_now, loads):
            j.array[j.index] = j.base + _excess(j, v) + ld
        mujoco.mj_forward(m, data)
        if rne:
            mujoco.mj_rnePostConstraint(m, data)
        for k, j in enumerate(plan):
            if j.pin is not None:
                loads[k] = j.arm * j.pin(data)


Hook = Callable[[mujoco.MjModel, mujoco.MjData], None]
"""Called before each step, after the controls are set: may set ``qfrc_applied`` from the
state (a force that depends on it, which ``mujoco.rollout`` cannot apply)."""


def _level(j: _Joint, vm: float, load: float) -> float:
    """The joint's level for a step whose mid-step rate is vm [per s] and whose
    load-friction level is ``load``: the compiled level, the Stribeck excess at vm (left
    out beyond ``CUT`` speeds: then, with no load friction, the level is the compiled one
    exactly, as ``mujoco.rollout`` has it) and the load's."""
    return j.base + (_excess(j, vm) if abs(vm) < j.cut else 0.0) + load


class _Loop(NamedTuple):
    """Where the Python loop of one trajectory stands between two stretches."""

    v_prev: list
    """The rates at the start of the step before (at the first step: its own)."""
    loads: list
    """The load-friction levels of the last step (0 before the first)."""


def _segment(m: mujoco.MjModel, data: mujoco.MjData, plan: list[_Joint], ctrl: np.ndarray, at: _Loop,
             first: bool, states: np.ndarray, sensors: np.ndarray, before_step: Hook | None = None) -> _Loop:
    """Steps data (at the state of the first step) through ``len(ctrl)`` steps in Python,
    setting each joint's level before each step (see the module docstring); records as
    ``mujoco.rollout`` does. ``first``: the first step is the trajectory's."""
    qvel, dctrl, dt = data.qvel, data.ctrl, m.opt.timestep
    rates = [j.rate for j in plan]
    v_prev, loads = at.v_prev, list(at.loads)
    held = loads
    loaded = any(j.arm > 0 for j in plan)
    rne = any(j.pin is not None and j.pin.needs_rne for j in plan)
    for i in range(ctrl.shape[0]):
        dctrl[:] = ctrl[i]
        if before_step is not None:
            before_step(m, data)
        v_now = [_rate(r, qvel) for r in rates]
        if loaded:
            before = list(loads)
            start = first and i == 0
            _load_levels(m, data, plan, loads, v_now, LOAD_START_SWEEPS if start else 1, rne)
            # The level at mid-step, extrapolated from the last two steps' (held over the
            # step, the level of its start makes the error first order).
            held = loads if start else [max(ld + 0.5 * (ld - b0), 0.0) for ld, b0 in zip(loads, before)]
        if any(abs(v) < j.band for v, j in zip(v_now, plan)):
            # Near rest the rate's history says nothing of a break-away: the
            # acceleration at the current level does.
            for j, v, ld in zip(plan, v_now, loads):
                j.array[j.index] = j.base + _excess(j, v) + ld
            mujoco.mj_forward(m, data)
            acc = [_rate(r, data.qacc) for r in rates]
        else:
            acc = [(v - v0) / dt for v, v0 in zip(v_now, v_prev)]
        for j, v, a, ld in zip(plan, v_now, acc, held):
            # The level at the rate of mid-step (held over the step, the level of its
            # start makes the error first order in dt).
            j.array[j.index] = _level(j, v + 0.5 * dt * a, ld)
        v_prev = v_now
        mujoco.mj_step(m, data)
        mujoco.mj_getState(m, data, states[i], FULL)
        sensors[i] = data.sensordata
    return _Loop(v_prev, loads)


def _rates_of(j: _Joint, rows: np.ndarray, qv: int) -> np.ndarray:
    """The joint's rate at each full-physics state of ``rows`` (shape (n, nstate); qvel
    starts at column ``qv``), shape (n,): the arithmetic of :func:`_rate`, elementwise."""
    out = 0
    for d, c in j.rate:
        out = out + c * rows[:, qv + d]
    return np.asarray(out, dtype=float)


def _fast(m: mujoco.MjModel, plan: list[_Joint], start: np.ndarray, states: np.ndarray, v_prev: list) -> bool:
    """Whether a stretch that ``mujoco.rollout`` stepped from the state ``start`` (its
    states after each step: ``states``) is what :func:`_segment` would have stepped:
    at every step every Stribeck joint beyond its band and its mid-step rate beyond
    ``CUT`` speeds (the same decisions on the same numbers, elementwise), so its level
    is the compiled one. ``v_prev``: the rates at the start of the step before the first.
    Never for a load friction, whose level moves with the pin's force at every step."""
    if any(j.arm > 0 for j in plan):
        return False
    dt, qv = m.opt.timestep, 1 + m.nq  # the full-physics state is (time, qpos, qvel, ...)
    rows = np.concatenate([start[None], states[:-1]])  # the state at the start of each step
    for j, v0 in zip(plan, v_prev):
        v = _rates_of(j, rows, qv)
        prev = np.concatenate([[v0], v[:-1]])
        if np.any(np.abs(v) < j.band) or np.any(np.abs(v + 0.5 * dt * ((v - prev) / dt)) < j.cut):
            return False
    return True


def rollout(models: mujoco.MjModel | Sequence[mujoco.MjModel], data: mujoco.MjData, states0: np.ndarray,
            ctrl: np.ndarray, before_step: Hook | None = None, run: Callable | None = None,
            datas=None) -> tuple[np.ndarray, np.ndarray]:
    """``mujoco.rollout.rollout`` for models with Stribeck or load friction or a
    state-dependent applied force, stepped in Python where it has to be.

    Where every Stribeck joint of a trajectory turns faster than ``CUT`` speeds (and it
    has no load friction), its level is the compiled one, and ``mujoco.rollout`` (``run``,
    in threads) steps it: the trajectories go in stretches of ``STRETCH`` steps, each
    stretch run in C for those that were fast at its start and kept where it stayed fast
    throughout (checked on its states, the same decisions as the loop's on the same
    numbers), stepped in Python otherwise. With models whose solver starts each step cold
    (no warm start carried from step to step, ``mjDSBL_WARMSTART``: diagnose's) this is
    the Python loop to the bit; other models, or a ``before_step`` hook, are stepped in
    Python throughout.

    Args:
        models: one model, or one per trajectory (same sizes).
        data: one MjData of that size (reset for every trajectory).
        states0: initial full-physics states, shape (nbatch, nstate).
        ctrl: the controls at each step, shape (nbatch, nstep, nu).
        before_step: see :data:`Hook`; None: no applied force.
        run: ``mujoco.rollout.rollout`` or a pool's ``rollout`` (None: the loop alone).
        datas: the MjData (one per thread, or one) ``run`` is given.

    Returns:
        (states after each step, shape (nbatch, nstep, nstate); sensordata at the start
        of each step, shape (nbatch, nstep, nsensordata)), as ``mujoco.rollout`` gives them.
    """
    nbatch, nstep = ctrl.shape[:2]
    if isinstance(models, mujoco.MjModel):
        models = [models] * nbatch
    m0 = models[0]
    states = np.empty((nbatch, nstep, mujoco.mj_stateSize(m0, FULL)))
    sensors = np.empty((nbatch, nstep, m0.nsensordata))
    plans = [_plan(m) for m in models]
    cold = all(m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_WARMSTART) for m in models)
    try:
        if run is not None and before_step is None and cold:
            _stretches(models, plans, data, states0, ctrl, run, datas, states, sensors)
        else:
            for b, m in enumerate(models):
                mujoco.mj_resetData(m, data)
                mujoco.mj_setState(m, data, states0[b], FULL)
                at = _Loop([_rate(j.rate, data.qvel) for j in plans[b]], [0.0] * len(plans[b]))
                _segment(m, data, plans[b], ctrl[b], at, True, states[b], sensors[b], before_step)
        return states, sensors
    finally:
        for plan in plans:  # the models are shared (cached): leave them as compiled
            for j in plan:
                j.array[j.index] = j.base


def _stretches(models, plans, data, states0, ctrl, run, datas, states, sensors) -> None:
    """The trajectories in stretches of ``STRETCH`` steps (see :func:`rollout`)."""
    nbatch, nstep = ctrl.shape[:2]
    qv = 1 + models[0].nq
    starts = [states0[b] for b in range(nbatch)]
    at = [_Loop([float(_rates_of(j, states0[b][None], qv)[0]) for j in plans[b]], [0.0] * len(plans[b]))
          for b in range(nbatch)]
    fast = [not plan for plan in plans]  # a law from rest: the first stretch in Python
    for a in range(0, nstep, STRETCH):
        e = min(nstep, a + STRETCH)
        in_c = [b for b in range(nbatch) if fast[b]]
        done = set()
        if in_c:
            for plan in plans:  # the compiled levels (the models are shared)
                for j in plan:
                    j.array[j.index] = j.base
            st, sd = run([models[b] for b in in_c], datas, np.stack([starts[b] for b in in_c]),
                         np.ascontiguousarray(ctrl[in_c, a:e]))
            for k, b in enumerate(in_c):
                if _fast(models[b], plans[b], starts[b], st[k], at[b].v_prev):
                    states[b, a:e], sensors[b, a:e] = st[k], sd[k]
                    done.add(b)
        for b in range(nbatch):
            if b not in done:
                m = models[b]
                mujoco.mj_resetData(m, data)
                mujoco.mj_setState(m, data, starts[b], FULL)
                at[b] = _segment(m, data, plans[b], ctrl[b, a:e], at[b], a == 0, states[b, a:e], sensors[b, a:e])
            else:
                last = states[b, e - 2] if e - a >= 2 else starts[b]
                at[b] = _Loop([float(_rates_of(j, last[None], qv)[0]) for j in plans[b]], at[b].loads)
            starts[b] = states[b, e - 1]
            # The next stretch starts in C where every joint starts it fast.
            v_end = [float(_rates_of(j, starts[b][None], qv)[0]) for j in plans[b]]
            fast[b] = all(j.arm == 0 and abs(v) >= FAST_MARGIN * j.cut for v, j in zip(v_end, plans[b]))
