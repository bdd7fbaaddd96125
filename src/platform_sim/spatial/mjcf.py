"""The spatial MJCF (``models/platform3d.xml``), with every number taken from the parameters.

``models/platform3d.xml`` is the readable mechanism; ``models/scene3d.xml`` adds a floor,
lights and the ``three_quarter`` camera. :func:`load_spec` reads either and rewrites every
physical number from a :class:`~.params.SpatialParams` through ``mujoco.MjSpec`` (as
:func:`platform_sim.mjcf.load_spec` does for the planar model), so that the MJCF cannot
drift from the analytic model.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..mjcf import MODELS_DIR
from . import kinematics as kin
from . import rotations as rot
from .params import SPATIAL, SpatialParams

MECHANISM_XML = MODELS_DIR / "platform3d.xml"
SCENE_XML = MODELS_DIR / "scene3d.xml"
LEG_JOINTS = ("pan", "tilt", "slide")
"""Each leg's joints, named ``<joint>_<i>`` (universal joint pan and tilt, then the slide)."""
SOLREF_STEPS = 20.0
"""The connects' solref time constant in timesteps. It only pulls a drift of the loops back
(the regularization below holds them): RK4 opens the loops by about (timestep / time
constant)² × timestep² × the motion's accelerations, so a stiffer one opens them wider."""
LOOP_REGULARIZATION = 1e-4
"""Scale on the connects' constraint regularization (:func:`compile_model`): their
impedance becomes 1 − 1e-8 instead of MuJoCo's cap 0.9999."""


def motor_frame(sp: SpatialParams, i: int, alpha0: float) -> np.ndarray:
    """The motor body's frame at home, columns (x, y, z) in world axes: x from D_i towards
    C_i, y = z × o_i, z the shaft axis u_i. Shape (3, 3)."""
    geo = kin.legs(sp)
    o, n = geo.o[i], geo.n[i]
    x = math.cos(alpha0) * o + math.sin(alpha0) * rot.Z
    z = -math.sin(alpha0) * o + math.cos(alpha0) * rot.Z
    return np.stack([x, n, z], -1)


def apply_params(spec: mujoco.MjSpec, sp: SpatialParams) -> None:
    """Writes every physical number of ``sp`` into the spec, in place; home stays qpos0
    and every keyframe keeps its orientation with its legs closed for ``sp``."""
    p = sp.planar
    geo = kin.legs(sp)
    home = kin.inverse(np.eye(3), sp)
    alpha0, S0 = float(home.alpha[0]), float(home.S[0])

    spec.option.gravity = [0.0, 0.0, -p.g]
    platform = spec.body("platform")
    platform.pos = geo.A
    platform.mass, platform.ipos, platform.inertia = p.m_p, [0, 0, 0], [p.J_p22, p.J_p22, 2 * p.J_p22]
    spec.geom("column").fromto = [0, 0, 0, 0, 0, p.a]
    for i in range(kin.N_LEGS):
        spec.site(f"platform_pin_{i}").pos = geo.pin[i]
        spec.geom(f"platform_lug_{i}").fromto = [0, 0, 0, *geo.pin[i]]
        motor = spec.body(f"motor_body_{i}")
        motor.pos = geo.D[i]
        motor.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
        motor.quat = rot.matrix_to_quat(motor_frame(sp, i, alpha0))
        motor.mass, motor.ipos, motor.inertia = p.m_m, [p.c, 0, 0], [p.J_m22] * 3
        # The pan turns about world z, written in the motor body's axes at home.
        spec.joint(f"pan_{i}").axis = [math.sin(alpha0), 0.0, math.cos(alpha0)]
        spec.joint(f"pan_{i}").ref = 0.0
        spec.joint(f"tilt_{i}").ref = alpha0
        spec.geom(f"motor_arm_{i}").fromto = [0, 0, 0, p.c, 0, 0]
        spec.geom(f"motor_housing_{i}").fromto = [p.c, 0, -0.02, p.c, 0, 0.02]
        spec.geom(f"motor_bracket_{i}").pos = [geo.D[i][0], geo.D[i][1], p.d / 2]
        spec.geom(f"motor_bracket_{i}").size = [0.004, 0.004, p.d / 2]
        shaft = spec.body(f"shaft_{i}")
        shaft.pos = [p.c, 0.0, S0]
        shaft.mass, shaft.ipos = p.m_sh, [0, 0, -S0]
        shaft.inertia = [p.J_sh22, p.J_sh22, sp.J_sh_axial]
        spec.joint(f"slide_{i}").ref = S0
    set_friction(spec, sp)
    _close_keyframes(spec, sp)


