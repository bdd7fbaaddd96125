"""The effects of docs/conventions.md §7b beyond their cross-validation (which
tests/test_effects.py runs for every kind of the registry, on all eleven standard
experiments): closed-form checks of the spring and of the friction law, the Python
stepping that carries Stribeck friction in MuJoCo, the sensor effects on known signals,
the CLI.

Tolerances (max |θ_MuJoCo − θ_analytic|) are the kinds' classes
(:mod:`platform_sim.effect_crossval`):
- ``joint_stiffness``: 1e-4°, as the smooth §7 effects (measured: ≤ 2.9e-7°).
- ``stribeck_friction``: 1e-2°, dry friction's tolerance. MuJoCo has no velocity-dependent
  dry friction; a model with a Stribeck effect is stepped in Python
  (:mod:`platform_sim.stepping`), its ``frictionloss`` set before each step to the §7b
  level at the current rate, while the analytic model is the exact law with its stick/slip
  events (measured: ≤ 1.1e-6° on the standard experiments for the cases of the registry,
  against 4.1e-2° for frictionloss at the kinetic level alone; a platform held between
  the kinetic and the static level sticks in both, and breaks away within 6.1e-5° of each
  other).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from platform_sim import analytic, effects, experiments, kinematics, linearize, mjcf, simulation, stepping
from platform_sim import effect_crossval as crossval
from platform_sim.commands import simulate as sim
from platform_sim.effects.joints import joint_value
from platform_sim.errors import InputError
from platform_sim.params import PAPER
from platform_sim.sensor import Sensor

SMOOTH_TOL_DEG = crossval.SMOOTH_TOL_DEG
NONSMOOTH_TOL_DEG = crossval.NONSMOOTH_TOL_DEG
CASES = crossval.CASES


def _exp(name: str) -> experiments.Experiment:
    return {e.name: e for e in experiments.standard_experiments()}[name]


def _max_deg(a, b) -> float:
    n = min(len(a), len(b))
    return float(np.degrees(np.max(np.abs(np.asarray(a[:n]) - np.asarray(b[:n])))))


@pytest.mark.parametrize("where", [pytest.param(w, marks=() if w == "motor_pivot" else (pytest.mark.slow,))
                                   for w in effects.JOINTS])
def test_stribeck_cross_validation_sees_the_stepping(where):
    """The cross-validation of a Stribeck case is not trivial: what the stepping adds over
    frictionloss at the kinetic level moves θ by more than the dry-friction tolerance
    (measured on fall_load_50g: 0.11° to 0.16°, 11 to 16 tolerances), and by far more than
    MuJoCo and the analytic model differ."""
    e = effects.parse_effect(CASES[("stribeck_friction", where)])
    exp = _exp("fall_load_50g")
    mj = experiments.run_mujoco(exp, effects=[e])
    dev = _max_deg(mj.theta, experiments.run_analytic(exp, mj.t, effects=[e]).theta)
    level = effects.make_effect("coulomb_friction", where, level=e.values["kinetic"])
    excess = _max_deg(mj.theta, experiments.run_mujoco(exp, effects=[level]).theta)
    assert excess > 5 * crossval.tolerance("stribeck_friction") and excess > 1000 * dev, (excess, dev)


def test_effects_compose():
    """Two springs at one joint (MuJoCo merges them into one), a third at another joint and
    the three sensor effects at once: the models agree through the one sensor chain."""
    fx = [effects.parse_effect(s) for s in (
        "joint_stiffness@shaft_pin:stiffness=0.01,rest=-1.1", "joint_stiffness@shaft_pin:stiffness=0.02,rest=-1.3",
        "joint_stiffness@column_pivot:stiffness=0.005,rest=-0.1", "sensor_scale:factor=1.05",
        "sensor_delay:delay=0.002", "sensor_bias:offset=0.01")]
    exp = _exp("pull_gravity_friction")
    mj = experiments.run_mujoco(exp, effects=fx)
    an = experiments.run_analytic(exp, mj.t, effects=fx)
    assert _max_deg(effects.measure(mj.theta, fx, mj.t), effects.measure(an.theta, fx, an.t)) <= SMOOTH_TOL_DEG
    assert _max_deg(mj.theta, experiments.run_mujoco(exp).theta) > 1.0


# ---------------------------------------------------------------------------------------
# joint_stiffness: the spring in MuJoCo and in closed form


def _spring_force(where: str, theta0: float, stiffness: float, offset: float) -> np.ndarray:
    """MuJoCo's qfrc_spring per dof at θ0, rest = the joint's absolute value there + offset."""
    kin = kinematics.evaluate(theta0, PAPER)
    rest = float(joint_value(where, theta0, kin)) + offset
    e = effects.make_effect("joint_stiffness", where, stiffness=stiffness, rest=rest)
    model = mjcf.build_model(PAPER, effects=[e])
    data = simulation.assemble(model, theta0, PAPER)
    return np.array([data.qfrc_spring[model.joint(j).dofadr[0]] for j in ("column_pivot", "motor_pivot",
                                                                           "shaft_slide")])


@pytest.mark.parametrize("where,sign", [
    ("column_pivot", (1, 0, 0)), ("motor_pivot", (0, 1, 0)), ("shaft_slide", (0, 0, 1)), ("shaft_pin", (1, -1, 0))])
@pytest.mark.parametrize("theta0_deg", [-13.0, 7.0])
def test_spring_is_relaxed_at_rest(where, sign, theta0_deg):
    """``rest`` is the joint's absolute value (the joints' ``ref`` makes qpos absolute): no
    spring force there, and k·δ on the joint's dofs (the pin tendon's θ − α) δ before it."""
    theta0 = math.radians(theta0_deg)
    # (the pin tendon's length θ − α is rounded: 1 ulp of 1.5 rad is 2e-18 N m at k = 0.01)
    np.testing.assert_allclose(_spring_force(where, theta0, 0.01, 0.0), 0.0, rtol=0, atol=1e-17)
    delta = 1e-3
    np.testing.assert_allclose(_spring_force(where, theta0, 0.01, delta), 0.01 * delta * np.array(sign),
                               rtol=1e-9, atol=1e-18)


@pytest.mark.parametrize("where,stiffness", [
    ("column_pivot", 0.01), ("motor_pivot", 0.03), ("shaft_pin", 0.01), ("shaft_slide", 10.0)])
def test_spring_oscillates_at_the_linearized_frequency(where, stiffness):
    """Gravity and friction off, F = 0, the spring relaxed at θ = 0: a small swing about
    θ = 0 at ω = |∂q/∂θ| sqrt(k / M(0)), M from ``linearize`` (the generalized inertia)."""
    rest = float(joint_value(where, 0.0, kinematics.evaluate(0.0, PAPER)))
    e = effects.make_effect("joint_stiffness", where, stiffness=stiffness, rest=rest)
    exp = experiments.Experiment("swing", math.radians(0.5), gravity=False, friction=False, t_end=2.0)
    tr = experiments.run_mujoco(exp, effects=[e])
    up = np.flatnonzero((tr.theta[:-1] < 0) & (tr.theta[1:] >= 0))
    t_up = tr.t[up] - tr.theta[up] * (tr.t[up + 1] - tr.t[up]) / (tr.theta[up + 1] - tr.theta[up])
    assert len(t_up) >= 3
    omega = 2 * math.pi / np.mean(np.diff(t_up))
    M = linearize.linearize(0.0, analytic.Model(params=PAPER.without_gravity().without_friction())).M
    jac = float(analytic.joint_rate_jacobians(kinematics.evaluate(0.0, PAPER))[where])
    assert omega == pytest.approx(abs(jac) * math.sqrt(stiffness / M), rel=1e-3)
    # energy conservation: the turning points lie symmetric about rest in the joint's value
    dq = joint_value(where, tr.theta, kinematics.evaluate(tr.theta, PAPER)) - rest
    assert dq.max() == pytest.approx(-dq.min(), rel=1e-5)


def test_spring_is_written_into_the_mjcf():
    specs = ["joint_stiffness@motor_pivot:stiffness=0.02,rest=1.3",
             "joint_stiffness@shaft_pin:stiffness=0.01,rest=-1.1", "joint_stiffness@shaft_pin:stiffness=0.03,rest=-1.3"]
    spec = mjcf.load_spec(PAPER, effects=[effects.parse_effect(s) for s in specs])
    m = spec.compile()
    motor = m.joint("motor_pivot")
    assert m.jnt_stiffness[motor.id] == 0.02 and m.qpos_spring[motor.qposadr[0]] == 1.3
    pin = m.tendon("shaft_pin").id
    assert m.tendon_stiffness[pin] == pytest.approx(0.04, rel=1e-15)
    np.testing.assert_allclose(m.tendon_lengthspring[pin], [(0.01 * -1.1 + 0.03 * -1.3) / 0.04] * 2, rtol=1e-15)
    xml = spec.to_xml()
    assert "joint_stiffness@shaft_pin_1" in xml and 'springref="1.3"' in xml and 'springlength="-1.25"' in xml
    reread = mujoco.MjModel.from_xml_string(xml)
    np.testing.assert_array_equal(reread.tendon_lengthspring[pin], m.tendon_lengthspring[pin])


# ---------------------------------------------------------------------------------------
# stribeck_friction: the exact law of the analytic model


def _load_at(theta0: float, where: str) -> float:
    """The gravity load on joint ``where`` at rest at θ0 [N m or N]: |∂U/∂θ| / |∂q/∂θ|."""
    kin = kinematics.evaluate(theta0, PAPER)
    jac = float(analytic.joint_rate_jacobians(kin)[where])
    return abs(float(analytic.terms(theta0, analytic.Model()).dU)) / abs(jac)


@pytest.mark.parametrize("where", effects.JOINTS)
def test_stribeck_sticks_below_static_and_breaks_away_above(where):
    """The §7b law: at rest the joint holds while the load stays below ``static``, even
    when the load exceeds ``kinetic``."""
    theta0, load = -experiments.THETA_LIMIT, _load_at(-experiments.THETA_LIMIT, where)
    exp = experiments.Experiment("hold", theta0, t_end=0.2)

    def run(static):
        e = effects.make_effect("stribeck_friction", where, static=static, kinetic=0.5 * load,
                                speed=effects.param_infos("stribeck_friction", where)[2].scale)
        return experiments.run_analytic(exp, np.linspace(0, 0.2, 201), effects=[e])

    held, slides = run(1.01 * load), run(0.99 * load)
    assert np.all(held.theta == theta0) and np.all(held.dtheta == 0.0)
    assert slides.theta[-1] - theta0 > math.radians(1.0)


@pytest.mark.parametrize("where", effects.JOINTS)
def test_stribeck_sticks_and_breaks_away_in_mujoco_as_in_the_analytic_model(where):
    """The stepped MuJoCo model (platform_sim.stepping) holds a platform whose gravity load
    lies between the kinetic and the static level (creep ≤ 1e-4°), and lets it go like the
    exact law when the static level is below the load."""
    theta0, load = -experiments.THETA_LIMIT, _load_at(-experiments.THETA_LIMIT, where)
    exp = experiments.Experiment("hold", theta0, t_end=0.2)
    speed = effects.param_infos("stribeck_friction", where)[2].scale
    for factor in (1.05, 0.95):
        e = effects.make_effect("stribeck_friction", where, static=factor * load, kinetic=0.5 * load, speed=speed)
        mj = experiments.run_mujoco(exp, effects=[e])
        an = experiments.run_analytic(exp, mj.t, effects=[e])
        if factor > 1:
            assert _max_deg(mj.theta, np.full_like(mj.theta, theta0)) <= 1e-4
        else:
            assert mj.theta[-1] - theta0 > math.radians(5.0)
        assert _max_deg(mj.theta, an.theta) <= NONSMOOTH_TOL_DEG


def test_stepping_is_mujoco_rollout_when_nothing_varies():
    """The Python stepping loop records what mujoco.rollout records (bit for bit on a
    model whose friction does not vary)."""
    e = effects.parse_effect("coulomb_friction@column_pivot:level=3e-4")
    model = mjcf.build_model(PAPER, effects=[e])
    states0 = np.stack([simulation.initial_state(model, th, PAPER) for th in (-0.2, 0.1)])
    ctrl = np.zeros((2, 500, model.nu))
    ctrl[1, 100:] = 0.2
    from mujoco import rollout

    # Fresh data per trajectory: mujoco.rollout leaves the previous trajectory's kinetic
    # energy in the first sensor row of the next one (the stepping resets the data).
    for b in range(2):
        want = rollout.rollout(model, mujoco.MjData(model), states0[b:b + 1], ctrl[b:b + 1])
        got = stepping.rollout(model, mujoco.MjData(model), states0[b:b + 1], ctrl[b:b + 1])
        for x, y in zip(got, want):
            np.testing.assert_array_equal(x, y)
    assert not stepping.needs_stepping(model)


@pytest.mark.parametrize("where", effects.JOINTS)
def test_stepping_in_stretches_is_the_loop_to_the_bit(where):
    """Diagnose's models (the solver started cold each step): the stretches where every
    Stribeck joint is fast, run by mujoco.rollout in threads, and the rest in Python, give
    the Python loop's states and θ to the bit."""
    from mujoco import rollout

    spec = CASES[("stribeck_friction", where)]
    model = mjcf.load_spec(PAPER, effects=[effects.parse_effect(spec)], timestep=1e-3).compile()
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)
    runs = ((-0.2269, 0.0), (-0.2269, 0.2), (0.2269, -0.2), (0.2269, -0.03))
    states0 = np.stack([simulation.initial_state(model, th, PAPER) for th, _ in runs])
    ctrl = np.stack([np.full((400, model.nu), f) for _, f in runs])
    loop = stepping.rollout(model, mujoco.MjData(model), states0, ctrl)
    in_c = [0]
    fast = stepping._fast

    def counted(m, plan, start, states, v_prev):
        ok = fast(m, plan, start, states, v_prev)
        in_c[0] += ok * states.shape[0]
        return ok

    pool = rollout.Rollout(nthread=2)
    datas = [mujoco.MjData(model) for _ in range(2)]
    try:
        stepping._fast = counted
        got = stepping.rollout(model, datas[0], states0, ctrl, run=pool.rollout, datas=datas)
    finally:
        stepping._fast = fast
        pool.close()
    np.testing.assert_array_equal(got[0], loop[0])
    theta = slice(0, 5)  # θ, α, S, θ̇ and the loop's gap (not the energies: stale in a reused MjData)
    np.testing.assert_array_equal(got[1][:, :, theta], loop[1][:, :, theta])
    np.testing.assert_array_equal(model.dof_frictionloss, mjcf.load_spec(
        PAPER, effects=[effects.parse_effect(spec)], timestep=1e-3).compile().dof_frictionloss)
    assert in_c[0] >= 2 * stepping.STRETCH  # some of fall, push and pull ran in C


