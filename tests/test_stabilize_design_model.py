"""``--model FILE.xml``: the controller designed on a given MJCF model."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from platform_sim import PAPER, effects, mjcf
from platform_sim.linearize import linearize
from platform_sim.errors import InputError
from platform_sim.stabilize import design_model

PAYLOAD = "payload:mass=0.015,x=0.012,y=0.005"


@pytest.mark.parametrize("theta_deg", [0.0, -10.0, 12.0])
def test_mujoco_linearization_matches_the_analytic_one(theta_deg):
    """The MuJoCo-numeric A, B, F* of models/platform.xml against platform_sim.linearize
    (the loop closure's softness leaves about 2e-5 relative)."""
    th = math.radians(theta_deg)
    num = design_model.linearize_model(design_model.load(mjcf.MECHANISM_XML).model, th)
    ref = linearize(th)
    np.testing.assert_allclose(num.A, ref.A, rtol=1e-4, atol=1e-12)
    np.testing.assert_allclose(num.B, ref.B, rtol=1e-4)
    assert num.F_star == pytest.approx(ref.F_star, abs=1e-6)  # |F*| ≤ 0.27 N over ±25°


@pytest.fixture
def payload_xml(tmp_path):
    spec = mjcf.load_spec(PAPER, effects=[effects.parse_effect(PAYLOAD)])
    path = tmp_path / "platform_updated.xml"
    path.write_text(spec.to_xml())
    return path


def test_design_on_the_updated_model_holds_the_changed_plant(cli, tmp_path, payload_xml):
    """On a still base, `hold` with F* from the payload model keeps the payload plant at
    θ_ref = −5° (within 3e-3° over 0.5 s: the XML's rounded numbers make its F* differ
    from the plant's by ~3e-4 relative); with F* of the nominal model the platform falls
    out of the mechanism's range, a failed check (exit 1) whose trajectory ends there."""
    common = ("stabilize", "--disturbance", "pitch_sine:amp_deg=0,freq_hz=1", "--controller", "hold",
              "--theta-ref-deg", "-5", "--sensor", "ideal", "--t-end", "0.5", "--effect", PAYLOAD)
    assert cli(*common, "--model", payload_xml, "--out", tmp_path / "updated")[0] == 0
    code, _, err = cli(*common, "--out", tmp_path / "nominal")
    assert code == 1 and err.startswith("check failed:") and "outside the mechanism's range" in err

    def theta(name):
        return np.genfromtxt(tmp_path / name / "trajectory.csv", delimiter=",", names=True)["theta"]

    assert np.degrees(np.abs(theta("updated") - math.radians(-5))).max() <= 3e-3
    fell = theta("nominal")
    assert np.degrees(np.abs(fell)).max() <= 25 < np.degrees(np.abs(fell)).max() + 1  # it ends at the range's edge
    assert not json.loads((tmp_path / "nominal" / "metrics.json").read_text())["pass"]
    m = json.loads((tmp_path / "updated" / "metrics.json").read_text())
    assert m["controller"]["design_model"] == str(payload_xml)


@pytest.mark.parametrize("content, message", [
    (None, "no such model file"),
    ("<mujoco><worldbody/></mujoco>", "not the platform mechanism"),
    ("<mujoco", "not a valid MJCF model"),
])
def test_bad_model_file(cli, tmp_path, content, message):
    path = tmp_path / "m.xml"
    if content is not None:
        path.write_text(content)
    code, _, err = cli("stabilize", "--disturbance", "gait", "--controller", "lqr", "--model", path, "--out", tmp_path / "o")
    assert code == 2 and message in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------------------------------
# every effect diagnose can write (issue 19, item 1)

PLACES = [(k.name, w) for k in effects.REGISTRY.values() for w in k.places()]
"""Every kind at every place it can sit, at the registry's own realistic magnitude (its
cross-validation case)."""
H = 0.02
"""Horizon of the flow's finite differences [s]: long enough that a 1 % error in the
damping term moves the flow by 6e-4, six times the tolerance (the stiffness, the
input and the lag by ~1e-2)."""


def _written(tmp_path, found, discovery=None):
    """platform_updated.xml as diagnose writes it (updated_model.model_xml), for a
    diagnosis that found ``found``: the writer reads only these fields of a Diagnosis."""
    from types import SimpleNamespace

    from platform_sim.diagnose import updated_model

    d = SimpleNamespace(effects=list(found), base_params=PAPER, discovery=discovery)
    path = tmp_path / "platform_updated.xml"
    path.write_text(updated_model.model_xml(d))
    return path


def _flow(model, ss, theta_ref):
    """Central differences of MuJoCo's own flow over H from the equilibrium, per unit
    perturbation of each state and of the command: shape (n, n + 1), the columns
    expm(A H) e_j and ∫₀ᴴ expm(A s) B ds of the linear model."""
    import mujoco
    from mujoco import rollout

    n = ss.A.shape[0]
    data = mujoco.MjData(model)
    nstep = round(H / model.opt.timestep)
    adr = int(model.actuator_actadr[model.actuator("motor").id]) if model.na else None
    steps = (1e-5, 1e-4, 1e-3)  # θ [rad], θ̇ [rad/s], a and F [N]

    def end(dx, dF):
        x = np.zeros(n)
        x[:len(dx)] = dx
        design_model.set_state(model, data, theta_ref + x[0], x[1], ss.F_star + (x[2] if n == 3 else 0.0),
                               ss.F_star + dF)
        state = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
        mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        ctrl = np.tile(data.ctrl, (nstep, 1))
        rollout.rollout(model, data, state[None], ctrl[None])
        out = [float(data.joint("column_pivot").qpos[0]) - theta_ref, float(data.joint("column_pivot").qvel[0])]
        return np.array(out + ([float(data.act[adr]) - ss.F_star] if n == 3 else []))

    cols = []
    for j in range(n + 1):
        e = np.zeros(n + 1)
        e[j] = steps[min(j, 2)] if j < n else steps[2]
        plus, minus = end(e[:n], e[n]), end(-e[:n], -e[n])
        cols.append((plus - minus) / (2 * e[j]))
    return np.column_stack(cols)


def _linear_flow(ss):
    from platform_sim.stabilize import controllers

    Ad, Bd = controllers.discrete_plant(ss, 1.0 / H)
    return np.column_stack([Ad, Bd])


def _check_design(path, theta_ref=0.0):
    """design_model on the file, and its (A, B) against the finite differences of the
    flow of the file's model less what the design says it left out (1e-4 of each
    column's largest entry: the loop closure's softness leaves ~2e-5)."""
    dm = design_model.load(path, theta_ref)
    ss = design_model.linearize_model(dm.model, theta_ref)
    fd, lin = _flow(dm.model, ss, theta_ref), _linear_flow(ss)
    for j in range(fd.shape[1]):
        np.testing.assert_allclose(lin[:, j], fd[:, j], rtol=0, atol=1e-4 * np.abs(fd[:, j]).max())
    return dm, ss


@pytest.mark.parametrize("name, where", PLACES, ids=[f"{n}@{w}" if w else n for n, w in PLACES])
def test_every_effect_diagnose_writes_designs_on_stabilize_model(tmp_path, name, where):
    """For every kind at every place, the platform_updated.xml diagnose's writer makes of
    it loads into the design: smooth effects and an actuator lag (a third state) enter
    the linearization, which matches the finite differences of MuJoCo's flow of that
    model; dry friction and an end stop out of reach are left out and said (the dry
    friction with its sliding level, the model then free of it); a measurement effect
    is said not to be part of the plant."""
    import mujoco

    kind = effects.REGISTRY[name]
    effect = effects.make_effect(name, where, **kind.crossval.values[where])
    dm, ss = _check_design(_written(tmp_path, [effect]))
    assert dm.effects == (str(effect),)
    assert ss.A.shape == ((3, 3) if name == "actuator_lag" else (2, 2))
    left = {lo.why: lo for lo in dm.left_out}
    if design_model.is_dry_friction(kind):
        lo = left[design_model.DRY]
        sliding = effect.values.get("level", effect.values.get("kinetic"))  # None: a load-dependent level
        assert lo.what == str(effect) and lo.where == where
        assert lo.level is None if sliding is None else lo.level == pytest.approx(sliding, rel=1e-12)
        assert not dm.model.dof_frictionloss.any() and not dm.model.tendon_frictionloss.any()
        assert dm.model.nnumeric == 0
    elif name == "end_stop":
        assert left[design_model.STOP].what == str(effect)
        assert not dm.model.jnt_limited[mujoco.mj_name2id(dm.model, mujoco.mjtObj.mjOBJ_JOINT, "column_pivot")]
    elif kind.is_sensor:
        assert left[design_model.SENSOR].what == str(effect)
    else:
        assert dm.left_out == ()


def test_a_discovered_term_designs_with_its_affine_part(tmp_path):
    """A discovered term θ-, θ̇- and constant-affine parts, carried by the file's actuator,
    enter the linearization (the flow's finite differences see them: A differs from the
    nominal by c1/M and c2/M); its tanh part, which the file does not carry, is said to
    be left out."""
    from types import SimpleNamespace

    from platform_sim.diagnose.discovery_library import BASE_TERMS

    const, stiff, damp, tanh = BASE_TERMS[:4]
    selected = [(const, 1e-4), (stiff, -2e-3), (damp, -1e-5), (tanh, 5e-5)]
    disc = SimpleNamespace(base_effects=[], selected=selected,
                           entries=[{"acts_on": t.acts_on, "expression": f"{c:g} {t.expression}"} for t, c in selected])
    dm, ss = _check_design(_written(tmp_path, [], disc))
    nominal = linearize(0.0)
    assert abs(ss.A[1, 0] - nominal.A[1, 0]) > 1e-3 * abs(nominal.A[1, 0])  # c1 = −2e-3 N m/rad against k ~ 9e-3
    (lo,) = dm.left_out
    assert lo.why == design_model.DISCOVERED and "tanh" in lo.what


def test_theta_ref_beyond_an_end_stop_is_refused(tmp_path):
    stop = effects.make_effect("end_stop", "column_pivot", lower=-0.1, upper=0.2)
    path = _written(tmp_path, [stop])
    with pytest.raises(InputError, match="not between the model's end stops"):
        design_model.load(path, math.radians(-10))


def test_dry_friction_is_recognized_by_its_kind():
    """The dry-friction kinds are those that declare the cross-validation's dry-friction
    class: Coulomb and Stribeck friction here (§7c's load_friction when it is registered)."""
    dry = {k.name for k in effects.REGISTRY.values() if design_model.is_dry_friction(k)}
    assert {"coulomb_friction", "stribeck_friction"} <= dry
    assert dry <= {"coulomb_friction", "stribeck_friction", "load_friction"}


def test_a_lag_in_the_model_is_a_state_of_the_design(tmp_path):
    """On a plant whose motor lags by 5 ms (the registry's case), the LQR designed on the
    platform_updated.xml that carries the lag, with its estimate of the lag's state,
    rejects the 1° 2 Hz pitch better than the nominal design, and keeps the margins of a
    default (GM ≥ 6 dB, PM ≥ 40°, an extra period of delay) on its design model."""
    from platform_sim.stabilize import bench

    lag = effects.make_effect("actuator_lag", None, tau=0.005)
    path = _written(tmp_path, [lag])
    common = dict(disturbances=("pitch_sine:amp_deg=1,freq_hz=2",), controller="lqr", t_end=2.0, effects=(str(lag),))
    on_file, nominal = bench.run(bench.Settings(**common, model=str(path))), bench.run(bench.Settings(**common))
    assert on_file.failure is None and nominal.failure is None
    assert len(on_file.controller.gains["K"]) == 5 and on_file.controller.lag is not None
    att = {k: r.metrics["steady"]["attenuation_rate"] for k, r in (("file", on_file), ("nominal", nominal))}
    assert att["file"] < 0.9 * att["nominal"]
    m = on_file.design.margins
    assert m.gain_margin_db >= 6 and m.phase_margin_deg >= 40 and m.extra_periods_tolerated >= 1
    assert bench.metrics_json(on_file)["controller"]["K_state"][2].startswith("the actuator lag's state")


def test_a_base_imu_with_the_model_feeds_forward_on_its_analytic_counterpart(tmp_path):
    """With --base-imu, the design on a file with a payload and dry friction gets the
    base-rate feedforward of the analytic model with the payload (the friction left out),
    and the friction's sign from the gyros; a file with a lag, which the analytic
    linearization does not take, is refused in one line."""
    from platform_sim import analytic
    from platform_sim.stabilize import bench, controllers

    found = [effects.parse_effect(PAYLOAD), effects.make_effect("coulomb_friction", "column_pivot", level=3e-4)]
    path = _written(tmp_path, found)
    s = bench.Settings(disturbances=("pitch_sine:amp_deg=1,freq_hz=2",), controller="lqr", t_end=0.1,
                       model=str(path), base_imu=True, effects=tuple(map(str, found)))
    r = bench.run(s)
    assert r.failure is None and r.design.friction["source"] == "base_imu"
    expected = controllers.feedforward_gains(0.0, effects.on_analytic(analytic.Model(), found[:1]))
    assert r.controller.feedforward == pytest.approx(expected, rel=1e-12)
    (tmp_path / "lag").mkdir()
    lag = _written(tmp_path / "lag", [effects.make_effect("actuator_lag", None, tau=0.005)])
    with pytest.raises(InputError, match="needs the analytic model of the file, and linearize does not support an "
                                         "actuator lag"):
        bench.run(dataclasses.replace(s, model=str(lag), effects=()))
