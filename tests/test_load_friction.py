"""``load_friction`` (docs/conventions.md §7c) and the pin forces it rests on
(:mod:`platform_sim.reactions`), in both models, and the known loads of a run
(``# payload:`` metadata, §6).

Oracles: the linear momentum of the whole mechanism at rest (the two ground pins carry
its weight, whatever the split), the massless motor side of the one-body model (a
two-force member: the pin force lies along D→B), MuJoCo's own constraint forces at random
moving states (``efc_force`` of the loop closure, ``cfrc_int``), and the friction law
itself on the analytic solution (level = arm · |F_J| at the θ̈ it gives). The
cross-validation of the effect in both models is ``tests/test_effects.py``'s registry-wide
check (``platform-sim effects --check``).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from platform_sim import analytic, data, experiments, kinematics, mjcf, reactions, simulation
from platform_sim import effects as fx
from platform_sim.diagnose.rollouts import start_state
from platform_sim.errors import InputError
from platform_sim.params import PAPER
from platform_sim.synthesis import make_measurement

LOAD = analytic.Payload(0.05, 0.01, 0.01)


def _viscous(theta, dtheta):
    kin = kinematics.evaluate(theta, PAPER)
    return kin, reactions.couples(analytic.Model(), dtheta, kin, 1.0)


@pytest.mark.parametrize("payloads", [(), (LOAD,)], ids=["bare", "50 g"])
@pytest.mark.parametrize("theta_deg", [-13.0, 0.0, 13.0])
def test_the_ground_pins_carry_the_weight_at_rest(payloads, theta_deg):
    """At rest (θ̇ = θ̈ = 0) the column and motor pivots together carry the weight of
    every body, whatever the couples; the shaft pin's force is internal."""
    theta = math.radians(theta_deg)
    kin = kinematics.evaluate(theta, PAPER)
    mass = PAPER.m_p + PAPER.m_m + PAPER.m_sh + sum(p.mass for p in payloads)
    for couples in (reactions.Couples(), reactions.Couples(1e-3, -2e-3, 5e-4)):
        f = reactions.pin_forces(PAPER, payloads, 0.0, theta, 0.0, 0.0, kin, couples)
        total = f["column_pivot"] + f["motor_pivot"]
        assert total == pytest.approx([0.0, mass * PAPER.g], abs=1e-12)


def test_a_massless_motor_side_is_a_two_force_member():
    """One-body model, no couples at D and B: the motor side transmits R_B along D→B, and
    R_D = R_B."""
    p = PAPER.one_body()
    theta, dtheta, ddtheta = 0.1, 2.0, -30.0
    kin = kinematics.evaluate(theta, p)
    f = reactions.pin_forces(p, (), 0.0, theta, dtheta, ddtheta, kin, reactions.Couples(A=3e-4))
    pts = kinematics.points(theta, p)
    db = pts["B"] - pts["D"]
    rb = f["shaft_pin"]
    assert abs(db[0] * rb[1] - db[1] * rb[0]) <= 1e-12 * np.linalg.norm(db) * np.linalg.norm(f["shaft_pin"])
    assert f["motor_pivot"] == pytest.approx(f["shaft_pin"], abs=1e-14)


def test_newton_euler_agrees_with_mujocos_constraint_forces():
    """At random moving states, with a payload and a motor force: each pin's |F_J| from
    the analytic Newton–Euler (at MuJoCo's own θ̈) is MuJoCo's, within 2e-4 relative
    (measured ≤ 3e-5: the loop closure is a soft constraint)."""
    effs = [fx.make_effect("payload", None, mass=LOAD.mass, x=LOAD.x, y=LOAD.y)]
    model = mjcf.build_model(PAPER, effects=effs)
    d = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    for _ in range(5):
        theta, dtheta, force = rng.uniform(-0.2, 0.2), rng.uniform(-3, 3), rng.uniform(-0.3, 0.3)
        mujoco.mj_setState(model, d, start_state(model, theta, dtheta, PAPER), simulation.FULL)
        d.ctrl[0] = force
        mujoco.mj_forward(model, d)
        mujoco.mj_rnePostConstraint(model, d)
        kin, couples = _viscous(theta, dtheta)
        f = reactions.pin_forces(PAPER, (LOAD,), 0.0, theta, dtheta, float(d.joint("column_pivot").qacc[0]), kin,
                                 couples)
        for where in reactions.PINS:
            assert reactions.mujoco_pin_force(model, d, where) == pytest.approx(np.linalg.norm(f[where]), rel=2e-4)