@pytest.mark.parametrize("where", effects.JOINTS)
def test_stribeck_at_vanishing_speed_is_coulomb_at_kinetic(where):
    """speed → 0: past the break-away the level is ``kinetic`` at once."""
    spec = CASES[("stribeck_friction", where)]
    e = effects.parse_effect(spec)
    fast = effects.make_effect(e.name, where, **{**e.values, "speed": 1e-7 * e.values["speed"]})
    level = effects.make_effect("coulomb_friction", where, level=e.values["kinetic"])
    exp = _exp("push_gravity_friction")
    t = np.linspace(0, 0.1, 101)
    a = experiments.run_analytic(exp, t, effects=[fast])
    b = experiments.run_analytic(exp, t, effects=[level])
    assert _max_deg(a.theta, b.theta) <= 1e-6
    assert _max_deg(experiments.run_analytic(exp, t, effects=[e]).theta, b.theta) > 1e-3


def test_stribeck_is_described_in_the_mjcf():
    e = effects.parse_effect(CASES[("stribeck_friction", "shaft_pin")])
    spec = mjcf.load_spec(PAPER, effects=[e])
    m = spec.compile()
    assert m.tendon_frictionloss[m.tendon("shaft_pin").id] == 2e-4
    assert "stribeck_friction@shaft_pin_0" in spec.to_xml() and "frictionloss += kinetic" in spec.to_xml()
    np.testing.assert_array_equal(m.numeric("stribeck_friction@shaft_pin_0").data, [3e-4, 2e-4, 0.1])
    # The XML alone carries it: reloaded, the model is stepped with the excess.
    assert stepping.needs_stepping(mujoco.MjModel.from_xml_string(spec.to_xml()))


