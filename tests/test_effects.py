"""The effect catalogue (docs/conventions.md §7, §7b): each effect in MuJoCo against the same
effect in the analytic model, on all eleven standard experiments (docs/conventions.md §5);
plus the registry, the spec parser and its one-line errors, and the MjSpec edits.

The cases and their tolerances are what each kind declares (``EffectKind.crossval``,
:mod:`platform_sim.effect_crossval`, whose docstring says why); ``platform-sim effects
--check`` prints the measured deviations. ``crossval.agreement`` caches each run, so the
session runs every case once (tests/test_docs_quotes.py's check reads the same cache).
"""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

from platform_sim import analytic, effects, experiments, mjcf, reference
from platform_sim import effect_crossval as crossval
from platform_sim.errors import InputError
from platform_sim.params import PAPER

SIZE_FACTOR = 100
"""Each effect must change some trajectory by more than this many tolerances."""
CASES = crossval.CASES
NONSMOOTH_TOL_DEG = crossval.NONSMOOTH_TOL_DEG
EXPERIMENTS = tuple(e.name for e in experiments.standard_experiments())
"""All eleven standard runs (fall, with loads, push/pull with gravity and friction off/on)."""


def test_cases_cover_the_catalogue():
    """Every candidate of the registry, §7b included, has its case; the tolerance class
    is its kind's."""
    assert list(CASES) == effects.candidates()
    assert {name for name, _ in CASES} == set(effects.REGISTRY)
    assert crossval.tolerance("stribeck_friction") == crossval.tolerance("coulomb_friction") == NONSMOOTH_TOL_DEG
    assert crossval.tolerance("sensor_delay") == crossval.tolerance("joint_stiffness") == crossval.SMOOTH_TOL_DEG


def test_effects_check_covers_every_kind(cli):
    """``platform-sim effects --check`` runs every case of the registry with its kind's
    tolerance class, and says so in its JSON (the runs are the cache this file shares)."""
    code, out, err = cli("effects", "--check", "--json", "--quiet")
    doc = json.loads(out)
    assert code == 0 and err == "" and [c["spec"] for c in doc["cases"]] == list(CASES.values())
    for (name, _), case in zip(CASES, doc["cases"]):
        cls = effects.REGISTRY[name].crossval.tolerance
        assert (case["tolerance_class"], case["tolerance_deg"], case["pass"]) == (cls.key, cls.tol_deg, True)
    assert set(doc["summary"]) == {"smooth_max_dev_deg", "dry_friction_max_dev_deg", "end_stop_max_dev_deg",
                                   "min_size_deg", "max_size_deg"}


def test_effects_check_says_each_case_on_stderr(effects_check):
    """Issue 18 item 5: the check takes a minute; it names each case as it starts it."""
    lines = effects_check[2].splitlines()
    assert lines == [f"effects --check: effect {k}/{len(CASES)}: {spec}" for k, spec in enumerate(CASES.values(), 1)]


@pytest.mark.parametrize("exp_name", EXPERIMENTS)
@pytest.mark.parametrize("spec", list(CASES.values()))
def test_mujoco_agrees_with_analytic(spec, exp_name):
    dev = crossval.agreement(spec, exp_name).dev_deg
    assert dev <= crossval.tolerance(effects.parse_effect(spec).name), f"{spec} on {exp_name}: {dev:.3g} deg"


@pytest.mark.parametrize("spec", list(CASES.values()))
def test_effect_changes_the_trajectory(spec):
    """The agreement cannot pass trivially: the effect moves θ by ≫ the tolerance."""
    size = max(crossval.agreement(spec, e).size_deg for e in EXPERIMENTS)
    assert size > SIZE_FACTOR * crossval.tolerance(effects.parse_effect(spec).name), f"{spec}: {size:.3g} deg"


@pytest.mark.parametrize("joint,level", [
    ("column_pivot", 3e-4), ("motor_pivot", 5e-4), ("shaft_pin", 2e-4), ("shaft_slide", 0.01)])
def test_dry_friction_stick_slip(joint, level):
    """A load that makes the platform swing about an equilibrium: the friction reverses
    with the velocity, and the platform comes to rest and sticks, in both models."""
    fx = [effects.parse_effect("payload:mass=0.02,x=0.005,y=0.01"),
          effects.parse_effect(f"coulomb_friction@{joint}:level={level}")]
    exp = experiments.Experiment("swing", -reference.THETA_LIMIT, t_end=1.0)
    mj = experiments.run_mujoco(exp, effects=fx)
    an = experiments.run_analytic(exp, mj.t, effects=fx)
    v = mj.dtheta
    moving = v[np.abs(v) > 1e-3]
    assert np.count_nonzero(np.diff(np.sign(moving))) >= 1  # it reversed
    assert an.dtheta[-1] == 0.0 and abs(v[-1]) < 1e-6  # stuck (MuJoCo creeps ~1e-8 rad/s)
    assert np.degrees(np.max(np.abs(mj.theta - an.theta))) <= NONSMOOTH_TOL_DEG


