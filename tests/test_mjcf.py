"""The MJCF against the single source of truth (Params), and its hygiene."""

from __future__ import annotations

import dataclasses
import math
import re

import mujoco
import numpy as np
import pytest

from platform_sim import PAPER, kinematics, mjcf, simulation
from platform_sim.experiments import THETA_LIMIT, standard_experiments
from platform_sim.params import DEG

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


KEYFRAMES = {"start_-13deg": -THETA_LIMIT, "start_+13deg": THETA_LIMIT}
"""The keyframes of models/platform.xml and the start angle each holds [rad]."""


def test_keyframes_are_the_standard_starts():
    assert set(KEYFRAMES.values()) == {exp.theta0 for exp in standard_experiments()}


@pytest.mark.parametrize("key", list(KEYFRAMES))
def test_keyframe_starts_at_rest_with_the_loop_closed(compiled, key):
    d = mujoco.MjData(compiled)
    mujoco.mj_resetDataKeyframe(compiled, d, compiled.keyframe(key).id)
    mujoco.mj_forward(compiled, d)
    assert d.joint("column_pivot").qpos[0] == pytest.approx(KEYFRAMES[key], abs=1e-15)
    assert np.linalg.norm(d.sensor("loop_gap").data) < 1e-9
    assert not np.any(d.qvel) and d.time == 0.0


@pytest.mark.parametrize("key", list(KEYFRAMES))
def test_keyframes_follow_other_parameters(key):
    """load_spec recomputes α and S: with another geometry the loop still closes."""
    p = PAPER.replace(a=0.06, b=0.04, e=0.08)
    m = mjcf.build_model(p, scene=True)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.keyframe(key).id)
    mujoco.mj_forward(m, d)
    k = kinematics.evaluate(KEYFRAMES[key], p)
    assert d.joint("motor_pivot").qpos[0] == pytest.approx(float(k.alpha), abs=1e-15)
    assert np.linalg.norm(d.sensor("loop_gap").data) < 1e-9


def _mantissa(x: float) -> float:
    return x / 10 ** math.floor(math.log10(x))


@pytest.mark.parametrize("which", list(RAW_MODELS))
def test_comments_do_not_repeat_the_parameters(which):
    """Numbers Params owns stay out of the XML comments (where they would go stale),
    in any unit: each comment number is compared by its digits with every field, also
    per degree (c1..c3)."""
    comments = " ".join(re.findall(r"<!--(.*?)-->", RAW_MODELS[which].read_text(encoding="utf-8"), flags=re.S))
    numbers = {float(n) for n in re.findall(r"\d+(?:\.\d+)?(?:e[-+]?\d+)?", comments)} - {0.0}
    owned = {f.name: getattr(PAPER, f.name) for f in dataclasses.fields(PAPER)}
    repeated = [
        (n, name) for n in numbers for name, v in owned.items() for x in (v, v * DEG)
        if x > 0 and math.isclose(_mantissa(n), _mantissa(x), rel_tol=1e-4)
    ]
    assert not repeated


MODELS_README = mjcf.MODELS_DIR / "README.md"
NAMED_OBJECTS = {"body": "nbody", "joint": "njnt", "geom": "ngeom", "site": "nsite", "tendon": "ntendon",
                 "equality": "neq", "actuator": "nu", "sensor": "nsensor", "key": "nkey",
                 "camera": "ncam", "light": "nlight", "material": "nmat"}
"""The kinds of named MJCF elements and the MjModel field that counts each."""


def test_models_readme_names_every_element():
    named = set(re.findall(r"`([^`\s]+)`", MODELS_README.read_text(encoding="utf-8")))
    m = mjcf.build_model(scene=True)
    elements = {
        mujoco.mj_id2name(m, getattr(mujoco.mjtObj, f"mjOBJ_{kind.upper()}"), i)
        for kind, count in NAMED_OBJECTS.items() for i in range(getattr(m, count))
    } - {"world"}
    assert len(elements) >= 30  # the enumeration itself works
    assert sorted(elements - named) == []


def test_models_readme_sources_every_parameter():
    """The "Where each number comes from" table names every field of Params."""
    text = MODELS_README.read_text(encoding="utf-8")
    section = text.split("## Where each number comes from", 1)[1].split("Derived numbers", 1)[0]
    rows = [row.split("|") for row in section.splitlines() if row.startswith("|")][2:]  # no header
    values = " ".join(cells[2] for cells in rows)
    tokens = set(re.findall(r"[A-Za-z_]\w*", values))
    assert sorted({f.name for f in dataclasses.fields(PAPER)} - tokens) == []


def _arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    out = {}
    for name in dir(model):
        if not name.startswith("_"):
            value = getattr(model, name, None)
            if isinstance(value, np.ndarray):
                out[name] = value
    return out


@pytest.mark.parametrize("scene", [False, True])
def test_load_spec_copies_of_the_read_file_are_the_file_read_afresh(scene):
    """load_spec reads the MJCF once per (scene, params, timestep) and hands out copies:
    a spec edited by effects leaves the next one untouched, and every compiled array is
    that of the file read afresh."""
    from platform_sim import effects as fx

    p = dataclasses.replace(PAPER, m_p=0.1)
    effects = [fx.make_effect("coulomb_friction", "column_pivot", level=3e-4), fx.make_effect("payload", mass=0.03, x=0.01, y=0.0)]
    with_effects = mjcf.load_spec(p, scene=scene, effects=effects, timestep=1e-3).compile()
    cached = mjcf.load_spec(p, scene=scene, timestep=1e-3).compile()
    fresh_spec = mujoco.MjSpec.from_file(str(mjcf.SCENE_XML if scene else mjcf.MECHANISM_XML))
    mjcf.apply_params(fresh_spec, p)
    fresh_spec.option.timestep = 1e-3
    fresh = fresh_spec.compile()
    a, b = _arrays(cached), _arrays(fresh)
    assert set(a) == set(b)
    assert [k for k in a if not np.array_equal(a[k], b[k], equal_nan=True)] == []
    assert with_effects.nbody == fresh.nbody + 1 and cached.nbody == fresh.nbody