# ---------------------------------------------------------------------------------------
# sensor_scale, sensor_delay: the measurement only


def test_sensor_scale_and_bias_in_either_order():
    theta = np.array([0.1, -0.2, 0.3])
    scale, bias = effects.parse_effect("sensor_scale:factor=1.05"), effects.parse_effect("sensor_bias:offset=0.01")
    for order in ([scale, bias], [bias, scale]):
        np.testing.assert_array_equal(effects.measure(theta, order), 1.05 * theta + 0.01)


@pytest.mark.parametrize("delay,rate", [(0.003, 1000.0), (0.0025, 1000.0), (0.0, 500.0)])
def test_sensor_delay_on_a_ramp(delay, rate):
    """θ = a + b t is linear between any samples: θ(t − delay) exactly, θ(0) before t = delay."""
    t = np.arange(50) / rate
    theta = 0.2 - 3.0 * t
    e = effects.make_effect("sensor_delay", delay=delay)
    want = np.where(t < delay, theta[0], 0.2 - 3.0 * (t - delay))
    np.testing.assert_allclose(e.measure(theta, t), want, rtol=0, atol=1e-15)
    np.testing.assert_allclose(Sensor(rate=rate).read(theta, [e]), want, rtol=0, atol=1e-15)


def test_sensor_delay_of_whole_samples_is_a_shift():
    rng = np.random.default_rng(3)
    theta, t = rng.normal(size=(2, 40)), np.arange(40) * 1e-3
    out = effects.measure(theta, [effects.make_effect("sensor_delay", delay=0.004)], t)
    # exact up to the rounding of t − delay against the sample times
    np.testing.assert_allclose(out[:, 4:], theta[:, :-4], rtol=0, atol=1e-13)
    np.testing.assert_array_equal(out[:, :4], np.repeat(theta[:, :1], 4, axis=1))
    with pytest.raises(ValueError, match="sample times"):
        effects.measure(theta, [effects.make_effect("sensor_delay", delay=0.004)])