def test_the_shaft_pins_rows_read_directly_are_the_searched_ones():
    """reactions.PinForce reads the loop closure's constraint force at efc rows 0-2 (the
    first equality, a connect) rather than searching efc for its rows each step: the same
    number as the search, at moving states with a load friction's level set."""
    effs = [fx.make_effect("load_friction", "shaft_pin", arm=2e-3)]
    model = mjcf.build_model(PAPER, effects=effs)
    d = mujoco.MjData(model)
    direct, searched = reactions.PinForce(model, "shaft_pin"), reactions.PinForce(model, "shaft_pin")
    searched._first = False
    assert direct._first
    rng = np.random.default_rng(2)
    for _ in range(5):
        mujoco.mj_setState(model, d, start_state(model, rng.uniform(-0.2, 0.2), rng.uniform(-3, 3), PAPER),
                           simulation.FULL)
        d.ctrl[0] = rng.uniform(-0.3, 0.3)
        mujoco.mj_forward(model, d)
        assert direct(d) == searched(d) > 0

def test_the_paper_load_raises_the_column_pivots_force_by_half():
    """§7c: at rest the column pivot carries about 0.9 N, 1.4 N with the 50 g load."""
    kin = kinematics.evaluate(0.0, PAPER)
    bare, loaded = (np.linalg.norm(reactions.pin_forces(PAPER, pl, 0.0, 0.0, 0.0, 0.0, kin)["column_pivot"])
                    for pl in ((), (analytic.Payload(0.05, 0.0, 0.01),)))
    assert bare == pytest.approx(0.9, abs=0.05) and loaded == pytest.approx(1.4, abs=0.05)


@pytest.mark.parametrize("wheres", [("column_pivot",), ("motor_pivot",), ("shaft_pin",), reactions.PINS],
                         ids=["column_pivot", "motor_pivot", "shaft_pin", "all three"])
@pytest.mark.parametrize("arm", [4e-4, 5e-3])
def test_sliding_level_is_arm_times_the_pin_force_it_makes(wheres, arm):
    """While sliding, the solved θ̈ and levels satisfy both laws, to round-off:
    M θ̈ = Q − Σ level |J| sgn θ̇ and each level = arm |F_J(θ̈, every level's couple)| (one
    effect: a quadratic; several: solved in turn until they settle)."""
    model = analytic.Model(payloads=(LOAD,))
    for where in wheres:
        model = fx.make_effect("load_friction", where, arm=arm).modify_analytic(model)
    theta, dtheta, mode = -0.15, -2.5, -1
    kin = kinematics.evaluate(theta, PAPER)
    T = analytic.terms(theta, model)
    Q = float(T.Q_per_F) * 0.2 - 0.5 * float(T.dM) * dtheta**2 - float(T.dU) - float(T.c_eff) * dtheta
    x, levels = reactions.sliding(model, theta, dtheta, kin, float(T.M), Q, 0.0, mode)
    jac = reactions._jacobians(kin)
    assert float(T.M) * x == pytest.approx(Q - mode * sum(lv * abs(jac[w]) for w, lv in zip(wheres, levels)),
                                           rel=1e-12)
    couples = reactions.couples(model, dtheta, kin, mode)
    for where, lv in zip(wheres, levels):
        couples = reactions._add(couples, where, -math.copysign(lv, mode * jac[where]))
    f = reactions.pin_forces(PAPER, (LOAD,), 0.0, theta, dtheta, x, kin, couples)
    for where, lv in zip(wheres, levels):
        assert lv == pytest.approx(arm * np.linalg.norm(f[where]), rel=1e-12), where


