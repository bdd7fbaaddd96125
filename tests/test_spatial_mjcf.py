"""The spatial MJCF (models/platform3d.xml) against its parameters (docs/conventions.md §10)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from platform_sim.spatial import SPATIAL, kinematics as kin, mjcf, rotations as rot, simulation

DEG = math.pi / 180


@pytest.fixture(scope="module", params=["raw_xml", "from_params"])
def compiled(request):
    """The file as written (it must hold the parameters' values) and the model rebuilt."""
    if request.param == "raw_xml":
        return mujoco.MjModel.from_xml_path(str(mjcf.MECHANISM_XML))
    return mjcf.build_model(SPATIAL)


def test_the_file_as_written_equals_the_rebuilt_model():
    raw = mujoco.MjModel.from_xml_path(str(mjcf.MECHANISM_XML))
    built = mjcf.build_model(SPATIAL)
    for name in ("body_pos", "body_quat", "body_ipos", "body_inertia", "body_mass", "jnt_axis", "jnt_pos",
                 "qpos0", "dof_damping", "key_qpos", "eq_solref", "eq_solimp"):
        np.testing.assert_allclose(getattr(raw, name), getattr(built, name), rtol=0, atol=1e-15, err_msg=name)
    assert raw.opt.timestep == built.opt.timestep


def test_mass_properties_match_section_10(compiled):
    p = SPATIAL.planar
    plat = compiled.body("platform")
    assert plat.mass[0] == pytest.approx(p.m_p, rel=1e-12)
    np.testing.assert_allclose(sorted(plat.inertia), sorted([p.J_p22, p.J_p22, 2 * p.J_p22]), rtol=1e-12)
    for i in range(3):
        mb, sh = compiled.body(f"motor_body_{i}"), compiled.body(f"shaft_{i}")
        assert mb.mass[0] == pytest.approx(p.m_m, rel=1e-12)
        np.testing.assert_allclose(mb.inertia, [p.J_m22] * 3, rtol=1e-12)
        assert sh.mass[0] == pytest.approx(p.m_sh, rel=1e-12)
        np.testing.assert_allclose(sorted(sh.inertia), sorted([p.J_sh22, p.J_sh22, SPATIAL.J_sh_axial]), rtol=1e-12)


def test_damping_on_every_joint(compiled):
    p = SPATIAL.planar
    ball = compiled.joint("column_ball")
    np.testing.assert_allclose(compiled.dof_damping[ball.dofadr[0]:ball.dofadr[0] + 3], p.c3, rtol=1e-12)
    for i in range(3):
        for joint, coef in ((f"pan_{i}", p.c1), (f"tilt_{i}", p.c1), (f"slide_{i}", p.c4)):
            assert compiled.dof_damping[compiled.joint(joint).dofadr[0]] == pytest.approx(coef, rel=1e-12)
    assert compiled.nu == 3 and all(compiled.actuator(f"motor_{i}").trnid[0] == compiled.joint(f"slide_{i}").id
                                    for i in range(3))


@pytest.mark.parametrize("R", [np.eye(3), rot.from_euler(8 * DEG, -5 * DEG, 7 * DEG), rot.from_euler(0, 12 * DEG, -9 * DEG)])
def test_joints_and_centres_of_mass_where_the_kinematics_puts_them(R):
    model = mjcf.build_model(SPATIAL)
    data = simulation.assemble(model, R)
    pts = kin.points(R)
    geo = kin.legs(SPATIAL)
    np.testing.assert_allclose(data.joint("column_ball").xanchor, geo.A, atol=1e-15)
    np.testing.assert_allclose(data.body("platform").xipos, geo.A, atol=1e-15)
    for i in range(3):
        np.testing.assert_allclose(data.joint(f"pan_{i}").xanchor, geo.D[i], atol=1e-15)
        np.testing.assert_allclose(data.joint(f"pan_{i}").xaxis, [0, 0, 1], atol=1e-15)
        np.testing.assert_allclose(data.joint(f"tilt_{i}").xaxis, np.cross(pts["o_turned"][i], rot.Z), atol=1e-15)
        np.testing.assert_allclose(data.joint(f"slide_{i}").xaxis, pts["u"][i], atol=1e-15)
        np.testing.assert_allclose(data.body(f"motor_body_{i}").xipos, pts["C"][i], atol=1e-15)
        np.testing.assert_allclose(data.body(f"shaft_{i}").xipos, pts["shaft_com"][i], atol=1e-15)
        np.testing.assert_allclose(data.site(f"platform_pin_{i}").xpos, pts["B"][i], atol=1e-15)
        assert np.linalg.norm(data.sensor(f"loop_gap_{i}").data) <= 1e-15
        # The shaft's principal axis about which it has m r²/2 is u_i.
        xmat = data.xmat[model.body(f"shaft_{i}").id].reshape(3, 3)
        np.testing.assert_allclose(xmat[:, 2], pts["u"][i], atol=1e-15)


def test_home_is_qpos0_with_the_loops_closed(compiled):
    data = mujoco.MjData(compiled)
    mujoco.mj_forward(compiled, data)
    np.testing.assert_allclose(data.joint("column_ball").qpos, [1, 0, 0, 0], atol=0)
    for i in range(3):
        assert np.linalg.norm(data.sensor(f"loop_gap_{i}").data) <= 1e-15


@pytest.mark.parametrize("key, euler_deg", [("home", (0, 0, 0)), ("roll10", (10, 0, 0)), ("pitch10", (0, 10, 0)),
                                            ("tilt7_7", (7, 7, 0)), ("yaw10", (0, 0, 10))])
def test_keyframes_are_the_standard_starts_closed(compiled, key, euler_deg):
    data = mujoco.MjData(compiled)
    mujoco.mj_resetDataKeyframe(compiled, data, compiled.key(key).id)
    mujoco.mj_forward(compiled, data)
    np.testing.assert_allclose(np.degrees(rot.to_euler(rot.quat_to_matrix(data.joint("column_ball").qpos))),
                               euler_deg, atol=1e-12)
    assert max(np.linalg.norm(data.sensor(f"loop_gap_{i}").data) for i in range(3)) <= 1e-9
    np.testing.assert_allclose(data.qvel, 0.0, atol=0)


def test_keyframes_close_for_other_parameters():
    other = SPATIAL.replace(beta=40 * DEG, b=0.03, e=0.09)
    model = mjcf.build_model(other)
    data = mujoco.MjData(model)
    for k in range(model.nkey):
        mujoco.mj_resetDataKeyframe(model, data, k)
        mujoco.mj_forward(model, data)
        assert max(np.linalg.norm(data.sensor(f"loop_gap_{i}").data) for i in range(3)) <= 1e-9


def test_base_inertial_leaves_mujoco_unchanged():
    """Pinocchio needs an inertial on the static base; at O it leaves MuJoCo's potential
    energy as it is, and its dynamics to round-off (a fixed body enters no equation; the
    compiler's constraint weights move in the 11th digit)."""
    spec = mjcf.load_spec(SPATIAL)
    with_base = spec.compile()
    spec.body("base").mass = 0.0
    spec.body("base").inertia = [0, 0, 0]
    without = spec.compile()
    out = []
    for m in (with_base, without):
        d = simulation.assemble(m, rot.from_euler(0.1, 0.05, 0.02))
        d.ctrl[:] = 0.1
        mujoco.mj_forward(m, d)
        out.append((d.energy.copy(), d.qacc.copy()))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_allclose(out[0][1], out[1][1], rtol=0, atol=1e-10 * np.max(np.abs(out[0][1])))


def test_timestep_sets_the_connects_solref():
    model = mjcf.build_model(SPATIAL, timestep=1e-4)
    assert model.opt.timestep == 1e-4
    np.testing.assert_allclose(model.eq_solref[:, 0], mjcf.SOLREF_STEPS * 1e-4)


def test_build_model_scales_the_loops_regularization():
    """The loops' regularization R (and so the leak of 1 − d = 1e-4 past MuJoCo's
    impedance cap) is LOOP_REGULARIZATION times that of the plain compile, everything
    else of the constraint rows unchanged."""
    out = []
    for model in (mjcf.load_spec(SPATIAL).compile(), mjcf.build_model(SPATIAL)):
        d = simulation.assemble(model, rot.from_euler(0.1, 0.05, 0.02))
        out.append((d.efc_R.copy(), d.efc_KBIP.copy(), d.nefc))
    assert out[0][2] == out[1][2] == 9
    np.testing.assert_allclose(out[1][0], mjcf.LOOP_REGULARIZATION * out[0][0], rtol=1e-12)
    np.testing.assert_array_equal(out[1][1], out[0][1])