@pytest.mark.parametrize("specs", [
    [], ["sensor_scale:factor=1.05"], ["sensor_bias:offset=0.01", "sensor_scale:factor=0.97"],
    ["sensor_delay:delay=0.004", "sensor_scale:factor=1.1", "sensor_bias:offset=-0.02", "payload:mass=0.01,x=0,y=0"],
])
def test_sensor_affine_is_the_chain(specs):
    """measure(θ) = a θ(t − delay) + b with (a, b, delay) = sensor_affine, whole samples of
    delay apart, for any order of the sensor effects; mechanism effects are not in it."""
    fx = [effects.parse_effect(x) for x in specs]
    a, b, delay = effects.sensor_affine(fx)
    rng = np.random.default_rng(5)
    t, theta = np.arange(40) * 1e-3, rng.normal(size=40)
    shift = round(delay / 1e-3)
    np.testing.assert_allclose(effects.measure(theta, fx, t)[shift:], a * theta[: 40 - shift] + b, rtol=0, atol=1e-13)


def test_simulated_measurement_is_delayed_and_scaled():
    fx = [effects.parse_effect("sensor_delay:delay=0.005"), effects.parse_effect("sensor_scale:factor=0.95")]
    plain = sim.make_measurement("analytic", -experiments.THETA_LIMIT, t_end=0.1)
    m = sim.make_measurement("analytic", -experiments.THETA_LIMIT, t_end=0.1, effects=fx)
    np.testing.assert_array_equal(m.t, plain.t)
    np.testing.assert_allclose(m.theta[5:], 0.95 * plain.theta[:-5], rtol=0, atol=1e-15)
    np.testing.assert_allclose(m.theta[:5], 0.95 * plain.theta[0], rtol=0, atol=1e-15)


