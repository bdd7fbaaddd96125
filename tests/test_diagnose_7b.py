"""diagnose on the effects of docs/conventions.md §7b (issue 11, item 2): blind cases, one
per effect, the spring's codec and the sample times of the sensor chain.

The data are made by the analytic model (independent of the MuJoCo model diagnose fits
with) with the effect hidden, read by the sensor model at 1 kHz with 0.02° noise and
0.005° quantization (as validation/data/regenerate.py), fall, push and pull recorded for
at most 0.5 s. Stribeck friction shows its static level only where the platform moves
slowly, so its case adds two slow pushes from 13°: one that breaks away against 0.03 N
and stops, and one that creeps under 0.025 N (on fall, push and pull alone the level
has fallen to kinetic within a few ms, and Coulomb friction at the kinetic level
explains them). Each case asserts the name and the joint, ``explained`` (the verdict of
this branch: RMSE within 1.5 x the noise; the verdict checks of issue 11 may change it)
and every parameter within ``STDERR_TOL`` standard errors of the truth.

The default suite runs the sensor cases on a catalogue cut to the sensor and actuator
candidates and the payload, which mimic a scale or a delay; every case on the whole
catalogue is ``-m slow`` (measured: 49 s to 306 s each on this shared 2-core machine).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

from platform_sim import data
from platform_sim import diagnose as dg
from platform_sim import effects as fx
from platform_sim.diagnose.candidates import Candidate
from platform_sim.diagnose.codecs import codec
from platform_sim.diagnose.rollouts import measured
from platform_sim.sensor import Sensor
from platform_sim.synthesis import make_measurement

NOISE_DEG, QUANTUM_DEG, RATE = 0.02, 0.005, 1000.0
RECORD_S = 0.5
STANDARD = (("fall", -13.0, 0.0), ("push", -13.0, 0.2), ("pull", 13.0, -0.2))
SLOW_PUSHES = (("stop", 13.0, -0.03), ("creep", 13.0, 0.025))
"""[name, θ0 (deg), force (N)], run for 0.5 s: the gravity load at 13° is 2e-4 N m."""
STDERR_TOL = 4.0
SEED = 7

CASES = {
    "sensor_scale": ("sensor_scale:factor=1.05", STANDARD),
    "sensor_delay": ("sensor_delay:delay=0.005", STANDARD),
    "joint_stiffness": ("joint_stiffness@motor_pivot:stiffness=0.02,rest=1.3", STANDARD),
    "stribeck_friction": ("stribeck_friction@column_pivot:static=6e-4,kinetic=3e-4,speed=0.1",
                          STANDARD + SLOW_PUSHES),
}
SENSOR_LIKE = [Candidate(n) for n in ("sensor_scale", "sensor_delay", "sensor_bias", "actuator_gain",
                                      "actuator_offset", "actuator_lag", "payload")]
"""The default suite's catalogue for the sensor cases: them and what mimics them."""


def measurements(effects, runs, seed=SEED) -> list[data.Measurement]:
    """The runs made by the analytic model with ``effects`` hidden in them."""
    out = []
    for k, (name, theta0, force) in enumerate(runs):
        slow = (name, theta0, force) in SLOW_PUSHES
        m = make_measurement("analytic", math.radians(theta0), force, effects=list(effects),
                             t_end=RECORD_S if slow else None,
                             sensor=Sensor.from_degrees(RATE, NOISE_DEG, QUANTUM_DEG, seed + k), name=name)
        keep = m.t <= RECORD_S + 1e-9
        out.append(data.Measurement(m.t[keep], m.theta[keep], m.force[keep], metadata=m.metadata))
    return out


@lru_cache(maxsize=None)
def diagnosed(name: str, full: bool):
    spec, runs = CASES[name]
    true = fx.parse_effect(spec)
    return true, dg.diagnose(measurements([true], runs), cands=None if full else SENSOR_LIKE)


def check_named(true: fx.Effect, d: dg.Diagnosis) -> None:
    assert [(e.name, e.where) for e in d.effects] == [(true.name, true.where)], d.verdict()
    assert d.explained, d.verdict()
    (found,), (stderr,) = d.effects, d.final.stderr
    for key, value in true.values.items():
        assert stderr[key] is not None, (key, str(found))
        assert abs(found.values[key] - value) <= STDERR_TOL * stderr[key], (key, str(found), stderr)


@pytest.mark.parametrize("name", ["sensor_scale", "sensor_delay"])
def test_sensor_effect_is_named_among_its_mimics(name):
    check_named(*diagnosed(name, False))


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_hidden_7b_effect_is_named_on_the_whole_catalogue(name):
    check_named(*diagnosed(name, True))


# ---------------------------------------------------------------------------------------
# the spring's codec and the sample times


@pytest.fixture(scope="module")
def series():
    return dg.prepare(measurements([], STANDARD))


# (the grids and codecs of every kind, §7b included: tests/test_registry.py)


def test_spring_codec_is_linear_in_the_spring_force(series):
    """z = (k, k (rest − rest₀)) / scales: the generalized force −k (q − rest) is linear
    in z, so halving z halves the force at any q."""
    cand = Candidate("joint_stiffness", "motor_pivot")
    cd = codec(cand, series, 1e-3)
    r0 = cand.params[1].neutral
    z = cd.encode({"stiffness": 0.02, "rest": r0 + 0.1})
    force = lambda v, q: -v["stiffness"] * (q - v["rest"])  # noqa: E731
    for q in (r0 - 0.2, r0, r0 + 0.3):
        assert force(cd.decode(z / 2), q) == pytest.approx(force(cd.decode(z), q) / 2, rel=1e-12)


def test_measured_applies_the_delay_on_the_run_sample_times(series):
    """rollouts.measured: the sensor chain with the run's own sample times, also for the
    first few samples only (θ0 of a run with a delay is its first sample)."""
    s = series[0]
    delay = fx.make_effect("sensor_delay", delay=3.0 / RATE)
    theta = np.sin(7.0 * s.t)
    got = measured(theta, s, [delay])
    np.testing.assert_allclose(got[3:], theta[:-3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[:3], theta[0], rtol=0, atol=0)
    assert measured(theta[:1], s, [delay])[0] == theta[0]


@pytest.mark.parametrize("name", ["joint_stiffness", "stribeck_friction"])
def test_the_written_model_of_a_7b_effect_reproduces_the_fit(name, tmp_path):
    """The effect found on its own candidate alone, written as a diagnosis: the reloaded
    platform_updated.xml replays the fit to REPLAY_TOL (a spring's custom text once made
    the file unreadable, a Stribeck law at 6 digits missed the tolerance by 1e-8 rad)."""
    import json

    from platform_sim.diagnose import report
    from platform_sim.diagnose.updated_model import REPLAY_TOL

    spec, runs = CASES[name]
    true = fx.parse_effect(spec)
    d = dg.diagnose(measurements([true], runs), cands=[Candidate(true.name, true.where)], max_effects=1)
    assert [(e.name, e.where) for e in d.effects] == [(true.name, true.where)], d.verdict()
    j = report.write(d, tmp_path / "out", render=False)
    assert j["updated_model_replay_max_abs_rad"] <= REPLAY_TOL
    assert json.loads((tmp_path / "out" / "diagnosis.json").read_text())["effects"][0]["name"] == name
