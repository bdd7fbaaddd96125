"""The one workaround for what MuJoCo 4.0.1 lacks: dry friction that depends on the rate.

``stribeck_friction`` (docs/conventions.md §7b) has the level
kinetic + (static − kinetic) · exp(−(v/speed)²) at the rate v across its joint. MuJoCo's
``frictionloss`` is one level per joint (or tendon), and none of its passive elements
falls with speed (see :mod:`platform_sim.rig_effects`). So a model that carries a
Stribeck effect is stepped here, in a Python loop over ``mujoco.mj_step``, setting the
joint's ``frictionloss`` before each step from the rate at the start of that step: the
frictionloss constraint then holds the joint at rest up to ``static`` and lets it slide
at the level of its current speed. Every MuJoCo run goes through
:func:`platform_sim.simulation.rollout_runs`, which calls :func:`rollout` here for such
models and ``mujoco.rollout`` for all others, so the simulator, ``simulate``, the
cross-validation and ``diagnose`` see one representation.

The compiled model carries what the loop needs (and ``platform_updated.xml`` carries it
too): the joint's ``frictionloss`` holds ``kinetic`` (plus any other dry friction there),
and a custom numeric ``stribeck_friction@<joint>_<n>`` holds (static, kinetic, speed);
the loop adds (static − kinetic) · exp(−(v/speed)²) to the compiled level.

The loop reproduces ``mujoco.rollout``'s records (state after each step, sensors at its
start) and is bit-identical to it when the excess is zero (tests/test_rig_effects.py).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import mujoco
import numpy as np

FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
PREFIX = "stribeck_friction@"
"""Name prefix of the custom numeric elements that mark a Stribeck effect."""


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


def _plan(model: mujoco.MjModel) -> list[_Joint]:
    """The Stribeck joints of a compiled model (empty: ``mujoco.rollout`` will do)."""
    by_joint: dict[str, list[tuple[float, float]]] = {}
    for i in range(model.nnumeric):
        num = model.numeric(i)
        if num.name.startswith(PREFIX):
            static, kinetic, speed = (float(x) for x in num.data)
            where = num.name[len(PREFIX):].rsplit("_", 1)[0]
            if static > kinetic:
                by_joint.setdefault(where, []).append((static - kinetic, speed))
    out = []
    for where, items in by_joint.items():
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, where) >= 0:
            ten = model.tendon(where)
            adr, num = int(model.tendon_adr[ten.id]), int(model.tendon_num[ten.id])
            rate = tuple((int(model.jnt_dofadr[model.wrap_objid[w]]), float(model.wrap_prm[w]))
                         for w in range(adr, adr + num))
            array, index = model.tendon_frictionloss, int(ten.id)
        else:
            dof = int(model.joint(where).dofadr[0])
            rate, array, index = ((dof, 1.0),), model.dof_frictionloss, dof
        out.append(_Joint(array, index, float(array[index]), rate, tuple(items)))
    return out


def needs_stepping(model: mujoco.MjModel) -> bool:
    """The model carries a Stribeck effect whose static level exceeds its kinetic one."""
    return bool(_plan(model))


def rollout(models: mujoco.MjModel | Sequence[mujoco.MjModel], data: mujoco.MjData, states0: np.ndarray,
            ctrl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``mujoco.rollout.rollout`` for models with Stribeck friction, stepped in Python.

    Args:
        models: one model, or one per trajectory (same sizes).
        data: one MjData of that size (reset for every trajectory).
        states0: initial full-physics states, shape (nbatch, nstate).
        ctrl: the controls at each step, shape (nbatch, nstep, nu).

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
    for b, m in enumerate(models):
        plan = _plan(m)
        mujoco.mj_resetData(m, data)
        mujoco.mj_setState(m, data, states0[b], FULL)
        qvel, dctrl, state_b, sensor_b = data.qvel, data.ctrl, states[b], sensors[b]
        rates = [j.rate for j in plan]
        v_prev = [sum(c * qvel[d] for d, c in r) for r in rates]
        try:
            for i in range(nstep):
                dctrl[:] = ctrl[b, i]
                for n, j in enumerate(plan):
                    # The rate at mid-step, extrapolated from the last two steps: the
                    # level of the start of the step would make the error first order
                    # in dt (measured on the demo's first 0.2 s at 1 ms: 1.2 noise
                    # sigmas, 0.21 with this).
                    v = sum(c * qvel[d] for d, c in rates[n])
                    v_mid, v_prev[n] = 1.5 * v - 0.5 * v_prev[n], v
                    j.array[j.index] = j.base + sum(drop * math.exp(-((v_mid / speed) ** 2)) for drop, speed in j.excess)
                mujoco.mj_step(m, data)
                mujoco.mj_getState(m, data, state_b[i], FULL)
                sensor_b[i] = data.sensordata
        finally:
            for j in plan:  # the model is shared (cached): leave it as compiled
                j.array[j.index] = j.base
    return states, sensors