# ---------------------------------------------------------------------------------------
# the CLI


ALL_SPECS = [CASES[("stribeck_friction", "shaft_slide")], CASES[("joint_stiffness", "motor_pivot")],
             "sensor_scale:factor=1.02", "sensor_delay:delay=0.002"]


@pytest.mark.parametrize("model", ["mujoco", "analytic"])
def test_simulate_accepts_them(cli, tmp_path, model):
    from platform_sim import data

    out = tmp_path / "m.csv"
    code, _, err = cli("simulate", "--model", model, "--theta0-deg", "-13", "--force", "0.2",
                       *sum((["--effect", s] for s in ALL_SPECS), []), "--out", out)
    assert code == 0, err
    notes = data.read_csv(out).metadata["notes"]
    listed = notes.split("effects: ", 1)[1].split("; ")
    assert [effects.parse_effect(s) for s in listed] == [effects.parse_effect(s) for s in ALL_SPECS]


def test_render_accepts_them(cli, tmp_path):
    ok, reason = __import__("platform_sim.render", fromlist=["available"]).available()
    if not ok:
        pytest.skip(f"no offscreen OpenGL here: {reason}")
    out = tmp_path / "p.png"
    code, _, err = cli("render", "--theta-deg", "5", *sum((["--effect", s] for s in ALL_SPECS), []),
                       "--width", "160", "--height", "120", "--out", out)
    assert code == 0 and out.stat().st_size > 0, err


