"""``actuator_gain``, ``actuator_offset``, ``actuator_lag``: the motor (docs/conventions.md §7).

How each is built (MuJoCo | analytic model):

- ``actuator_gain:gain`` — ``gainprm[0]`` *= gain | ``Model.actuator_gain``.
- ``actuator_offset:force`` — affine ``biasprm[0]`` += force | ``Model.actuator_offset``.
- ``actuator_lag:tau`` — ``dyntype`` filter with ``dynprm[0]`` = tau; the filter state
  starts at 0 | the filter state as a third state (``Model.actuator_tau``). The offset
  does not pass through the filter: applied force = gain · u + offset.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from ..errors import InputError
from .declare import SMOOTH, Crossval
from .registry import EffectKind, ParamInfo

LAG_MIN_STEPS = 0.5
"""actuator_lag's tau is fitted ≥ this many timesteps: RK4 steps the filter
act' = (u − act)/tau stably only for dt/tau < 2.79 (measured: tau = 0.2 ms diverges on a
1 ms step, tau = 0.5 ms is within 1.3e-4° of the 0.1 ms model)."""


def _gain_spec(spec, params, where, v) -> None:
    act = spec.actuator("motor")
    gain = np.array(act.gainprm, dtype=float)
    gain[0] *= v["gain"]
    act.gainprm = gain


def _gain_analytic(model, where, v):
    return dataclasses.replace(model, actuator_gain=model.actuator_gain * v["gain"])


def _offset_spec(spec, params, where, v) -> None:
    act = spec.actuator("motor")
    # Affine bias b0 + b1 length + b2 velocity; only the constant is used.
    act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    bias = np.array(act.biasprm, dtype=float)
    bias[0] += v["force"]
    act.biasprm = bias


def _offset_analytic(model, where, v):
    return dataclasses.replace(model, actuator_offset=model.actuator_offset + v["force"])


def _lag_spec(spec, params, where, v) -> None:
    act = spec.actuator("motor")
    if act.dyntype != mujoco.mjtDyn.mjDYN_NONE:
        raise InputError("effect actuator_lag given twice (one first-order lag only)")
    # act' = (ctrl − act)/tau, force = gain · act + bias; MjData starts act at 0.
    act.dyntype = mujoco.mjtDyn.mjDYN_FILTER
    dyn = np.array(act.dynprm, dtype=float)
    dyn[0] = v["tau"]
    act.dynprm = dyn


def _lag_analytic(model, where, v):
    if model.has_lag:
        raise InputError("effect actuator_lag given twice (one first-order lag only)")
    return dataclasses.replace(model, actuator_tau=v["tau"])


GAIN = EffectKind(
    name="actuator_gain",
    doc="applied force = gain · F",
    section="7",
    # Plausible: a force constant within ±50 % of its datasheet value; beyond that the
    # drive is mis-scaled or mis-wired, another fault.
    params=(ParamInfo("gain", "-", 0.0, 5.0, 0.1, neutral=1.0, doc="force gain", plausible=(0.5, 1.5)),),
    joints=(),
    spec_fn=_gain_spec,
    analytic_fn=_gain_analytic,
    # (gain − 1) S' F.
    signature=lambda s, where: np.column_stack([s.kin.dS * s.force]),
    crossval=Crossval({None: {"gain": 0.9}}, SMOOTH),
)

OFFSET = EffectKind(
    name="actuator_offset",
    doc="applied force = F + force",
    section="7",
    # Plausible: up to half the 0.2 N command (an amplifier offset or a cable's pull).
    params=(ParamInfo("force", "N", -1.0, 1.0, 0.01, doc="force offset", plausible=(-0.1, 0.1)),),
    joints=(),
    spec_fn=_offset_spec,
    analytic_fn=_offset_analytic,
    # force · S'.
    signature=lambda s, where: np.column_stack([s.kin.dS]),
    crossval=Crossval({None: {"force": 0.01}}, SMOOTH),
)

LAG = EffectKind(
    name="actuator_lag",
    doc="applied force follows F through 1/(tau s + 1), from 0 at t = 0",
    section="7",
    # Plausible: up to 50 ms, a third of a push (a voice coil's L/R is ~1 ms, a
    # drive's current loop faster; 50 ms is a slow, filtered command).
    params=(ParamInfo("tau", "s", 0.0, 0.5, 0.005, open_lower=True, doc="time constant",
                      plausible=(0.0, 0.05)),),
    joints=(),
    spec_fn=_lag_spec,
    analytic_fn=_lag_analytic,
    once=True,
    min_steps=("tau", LAG_MIN_STEPS),
    signature=None,  # the force lags F through a state of its own: no function of (θ, θ̇, F)
    crossval=Crossval({None: {"tau": 0.005}}, SMOOTH),
)
