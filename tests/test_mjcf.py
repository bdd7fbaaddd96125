"""The MJCF against the single source of truth (Params), and its hygiene."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from platform_sim import PAPER, kinematics, mjcf, simulation

RAW_MODELS = {"mechanism": mjcf.MECHANISM_XML, "scene": mjcf.SCENE_XML}


@pytest.fixture(scope="module", params=["raw_xml", "from_params"])
def compiled(request):
    """The file as written (proves it matches Params) and the model rebuilt from Params."""
    if request.param == "raw_xml":
        return mujoco.MjModel.from_xml_path(str(mjcf.MECHANISM_XML))
    return mjcf.build_model(PAPER)


@pytest.mark.parametrize(
    "body, mass, inertia",
    [("platform", "m_p", "J_p22"), ("motor_body", "m_m", "J_m22"), ("shaft", "m_sh", "J_sh22")],
)
def test_mass_properties_match_params(compiled, body, mass, inertia):
    b = compiled.body(body)
    assert b.mass[0] == pytest.approx(getattr(PAPER, mass), rel=1e-12)
    # Only the inertia about the hinge axis (y) acts in the plane.
    assert b.inertia[1] == pytest.approx(getattr(PAPER, inertia), rel=1e-12)


@pytest.mark.parametrize(
    "element, coef",
    [("column_pivot", "c3"), ("motor_pivot", "c1"), ("shaft_slide", "c4"), ("tendon:shaft_pin", "c2")],
)
def test_damping_matches_params(compiled, element, coef):
    if element.startswith("tendon:"):
        value = compiled.tendon_damping[compiled.tendon(element.split(":")[1]).id]
    else:
        value = compiled.dof_damping[compiled.joint(element).dofadr[0]]
    assert value == pytest.approx(getattr(PAPER, coef), rel=1e-12)


def test_joint_positions_and_centres_of_mass_match_params(compiled):
    d = mujoco.MjData(compiled)
    mujoco.mj_forward(compiled, d)
    p = PAPER
    pts = kinematics.points(0.0, p)
    # paper (x, y) is MuJoCo (x, z)
    xz = lambda v: np.array([v[0], v[2]])  # noqa: E731
    np.testing.assert_allclose(xz(d.joint("column_pivot").xanchor), pts["A"], atol=1e-15)
    np.testing.assert_allclose(xz(d.joint("motor_pivot").xanchor), pts["D"], atol=1e-15)
    np.testing.assert_allclose(xz(d.site("platform_pin").xpos), pts["B"], atol=1e-15)
    np.testing.assert_allclose(xz(d.body("motor_body").xipos), pts["C"], atol=1e-15)
    np.testing.assert_allclose(xz(d.body("shaft").xipos), pts["shaft_com"], atol=1e-15)
    np.testing.assert_allclose(xz(d.site("shaft_tip").xpos), pts["B"], atol=1e-15)
    np.testing.assert_allclose(compiled.opt.gravity, [0, 0, -p.g], atol=0)


def test_every_parameter_has_a_unit_and_a_source():
    units, sources = PAPER.units(), PAPER.sources()
    assert set(units) == set(sources) == {f.name for f in dataclasses.fields(PAPER)}
    assert all(units.values()) and all("Table 1" in s or "conventions" in s.lower() for s in sources.values())


def test_level_configuration_is_qpos0(compiled):
    k = kinematics.evaluate(0.0, PAPER)
    d = mujoco.MjData(compiled)
    assert d.joint("column_pivot").qpos[0] == 0.0
    assert d.joint("motor_pivot").qpos[0] == pytest.approx(float(k.alpha), abs=1e-15)
    assert d.joint("shaft_slide").qpos[0] == pytest.approx(float(k.S), abs=1e-15)


def test_other_parameters_flow_into_the_model():
    p = PAPER.replace(a=0.06, e=0.08, m_sh=0.025, c4=2e-5)
    m = mjcf.build_model(p)
    d = simulation.assemble(m, math.radians(5.0), p)
    assert m.body("shaft").mass[0] == pytest.approx(0.025)
    assert m.dof_damping[m.joint("shaft_slide").dofadr[0]] == pytest.approx(2e-5)
    assert np.linalg.norm(d.sensor("loop_gap").data) < 1e-12


@pytest.mark.parametrize("which", list(RAW_MODELS))
def test_compiles_and_steps_without_warnings(which):
    seen = []
    old = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(seen.append)
    try:
        m = mujoco.MjModel.from_xml_path(str(RAW_MODELS[which]))
        d = simulation.assemble(m, math.radians(-13.0))
        mujoco.mj_step(m, d, 2000)
    finally:
        mujoco.set_mju_user_warning(old)
    assert seen == []
    assert [int(w.number) for w in d.warning] == [0] * len(d.warning)


def test_equality_is_stiff_but_legal(compiled):
    # The time constant must be at least twice the timestep (MuJoCo's refsafe rule).
    assert compiled.eq_solref[0, 0] >= 2 * compiled.opt.timestep
    assert compiled.eq_solimp[0, 0] >= 0.999
    assert compiled.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