@pytest.mark.parametrize("spec,message", [
    ("stribeck_friction@column_pivot:static=1e-4,kinetic=2e-4,speed=0.1",
     "need kinetic <= static, got kinetic = 0.0002 > static = 0.0001"),
    ("stribeck_friction@column_pivot:static=3e-4,kinetic=2e-4,speed=0",
     "speed = 0 rad/s is not physical (need > 0 and <= 10)"),
    ("stribeck_friction@shaft_slide:static=0.01,kinetic=0.01,speed=1",
     "speed = 1 m/s is not physical (need > 0 and <= 0.3)"),
    ("stribeck_friction:static=3e-4,kinetic=2e-4,speed=0.1", "effect stribeck_friction needs a joint"),
    ("joint_stiffness@motor_pivot:stiffness=-0.01,rest=1.2",
     "stiffness = -0.01 N m/rad is not physical (need >= 0 and <= 1)"),
    ("joint_stiffness@shaft_slide:stiffness=10", "missing parameter(s) rest"),
    ("joint_stiffness@shaft_slide:stiffness=10,rest=-0.05", "rest = -0.05 m is not physical (need >= 0 and <= 0.2)"),
    ("sensor_scale:factor=-1", "factor = -1 is not physical (need >= 0.5 and <= 1.5)"),
    ("sensor_scale@column_pivot:factor=1.1", "effect sensor_scale takes no joint, got @column_pivot"),
    ("sensor_delay:delay=-0.001", "delay = -0.001 s is not physical (need >= 0 and <= 0.1)"),
    ("sensor_delay:delay=inf", "delay must be finite, got inf"),
])
def test_bad_values_get_one_line(cli, tmp_path, spec, message):
    with pytest.raises(InputError) as info:
        effects.parse_effect(spec)
    assert message in str(info.value) and "\n" not in str(info.value)
    code, out, err = cli("simulate", "--theta0-deg", "-13", "--effect", spec, "--out", tmp_path / "x.csv")
    assert code == 2 and message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "x.csv").exists()
