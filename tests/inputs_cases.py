"""Blind data for tests/test_diagnose_inputs.py: the paper's fall, push and pull with a
hidden effect, made by the simulate machinery (MuJoCo, the sensor of §6), then given the
faults of real logs: a run cut from a longer one (moving at t = 0), wild samples,
irregular sample times, and a coarse encoder."""

from __future__ import annotations

import math

import numpy as np

from platform_sim import data
from platform_sim import effects as fx
from platform_sim.experiments import Experiment
from platform_sim.sensor import Sensor
from platform_sim.synthesis import make_measurement, run_model

NOISE_DEG = 0.02
QUANTUM_DEG = 0.005
RATE = 1000.0
EXPERIMENTS = (("fall", -13.0, 0.0), ("push", -13.0, 0.2), ("pull", 13.0, -0.2))
HIDDEN = "coulomb_friction@column_pivot:level=3e-4"


def hidden() -> fx.Effect:
    return fx.parse_effect(HIDDEN)


def sensor(seed: int) -> Sensor:
    return Sensor.from_degrees(RATE, NOISE_DEG, QUANTUM_DEG, seed)


def standard(seed: int = 0, effects=None, model: str = "mujoco", noise_deg: float = NOISE_DEG,
             quantum_deg: float = QUANTUM_DEG) -> list[data.Measurement]:
    """fall, push and pull, each until |θ| = 25° (the demo's runs), made by ``model`` and
    read by a sensor of the given noise and quantum [°]."""
    effects = [hidden()] if effects is None else effects
    return [make_measurement(model, math.radians(th0), force, effects=effects, name=name,
                             sensor=Sensor.from_degrees(RATE, noise_deg, quantum_deg, seed + k))
            for k, (name, th0, force) in enumerate(EXPERIMENTS)]


ENCODER = (0.01, 360.0 / 4096)
"""(noise, quantum) [°] of a 12-bit encoder: the quantum's error (0.025°) is 2.5 × the
noise."""


def cut_fall(speed_deg: float = 20.0, seed: int = 0, t_keep: float = 0.5) -> tuple[data.Measurement, float, float]:
    """fall cut from its log at the first sample where θ̇ ≥ ``speed_deg`` °/s, times
    shifted to start at 0.

    Returns:
        (measurement, true θ(0) [rad], true θ̇(0) [rad/s]) of the cut run.
    """
    th0 = math.radians(EXPERIMENTS[0][1])
    m = make_measurement("mujoco", th0, 0.0, effects=[hidden()], sensor=sensor(seed), name="fall_cut",
                         t_end=t_keep + 0.1)
    truth = run_model("mujoco", Experiment("fall", th0, 0.0, t_end=t_keep + 0.1), effects=[hidden()])
    theta, dtheta = np.atleast_2d(truth.sol(m.t))
    i = int(np.argmax(dtheta >= math.radians(speed_deg)))
    keep = slice(i, i + int(round(t_keep * RATE)) + 1)
    cut = data.Measurement(m.t[keep] - m.t[i], m.theta[keep], m.force[keep], metadata={"name": "fall_cut"})
    return cut, float(theta[i]), float(dtheta[i])


def with_spikes(ms: list[data.Measurement], count: int = 10, size_deg: float = 2.0,
                seed: int = 0) -> tuple[list[data.Measurement], list[np.ndarray]]:
    """``count`` single samples moved by ±``size_deg`` at seeded random places (no two
    in one run closer than 3 samples).

    Returns:
        (measurements, per run the spiked indices).
    """
    rng = np.random.default_rng(seed)
    sizes = [m.n for m in ms]
    flat = set()
    while len(flat) < count:
        j = int(rng.integers(0, sum(sizes)))
        if all(abs(j - f) > 3 for f in flat):
            flat.add(j)
    out, where = [], []
    start = 0
    for m in ms:
        idx = np.array(sorted(j - start for j in flat if start <= j < start + m.n), dtype=int)
        theta = m.theta.copy()
        theta[idx] += math.radians(size_deg) * rng.choice([-1.0, 1.0], size=idx.size)
        out.append(data.Measurement(m.t, theta, m.force, metadata=dict(m.metadata)))
        where.append(idx)
        start += m.n
    return out, where


def irregular(seed: int = 0, drop: float = 0.2, jitter_s: float = 2e-4) -> list[data.Measurement]:
    """fall, push and pull read at jittered times (uniform ± ``jitter_s``) with a share
    ``drop`` of the samples dropped (never the first)."""
    rng = np.random.default_rng(seed)
    out = []
    for k, (name, th0, force) in enumerate(EXPERIMENTS):
        exp = Experiment(name, math.radians(th0), force)
        tr = run_model("mujoco", exp, effects=[hidden()])
        t = np.arange(0.0, float(tr.t[-1]) - 1e-3, 1.0 / RATE)
        t[1:] += rng.uniform(-jitter_s, jitter_s, size=t.size - 1)
        t = t[np.concatenate([[True], rng.random(t.size - 1) >= drop])]
        theta = sensor(seed + k).read(np.atleast_2d(tr.sol(t))[0], [hidden()], t)
        out.append(data.Measurement(t, theta, np.full(t.size, force), metadata={"name": name}))
    return out
