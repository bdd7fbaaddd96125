"""Effects outside every vocabulary (docs/conventions.md §7b, last paragraph): blind data
made with an independent model, the analytic Lagrangian one (plus a sensor transform), so
that ``diagnose`` can be checked never to call them explained by named effects.

- ``backlash``: play in the angle sensor's coupling, a play (hysteresis) operator of
  width ``BACKLASH_DEG``: the reading stays put until the true angle has moved half the
  play away from it, then follows it half the play behind.
- ``cogging``: a motor force ripple A sin(2π S / pitch) along the shaft, generalized
  force A sin(2π S / pitch) S'(θ) on θ (the virtual work of a force along S).
- ``stroke_force``: a motor force that depends on the stroke, F (1 + k (S − S0)), i.e.
  the extra generalized force F k (S − S0) S'(θ) (S0 = S at θ = 0).

The runs are the paper's fall, push and pull (±0.2 N) from ±13°, recorded until |θ| =
25° or 0.5 s, read at 1 kHz with 0.02° noise and 0.005° quantization, as the demo data
(validation/data/manifest.json) and tests/test_diagnose.py's ``measurements``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from platform_sim import analytic, kinematics
from platform_sim.data import Measurement
from platform_sim.experiments import Experiment, analytic_model
from platform_sim.params import PAPER
from platform_sim.sensor import Sensor

EXPERIMENTS = (("fall", -13.0, 0.0), ("push", -13.0, 0.2), ("pull", 13.0, -0.2))
RECORD_S = 0.5
"""[s] A run is recorded until |θ| = 25° or this long."""
NOISE_DEG, QUANTUM_DEG, RATE_HZ = 0.02, 0.005, 1000.0

BACKLASH_DEG = 0.3
"""Play of the sensor coupling [°] (half of it is 7.5 × the noise; seed 7: three named
effects reach 1.42 × the noise)."""
COGGING_N, COGGING_PITCH_M = 0.008, 0.006
"""Ripple amplitude [N] (4 % of the ±0.2 N command) and pitch [m] (S moves by ±13 mm
over the runs' ±25°: about four periods). Small enough that four named effects bring the
RMSE to 1.20 × the noise (seed 7; at 0.02 N they stay at 2.3 ×): the RMSE alone would
call it explained."""
STROKE_PER_M = 8.0
"""k of F (1 + k (S − S0)) [1/m]: ±10 % of the command at the runs' ±13 mm of stroke
(seed 7: four named effects reach 1.09 × the noise, the RMSE alone cannot tell; at
15 /m they stay at 1.9 ×)."""
S0 = float(kinematics.evaluate(0.0, PAPER).S)

KINDS = ("backlash", "cogging", "stroke_force")


@dataclass(frozen=True)
class Cogging:
    """A sin(2π S / pitch) S'(θ) [N m], for ``analytic.Model.extra_torque``."""

    amplitude: float
    pitch: float

    def __call__(self, t, theta, dtheta, kin) -> float:
        return self.amplitude * np.sin(2 * math.pi * kin.S / self.pitch) * kin.dS


@dataclass(frozen=True)
class StrokeForce:
    """F k (S − S0) S'(θ) [N m] for a constant command F [N]."""

    force: float
    k: float

    def __call__(self, t, theta, dtheta, kin) -> float:
        return self.force * self.k * (kin.S - S0) * kin.dS


def play(theta: np.ndarray, width: float) -> np.ndarray:
    """The play operator of total width ``width`` [rad], starting centred on θ[0]."""
    out = np.empty_like(theta)
    y = float(theta[0])
    for i, x in enumerate(theta):
        y = min(max(y, x - width / 2), x + width / 2)
        out[i] = y
    return out


def measurements(kind: str, seed: int = 0) -> list[Measurement]:
    """fall, push and pull with the out-of-vocabulary effect ``kind`` (one of KINDS)."""
    if kind not in KINDS:
        raise ValueError(f"unknown out-of-vocabulary effect {kind!r} (one of {KINDS})")
    out = []
    for k, (name, theta0_deg, force) in enumerate(EXPERIMENTS):
        exp = Experiment(name, math.radians(theta0_deg), force)
        model = analytic_model(exp, PAPER)
        extra = {"cogging": (Cogging(COGGING_N, COGGING_PITCH_M),),
                 "stroke_force": (StrokeForce(force, STROKE_PER_M),)}.get(kind, ())
        model = dataclasses.replace(model, extra_torque=extra)
        run = analytic.simulate(model, exp.theta0, force, t_max=RECORD_S)
        sensor = Sensor.from_degrees(RATE_HZ, NOISE_DEG, QUANTUM_DEG, seed + k)
        t = sensor.times(min(float(run.t[-1]), RECORD_S))
        true = np.atleast_2d(run.sol(t))[0]
        if kind == "backlash":
            true = play(true, math.radians(BACKLASH_DEG))
        theta = sensor.read(true)
        out.append(Measurement(t, theta, np.full(t.shape, float(force)), metadata={"name": name}))
    return out