def set_friction(spec: mujoco.MjSpec, sp: SpatialParams) -> None:
    """c3 on the ball, c1 on each universal-joint axis, c4 on each slide."""
    p = sp.planar
    spec.joint("column_ball").damping = [p.c3] + [0.0] * 2
    for i in range(kin.N_LEGS):
        spec.joint(f"pan_{i}").damping = [p.c1] + [0.0] * 2
        spec.joint(f"tilt_{i}").damping = [p.c1] + [0.0] * 2
        spec.joint(f"slide_{i}").damping = [p.c4] + [0.0] * 2


def set_legs(model: mujoco.MjModel, data: mujoco.MjData, R: np.ndarray, sp: SpatialParams) -> None:
    """Puts the platform at orientation R and closes every leg by the inverse kinematics
    (positions only; velocities untouched)."""
    q = kin.inverse(R, sp)
    data.joint("column_ball").qpos = rot.matrix_to_quat(R)
    for i in range(kin.N_LEGS):
        data.joint(f"pan_{i}").qpos = float(q.pan[i])
        data.joint(f"tilt_{i}").qpos = float(q.alpha[i])
        data.joint(f"slide_{i}").qpos = float(q.S[i])


def _close_keyframes(spec: mujoco.MjSpec, sp: SpatialParams) -> None:
    """Rewrites each keyframe's legs from its orientation (a throwaway compile reads and
    writes the key's qpos by joint name: MjSpec has no access to it by name)."""
    if not spec.keys:
        return
    model = spec.compile()
    data = mujoco.MjData(model)
    for key in spec.keys:
        mujoco.mj_resetDataKeyframe(model, data, model.keyframe(key.name).id)
        R = rot.quat_to_matrix(data.joint("column_ball").qpos)
        set_legs(model, data, R, sp)
        key.qpos = data.qpos.copy()


def set_timestep(spec: mujoco.MjSpec, timestep: float) -> None:
    """The timestep [s], with the connects' solref time constant at SOLREF_STEPS of it."""
    spec.option.timestep = timestep
    for eq in spec.equalities:
        eq.solref = [SOLREF_STEPS * timestep, float(eq.solref[1])]


def load_spec(sp: SpatialParams = SPATIAL, *, scene: bool = False, timestep: float | None = None) -> mujoco.MjSpec:
    """Reads the spatial MJCF and applies the parameters.

    Args:
        sp: the parameters (pass ``sp.without_friction()`` etc. for variants).
        scene: load ``scene3d.xml`` (floor, lights, camera) instead of the bare mechanism.
        timestep: the timestep [s] (None: the MJCF's, 1 ms); the connects' solref
            follows it (:func:`set_timestep`).

    Returns:
        The spec, not yet compiled.
    """
    spec = mujoco.MjSpec.from_file(str(SCENE_XML if scene else MECHANISM_XML))
    apply_params(spec, sp)
    if timestep is not None:
        set_timestep(spec, timestep)
    return spec


def compile_model(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compiles a spatial spec, with the loops' regularization scaled by LOOP_REGULARIZATION.

    MuJoCo caps solimp's impedance d at 0.9999 (mjMAXIMP). Its soft loop closure then
    follows the reference acceleration only to d: about 1e-4 of each pin's unconstrained
    acceleration leaks into the loop, which opens by that over the solref stiffness: about
    1e-10 m at a 0.5 ms time constant, 1e-7 m at the 20 ms one here. The
    public API has no larger d; what sets the leak is the regularization R = (1 − d)/d ·
    diagApprox, and a connect's diagApprox is the sum of its two bodies'
    ``body_invweight0``, which nothing else uses in this model (contacts are off). Scaling
    those scales R, the leak, by the same factor. This is the one place that does it.
    """
    model = spec.compile()
    model.body_invweight0[:] *= LOOP_REGULARIZATION
    return model


def build_model(sp: SpatialParams = SPATIAL, *, scene: bool = False, timestep: float | None = None) -> mujoco.MjModel:
    """Compiles :func:`load_spec` into an ``MjModel`` (:func:`compile_model`)."""
    return compile_model(load_spec(sp, scene=scene, timestep=timestep))