def test_a_large_arm_holds_the_platform_in_both_models():
    """At the column pivot, arm = 5e-3 m makes 4.5e-3 N m at rest, more than gravity's
    2.6e-3 N m at −13°: the fall does not start, in either model (MuJoCo creeps ≤ 1e-4°)."""
    exp = experiments.Experiment("held", math.radians(-13.0), t_end=0.1)
    e = fx.make_effect("load_friction", "column_pivot", arm=5e-3)
    mj = experiments.run_mujoco(exp, effects=[e])
    an = experiments.run_analytic(exp, mj.t, effects=[e])
    assert np.max(np.abs(np.degrees(an.theta) + 13.0)) == 0.0
    assert np.max(np.abs(np.degrees(mj.theta) + 13.0)) <= 1e-4


def test_the_50g_load_moves_a_load_friction_fall_not_a_coulomb_one():
    """What tells the two apart (§7c): the 50 g load changes a fall with load_friction at
    the column pivot by more than it changes one with coulomb_friction of the same level
    at rest, in the analytic model."""
    kin = kinematics.evaluate(math.radians(-13.0), PAPER)
    arm = 6e-4
    level = arm * np.linalg.norm(reactions.pin_forces(PAPER, (), 0.0, math.radians(-13.0), 0.0, 0.0, kin)["column_pivot"])
    shift = {}
    for e in (fx.make_effect("load_friction", "column_pivot", arm=arm),
              fx.make_effect("coulomb_friction", "column_pivot", level=level)):
        end = []
        for exp in (experiments.standard("fall"), experiments.standard("fall_load_50g")):
            t = np.linspace(0.0, 0.15, 151)
            end.append(experiments.run_analytic(exp, t, effects=[e]).theta[-1]
                       - experiments.run_analytic(exp, t).theta[-1])
        shift[e.name] = math.degrees(end[1] - end[0])
    # The load friction's braking grows with the load: the loaded fall is held back more.
    assert shift["load_friction"] < shift["coulomb_friction"] - 1.0, shift  # measured: -2.19 vs -0.23 deg


# ---------------------------------------------------------------------------------------
# known loads: the # payload: metadata


def test_payload_metadata_round_trips_and_applies(tmp_path):
    """simulate's known load is written, read back to the same effects, and parsed."""
    loads = [fx.make_effect("payload", None, mass=0.05, x=0.0, y=0.01),
             fx.make_effect("payload", None, mass=0.002, x=-0.03, y=0.0)]
    m = make_measurement("analytic", math.radians(-13.0), t_end=0.05, payloads=loads, name="loaded")
    assert m.metadata["payload"] == "mass=0.05,x=0.0,y=0.01; mass=0.002,x=-0.03,y=0.0"
    back = data.read_csv(data.write_csv(tmp_path / "a.csv", m))
    assert [dict(e.values) for e in back.payloads] == [dict(e.values) for e in loads]
    plain = make_measurement("analytic", math.radians(-13.0), t_end=0.05, effects=loads, name="hidden")
    assert "payload" not in plain.metadata and np.array_equal(plain.theta, m.theta)


@pytest.mark.parametrize("text, message", [
    ("", "empty"), ("mass=0.05,x=0,y=0;", "load 2 is empty"), ("mass=0.05,x=0", "missing parameter(s) y"),
    ("mass=2,x=0,y=0", "mass = 2 kg is not physical"), ("mass=0.05,x=0,y=0,z=1", "unknown parameter"),
])
def test_a_bad_payload_is_one_line_naming_file_and_line(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text("# name: run\n# payload: " + text + "\nt,theta\n" + "".join(f"{i / 1000},0.1\n" for i in range(12)))
    with pytest.raises(InputError) as err:
        data.read_csv(path)
    assert str(err.value).startswith(f"{path}:2: metadata 'payload'") and message in str(err.value)
    assert "\n" not in str(err.value)
