"""The effect catalogue (CONVENTIONS §7): each effect in MuJoCo against the same effect in
the analytic model, on all eleven standard experiments (CONVENTIONS §5); plus the
registry, the spec parser and its one-line errors, and the MjSpec edits.

Tolerances (max |θ_MuJoCo − θ_analytic| over every 0.1 ms sample):
- 1e-4° for the smooth effects (measured: ≤ 8.3e-7°, the baseline's own agreement);
- 1e-2° for dry friction and the end stop. The analytic side is exact (stick/slip and
  stop contact as events); what is left is MuJoCo's fixed-step RK4 across the kinks of
  the law. Measured: ≤ 3.3e-7° for the standard runs (they slide one way throughout),
  ≤ 4e-3° with velocity reversals and sticking (test_dry_friction_stick_slip) and
  ≤ 3e-3° with stop impacts. Both shrink when MuJoCo's timestep is cut (in proportion
  for the friction reversals, faster for the stops), so they are MuJoCo's
  discretization, not a difference in the law.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import mujoco
import numpy as np
import pytest

from platform_sim import analytic, effects, experiments, mjcf, rig_effects
from platform_sim.errors import InputError
from platform_sim.params import PAPER

SMOOTH_TOL_DEG = 1e-4
NONSMOOTH_TOL_DEG = 1e-2
SIZE_FACTOR = 100
"""Each effect must change some trajectory by more than this many tolerances."""

# One representative magnitude per candidate (name, where); realistic for this rig.
CASES = {
    ("coulomb_friction", "column_pivot"): "coulomb_friction@column_pivot:level=2e-4",
    ("coulomb_friction", "motor_pivot"): "coulomb_friction@motor_pivot:level=3e-4",
    ("coulomb_friction", "shaft_pin"): "coulomb_friction@shaft_pin:level=2e-4",
    ("coulomb_friction", "shaft_slide"): "coulomb_friction@shaft_slide:level=0.01",
    ("viscous_friction", "column_pivot"): "viscous_friction@column_pivot:coef=5e-5",
    ("viscous_friction", "motor_pivot"): "viscous_friction@motor_pivot:coef=1e-4",
    ("viscous_friction", "shaft_pin"): "viscous_friction@shaft_pin:coef=5e-5",
    ("viscous_friction", "shaft_slide"): "viscous_friction@shaft_slide:coef=0.1",
    ("payload", None): "payload:mass=0.03,x=-0.005,y=0.01",
    ("actuator_gain", None): "actuator_gain:gain=0.9",
    ("actuator_offset", None): "actuator_offset:force=0.01",
    ("actuator_lag", None): "actuator_lag:tau=0.005",
    ("sensor_bias", None): "sensor_bias:offset=0.005",
    ("base_tilt", None): "base_tilt:angle=0.02",
    ("end_stop", "column_pivot"): "end_stop@column_pivot:lower=-0.24,upper=0.24",
}
NONSMOOTH = {"coulomb_friction", "end_stop"}
SECTION_7 = [c for c in effects.candidates() if c[0] not in rig_effects.SECTION_7B]
"""The §7 catalogue; the §7b effects are tested in test_rig_effects.py."""
EXPERIMENTS = tuple(e.name for e in experiments.standard_experiments())
"""All eleven standard runs (fall, with loads, push/pull with gravity and friction off/on)."""
STOP_T_END = 0.3
"""Runs with stops end here [s]: held at a stop, they never reach 25°."""


def tolerance(name: str) -> float:
    return NONSMOOTH_TOL_DEG if name in NONSMOOTH else SMOOTH_TOL_DEG


def _experiment(name: str, effect) -> experiments.Experiment:
    exp = {e.name: e for e in experiments.standard_experiments()}[name]
    return dataclasses.replace(exp, t_end=STOP_T_END) if effect.name == "end_stop" else exp


@functools.lru_cache(maxsize=None)
def _compare(spec: str, exp_name: str) -> tuple[float, float]:
    """(max |MuJoCo − analytic| with the effect, max |with − without| in MuJoCo) [deg]."""
    effect = effects.parse_effect(spec)
    exp = _experiment(exp_name, effect)
    mj = experiments.run_mujoco(exp, effects=[effect])
    an = experiments.run_analytic(exp, mj.t, effects=[effect])
    assert len(an.t) == len(mj.t)
    dev = float(np.degrees(np.max(np.abs(experiments.deviation(mj, an)))))
    base = experiments.run_mujoco(exp)
    n = min(len(base.t), len(mj.t))
    inside = (np.abs(base.theta[:n]) <= analytic.THETA_STOP) & (np.abs(mj.theta[:n]) <= analytic.THETA_STOP)
    measured = effect.measure(mj.theta[:n])  # sensor effects act on the measurement only
    size = float(np.degrees(np.max(np.abs(measured - base.theta[:n])[inside])))
    return dev, size


def test_cases_cover_the_catalogue():
    assert set(CASES) == set(SECTION_7)
    assert {name for name, _ in CASES} == {
        "coulomb_friction", "viscous_friction", "payload", "actuator_gain", "actuator_offset",
        "actuator_lag", "sensor_bias", "base_tilt", "end_stop",
    }


@pytest.mark.parametrize("exp_name", EXPERIMENTS)
@pytest.mark.parametrize("spec", list(CASES.values()))
def test_mujoco_agrees_with_analytic(spec, exp_name):
    dev, _ = _compare(spec, exp_name)
    assert dev <= tolerance(effects.parse_effect(spec).name), f"{spec} on {exp_name}: {dev:.3g} deg"


@pytest.mark.parametrize("spec", list(CASES.values()))
def test_effect_changes_the_trajectory(spec):
    """The agreement cannot pass trivially: the effect moves θ by ≫ the tolerance."""
    size = max(_compare(spec, e)[1] for e in EXPERIMENTS)
    assert size > SIZE_FACTOR * tolerance(effects.parse_effect(spec).name), f"{spec}: {size:.3g} deg"


@pytest.mark.parametrize("joint,level", [
    ("column_pivot", 3e-4), ("motor_pivot", 5e-4), ("shaft_pin", 2e-4), ("shaft_slide", 0.01)])
def test_dry_friction_stick_slip(joint, level):
    """A load that makes the platform swing about an equilibrium: the friction reverses
    with the velocity, and the platform comes to rest and sticks, in both models."""
    fx = [effects.parse_effect("payload:mass=0.02,x=0.005,y=0.01"),
          effects.parse_effect(f"coulomb_friction@{joint}:level={level}")]
    exp = experiments.Experiment("swing", -experiments.THETA_LIMIT, t_end=1.0)
    mj = experiments.run_mujoco(exp, effects=fx)
    an = experiments.run_analytic(exp, mj.t, effects=fx)
    v = mj.extra["dtheta"]
    moving = v[np.abs(v) > 1e-3]
    assert np.count_nonzero(np.diff(np.sign(moving))) >= 1  # it reversed
    assert an.extra["dtheta"][-1] == 0.0 and abs(v[-1]) < 1e-6  # stuck (MuJoCo creeps ~1e-8 rad/s)
    assert np.degrees(np.max(np.abs(mj.theta - an.theta))) <= NONSMOOTH_TOL_DEG


def test_effects_compose():
    """Seven effects at once still agree (dry friction sets the tolerance)."""
    fx = [effects.parse_effect(s) for s in (
        "coulomb_friction@shaft_pin:level=1e-4", "viscous_friction@motor_pivot:coef=5e-5",
        "payload:mass=0.01,x=0.005,y=0.005", "actuator_gain:gain=1.1", "actuator_offset:force=-0.01",
        "actuator_lag:tau=0.003", "base_tilt:angle=-0.03")]
    exp = {e.name: e for e in experiments.standard_experiments()}["push_gravity_friction"]
    mj = experiments.run_mujoco(exp, effects=fx)
    an = experiments.run_analytic(exp, mj.t, effects=fx)
    assert np.degrees(np.max(np.abs(mj.theta - an.theta))) <= NONSMOOTH_TOL_DEG


# ---------------------------------------------------------------------------------------
# the registry


def test_candidates_are_every_effect_at_every_joint():
    cands = SECTION_7
    assert len(cands) == len(set(cands)) == 15
    assert [w for n, w in cands if n == "coulomb_friction"] == list(effects.JOINTS)
    assert [w for n, w in cands if n == "end_stop"] == ["column_pivot"]


@pytest.mark.parametrize("name,where", effects.candidates())
def test_param_infos_are_usable_bounds(name, where):
    infos = effects.param_infos(name, where)
    assert infos and [p.name for p in infos] == [p.name for p in effects.REGISTRY[name].params]
    for p in infos:
        assert p.lower < p.upper and p.scale > 0 and p.lower <= p.neutral <= p.upper
        # a step of one scale from neutral, into the bounds, stays in them
        step = p.neutral + p.scale if p.neutral + p.scale <= p.upper else p.neutral - p.scale
        assert p.lower <= step <= p.upper
    values = {p.name: p.neutral + p.scale if p.neutral + p.scale <= p.upper else p.neutral - p.scale for p in infos}
    e = effects.make_effect(name, where, **values)
    assert e.param_infos == infos and effects.parse_effect(str(e)) == e


def test_slide_units_are_forces():
    assert effects.param_infos("coulomb_friction", "shaft_slide")[0].unit == "N"
    assert effects.param_infos("coulomb_friction", "column_pivot")[0].unit == "N m"
    assert effects.param_infos("viscous_friction", "shaft_slide")[0].unit == "N s/m"


@pytest.mark.parametrize("text,message", [
    ("coulomb_friction@knee:level=1e-4",
     "bad effect 'coulomb_friction@knee:level=1e-4': effect coulomb_friction: unknown joint 'knee' "
     "(one of column_pivot, motor_pivot, shaft_slide, shaft_pin)"),
    ("stiction@column_pivot:level=1e-4",
     "bad effect 'stiction@column_pivot:level=1e-4': unknown effect 'stiction' (known: coulomb_friction, "
     "viscous_friction, payload, actuator_gain, actuator_offset, actuator_lag, sensor_bias, base_tilt, end_stop, "
     "stribeck_friction, joint_stiffness, sensor_scale, sensor_delay)"),
    ("coulomb_friction@column_pivot:lvl=1e-4",
     "bad effect 'coulomb_friction@column_pivot:lvl=1e-4': effect coulomb_friction has no parameter 'lvl' "
     "(it has: level)"),
    ("payload:mass=0.01",
     "bad effect 'payload:mass=0.01': effect payload: missing parameter(s) x, y"),
    ("coulomb_friction@column_pivot",
     "bad effect 'coulomb_friction@column_pivot': effect coulomb_friction: missing parameter(s) level"),
    ("payload:mass=,x=0,y=0", "bad effect 'payload:mass=,x=0,y=0': missing value for mass"),
    ("payload:mass=heavy,x=0,y=0", "bad effect 'payload:mass=heavy,x=0,y=0': value of mass is not a number: 'heavy'"),
    ("payload:mass=-0.01,x=0,y=0",
     "bad effect 'payload:mass=-0.01,x=0,y=0': effect payload: mass = -0.01 kg is not physical (need >= 0 and <= 1)"),
    ("actuator_lag:tau=0",
     "bad effect 'actuator_lag:tau=0': effect actuator_lag: tau = 0 s is not physical (need > 0 and <= 0.5)"),
    ("actuator_lag:tau=-0.01",
     "bad effect 'actuator_lag:tau=-0.01': effect actuator_lag: tau = -0.01 s is not physical (need > 0 and <= 0.5)"),
    ("coulomb_friction@column_pivot:level=-1e-4",
     "bad effect 'coulomb_friction@column_pivot:level=-1e-4': effect coulomb_friction: level = -0.0001 N m "
     "is not physical (need >= 0 and <= 0.02)"),
    ("coulomb_friction@shaft_slide:level=-0.01",
     "bad effect 'coulomb_friction@shaft_slide:level=-0.01': effect coulomb_friction: level = -0.01 N "
     "is not physical (need >= 0 and <= 0.5)"),
    ("viscous_friction@motor_pivot:coef=-1e-5",
     "bad effect 'viscous_friction@motor_pivot:coef=-1e-5': effect viscous_friction: coef = -1e-05 N m s/rad "
     "is not physical (need >= 0 and <= 0.01)"),
    ("sensor_bias:offset=nan", "bad effect 'sensor_bias:offset=nan': effect sensor_bias: offset must be a finite number, got nan"),
    ("end_stop@column_pivot:lower=0.2,upper=-0.2",
     "bad effect 'end_stop@column_pivot:lower=0.2,upper=-0.2': effect end_stop: need lower < upper, "
     "got lower = 0.2 >= upper = -0.2 rad"),
    ("end_stop@shaft_slide:lower=-0.2,upper=0.2",
     "bad effect 'end_stop@shaft_slide:lower=-0.2,upper=0.2': effect end_stop: unknown joint 'shaft_slide' "
     "(one of column_pivot)"),
    ("coulomb_friction:level=1e-4",
     "bad effect 'coulomb_friction:level=1e-4': effect coulomb_friction needs a joint: coulomb_friction@JOINT "
     "with JOINT one of column_pivot, motor_pivot, shaft_slide, shaft_pin"),
    ("payload@column_pivot:mass=0.01,x=0,y=0",
     "bad effect 'payload@column_pivot:mass=0.01,x=0,y=0': effect payload takes no joint, got @column_pivot"),
    ("payload:mass=0.01,mass=0.02,x=0,y=0",
     "bad effect 'payload:mass=0.01,mass=0.02,x=0,y=0': parameter mass given twice"),
    ("payload:mass", "bad effect 'payload:mass': 'mass' is not param=value"),
    ("", "bad effect '': empty effect spec (expected name[@where]:param=value,...)"),
    ("two words", "bad effect 'two words': expected name[@where]:param=value,..."),
])
def test_bad_effect_specs(text, message):
    with pytest.raises(InputError) as info:
        effects.parse_effect(text)
    assert str(info.value) == message and "\n" not in message


def test_parse_round_trip():
    e = effects.parse_effect(" coulomb_friction @ column_pivot : level = 4e-4 ")
    assert (e.name, e.where, dict(e.values)) == ("coulomb_friction", "column_pivot", {"level": 4e-4})
    assert str(e) == "coulomb_friction@column_pivot:level=0.0004" and effects.parse_effect(str(e)) == e


@pytest.mark.parametrize("spec", ["actuator_lag:tau=0.01", "end_stop@column_pivot:lower=-0.3,upper=0.3"])
def test_twice_is_an_error(spec):
    e = effects.parse_effect(spec)
    with pytest.raises(InputError, match="given twice"):
        mjcf.build_model(PAPER, effects=[e, e])
    with pytest.raises(InputError, match="given twice"):
        e.modify_analytic(e.modify_analytic(analytic.Model()))


# ---------------------------------------------------------------------------------------
# what each effect writes into the MuJoCo model


def _compiled(*specs: str) -> mujoco.MjModel:
    return mjcf.build_model(PAPER, effects=[effects.parse_effect(s) for s in specs])


def test_coulomb_goes_on_the_joint_or_the_pin_tendon():
    m = _compiled("coulomb_friction@column_pivot:level=2e-4", "coulomb_friction@shaft_pin:level=3e-4")
    pin = m.tendon("shaft_pin").id
    assert m.joint("column_pivot").frictionloss[0] == 2e-4 and m.tendon_frictionloss[pin] == 3e-4
    assert m.joint("motor_pivot").frictionloss[0] == 0.0
    np.testing.assert_array_equal(m.tendon_solref_fri[pin], [2 * m.opt.timestep, 1.0])
    np.testing.assert_array_equal(m.tendon_solimp_fri[pin][:2], [effects.FRICTION_IMPEDANCE] * 2)


def test_viscous_adds_to_the_nominal_damping():
    m = _compiled("viscous_friction@shaft_slide:coef=0.1", "viscous_friction@shaft_pin:coef=1e-4")
    assert m.joint("shaft_slide").damping[0] == pytest.approx(PAPER.c4 + 0.1, rel=1e-15)
    assert m.tendon_damping[m.tendon("shaft_pin").id] == pytest.approx(PAPER.c2 + 1e-4, rel=1e-15)


def test_actuator_effects():
    m = _compiled("actuator_gain:gain=1.2", "actuator_gain:gain=0.5", "actuator_offset:force=0.01",
                  "actuator_lag:tau=0.02")
    act = m.actuator("motor")
    assert act.gainprm[0] == pytest.approx(0.6, rel=1e-15) and act.biasprm[0] == 0.01
    assert act.biastype[0] == mujoco.mjtBias.mjBIAS_AFFINE and act.dyntype[0] == mujoco.mjtDyn.mjDYN_FILTER
    assert act.dynprm[0] == 0.02 and m.na == 1


@pytest.mark.parametrize("angles", [(0.05,), (0.03, 0.02), (-0.1,)])
def test_base_tilt_is_the_gravity_direction(angles):
    m = _compiled(*(f"base_tilt:angle={a}" for a in angles))
    beta = sum(angles)
    np.testing.assert_allclose(m.opt.gravity, [-PAPER.g * math.sin(beta), 0, -PAPER.g * math.cos(beta)],
                               rtol=0, atol=1e-14)


def test_end_stop_is_a_joint_range():
    m = _compiled("end_stop@column_pivot:lower=-0.2,upper=0.25")
    j = m.joint("column_pivot")
    assert m.jnt_limited[j.id] == 1 and list(j.range) == [-0.2, 0.25]
    assert list(j.solref) == [effects.END_STOP_TIMECONST, 1.0]


def test_sensor_bias_is_measurement_only():
    e = effects.parse_effect("sensor_bias:offset=0.005")
    base, biased = mjcf.build_model(PAPER), _compiled(str(e))
    assert biased.nq == base.nq and np.array_equal(biased.opt.gravity, base.opt.gravity)
    assert e.modify_analytic(analytic.Model()) == analytic.Model()
    np.testing.assert_allclose(effects.measure(np.array([0.1, -0.2]), [e, e]), [0.11, -0.19], rtol=0, atol=1e-16)