def test_effects_compose():
    """Seven effects at once still agree (dry friction sets the tolerance)."""
    fx = [effects.parse_effect(s) for s in (
        "coulomb_friction@shaft_pin:level=1e-4", "viscous_friction@motor_pivot:coef=5e-5",
        "payload:mass=0.01,x=0.005,y=0.005", "actuator_gain:gain=1.1", "actuator_offset:force=-0.01",
        "actuator_lag:tau=0.003", "base_tilt:angle=-0.03")]
    exp = experiments.standard("push_gravity_friction")
    mj = experiments.run_mujoco(exp, effects=fx)
    an = experiments.run_analytic(exp, mj.t, effects=fx)
    assert np.degrees(np.max(np.abs(mj.theta - an.theta))) <= NONSMOOTH_TOL_DEG


# ---------------------------------------------------------------------------------------
# the registry


def test_candidates_are_every_effect_at_every_joint():
    cands = effects.candidates()
    section_7 = [c for c in cands if effects.REGISTRY[c[0]].section == "7"]
    assert len(cands) == len(set(cands)) == 28 and len(section_7) == 15
    assert [w for n, w in cands if n == "load_friction"] == ["column_pivot", "motor_pivot", "shaft_pin"]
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
     "stribeck_friction, joint_stiffness, sensor_scale, sensor_delay, load_friction)"),
    ("coulomb_friction@column_pivot:lvl=1e-4",
     "bad effect 'coulomb_friction@column_pivot:lvl=1e-4': unknown parameter 'lvl' (known: level)"),
    ("payload:mass=0.01",
     "bad effect 'payload:mass=0.01': effect payload: missing parameter(s) x, y"),
    ("coulomb_friction@column_pivot",
     "bad effect 'coulomb_friction@column_pivot': effect coulomb_friction: missing parameter(s) level"),
    ("payload:mass=,x=0,y=0", "bad effect 'payload:mass=,x=0,y=0': mass needs a value"),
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
    ("sensor_bias:offset=nan", "bad effect 'sensor_bias:offset=nan': offset must be finite, got nan"),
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
     "bad effect 'payload:mass=0.01,mass=0.02,x=0,y=0': mass given twice"),
    ("payload:mass", "bad effect 'payload:mass': 'mass' is not parameter=value"),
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


# ---------------------------------------------------------------------------------------
# `platform-sim effects`: the vocabulary as the registry holds it


def _registry_params():
    """(effect, where-label, ParamInfo) for every parameter the registry knows."""
    for kind in effects.REGISTRY.values():
        for info in kind.params:
            yield kind.name, None, info
        for joint, infos in kind.joint_params.items():
            for info in infos:
                yield kind.name, joint, info


def test_effects_json_lists_every_registered_effect_and_parameter(cli):
    code, out, err = cli("effects", "--json")
    assert code == 0 and err == ""
    doc = json.loads(out)
    listed = {e["name"]: e for e in doc["effects"]}
    assert list(listed) == list(effects.REGISTRY)
    n = 0
    for name, joint, info in _registry_params():
        entry = listed[name]
        params = entry["params"] if joint is None else entry["params_at"][joint]
        (p,) = [p for p in params if p["name"] == info.name]
        assert (p["unit"], p["lower"], p["upper"], p["lower_open"], p["neutral"], p["typical"]) == (
            info.unit, info.lower, info.upper, info.open_lower, info.neutral, info.scale)
        n += 1
    assert n == sum(len(p) for e in doc["effects"] for p in [e["params"], *e["params_at"].values()])
    for name, entry in listed.items():
        assert entry["where"] == list(effects.REGISTRY[name].joints)
        assert entry["meaning"] == effects.REGISTRY[name].doc


def test_effects_text_names_every_parameter_with_its_unit(cli):
    code, out, _ = cli("effects")
    assert code == 0
    for name, joint, info in _registry_params():
        at = f" at {joint}" if joint else ""
        unit = info.unit if info.unit != "-" else "1"
        assert f"    {info.name}{at} [{unit}] in " in out, (name, joint, info.name)
    for kind in effects.REGISTRY.values():
        assert f"\n{kind.name} " in out


@pytest.mark.parametrize("argv", [("--json", "--markdown"), ("--check", "--markdown")])
def test_effects_refuses_conflicting_outputs(cli, argv):
    code, out, err = cli("effects", *argv)
    assert code == 2 and out == "" and err.startswith("error: platform-sim effects: ") and err.count("\n") == 1


@pytest.mark.parametrize("spec", list(CASES.values()))
def test_the_listed_bounds_are_the_parser_bounds(spec):
    """A value just outside a listed bound is refused by the parser, the bound itself is
    accepted (unless open), so the listing cannot drift from what the parser enforces."""
    effect = effects.parse_effect(spec)
    for info in effect.param_infos:
        where = f"@{effect.where}" if effect.where else ""
        others = {k: v for k, v in effect.values.items() if k != info.name}
        for value, ok in ((info.upper, True), (info.upper * 1.01 + 1e-9, False),
                          (info.lower, not info.open_lower), (info.lower - abs(info.lower) * 0.01 - 1e-9, False)):
            vals = ",".join(f"{k}={v!r}" for k, v in {**others, info.name: value}.items())
            text = f"{effect.name}{where}:{vals}"
            if ok:
                # in bounds: accepted, unless the values fail a joint condition (lower <
                # upper, kinetic <= static), which is no bound
                try:
                    effects.parse_effect(text)
                except InputError as exc:
                    assert "is not physical" not in str(exc), text
            else:
                with pytest.raises(InputError, match="is not physical"):
                    effects.parse_effect(text)
