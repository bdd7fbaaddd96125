"""The MJCF model, with every number taken from :class:`~platform_sim.params.Params`.

``models/platform.xml`` is the readable mechanism; ``models/scene.xml`` adds a floor,
light and the ``side`` camera. :func:`load_spec` reads either and rewrites every
physical number from a ``Params``, so that a rig with other dimensions needs no XML edit
and the MJCF cannot drift from the analytic model. Variants (no gravity, no friction,
effects) are built on the spec with ``mujoco.MjSpec``, never by editing XML text.
"""

from __future__ import annotations

import math
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Iterable

import mujoco
import numpy as np

from . import kinematics
from .params import PAPER, Params


def _models_dir() -> Path:
    """The folder of ``platform.xml`` and ``scene.xml``.

    Installed, they are the package data ``platform_sim.models`` (setup.py maps that
    package onto the repository's top-level ``models/``). Code imported from a source
    tree (an editable install, or ``PYTHONPATH=src``) reads that tree's ``models/``: where
    this tree is not the one installed, ``platform_sim.models`` is missing or belongs to
    another checkout.
    """
    tree = Path(__file__).resolve().parents[2]
    if (tree / "pyproject.toml").is_file() and (tree / "models" / "platform.xml").is_file():
        return tree / "models"
    folder = resources.files("platform_sim.models")
    if not isinstance(folder, Path):
        # MjSpec.from_file reads real files (scene.xml includes platform.xml by a relative
        # path); pip always installs the package as files, a zipped import is not one.
        raise RuntimeError(f"the MJCF models must be files on disk, not inside {folder}")
    return folder


MODELS_DIR = _models_dir()
MECHANISM_XML = MODELS_DIR / "platform.xml"
SCENE_XML = MODELS_DIR / "scene.xml"


def _axisangle_quat(angle: float) -> np.ndarray:
    """Quaternion of a rotation by ``angle`` about -y (the hinge axis of every joint)."""
    return np.array([math.cos(angle / 2), 0.0, -math.sin(angle / 2), 0.0])


def apply_params(spec: mujoco.MjSpec, p: Params) -> None:
    """Writes every physical number of ``p`` into the spec, in place.

    The level configuration θ = 0 stays the model's qpos0, with the loop closed; the
    keyframes (the standard starts, θ = ±13°) keep their θ and get α and S for ``p``.
    """
    kin = kinematics.evaluate(0.0, p)
    alpha0, S0 = float(kin.alpha), float(kin.S)

    spec.option.gravity = [0.0, 0.0, -p.g]

    platform = spec.body("platform")
    platform.pos = [0.0, 0.0, p.a]
    platform.mass, platform.ipos, platform.inertia = p.m_p, [0, 0, 0], [p.J_p22] * 3
    spec.site("platform_pin").pos = [p.b, 0.0, 0.0]
    spec.geom("platform_lug").fromto = [0, 0, 0, p.b, 0, 0]
    spec.geom("column").fromto = [0, 0, 0, 0, 0, p.a]

    motor = spec.body("motor_body")
    motor.pos = [p.e, 0.0, p.d]
    motor.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    motor.quat = _axisangle_quat(alpha0)
    motor.mass, motor.ipos, motor.inertia = p.m_m, [p.c, 0, 0], [p.J_m22] * 3
    spec.geom("motor_arm").fromto = [0, 0, 0, p.c, 0, 0]
    spec.geom("motor_housing").fromto = [p.c, 0, -0.02, p.c, 0, 0.02]
    spec.geom("motor_bracket").pos = [p.e, 0, p.d / 2]
    spec.geom("motor_bracket").size = [0.004, 0.006, p.d / 2]

    shaft = spec.body("shaft")
    shaft.pos = [p.c, 0.0, S0]
    shaft.mass, shaft.ipos, shaft.inertia = p.m_sh, [0, 0, -S0], [p.J_sh22] * 3

    spec.joint("column_pivot").ref = 0.0
    spec.joint("motor_pivot").ref = alpha0
    spec.joint("shaft_slide").ref = S0
    set_friction(spec, p)
    _close_keyframes(spec, p)


def _close_keyframes(spec: mujoco.MjSpec, p: Params) -> None:
    """Rewrites each keyframe's α and S from its θ by the closed form, closing its loop.

    A key's qpos is a flat vector in the compiled joint order, and MjSpec has no access
    to it by joint name: a throwaway compile (about 0.4 ms) reads and writes it by name.
    """
    if not spec.keys:
        return
    model = spec.compile()
    data = mujoco.MjData(model)
    for key in spec.keys:
        mujoco.mj_resetDataKeyframe(model, data, model.keyframe(key.name).id)
        kin = kinematics.evaluate(float(data.joint("column_pivot").qpos[0]), p)
        data.joint("motor_pivot").qpos = float(kin.alpha)
        data.joint("shaft_slide").qpos = float(kin.S)
        key.qpos = data.qpos.copy()


def set_friction(spec: mujoco.MjSpec, p: Params) -> None:
    """Sets the four viscous coefficients c1..c4 of ``p`` on the joints and the pin tendon."""
    spec.joint("motor_pivot").damping = [p.c1] + [0.0] * 2
    spec.tendon("shaft_pin").damping = [p.c2] + [0.0] * 2
    spec.joint("column_pivot").damping = [p.c3] + [0.0] * 2
    spec.joint("shaft_slide").damping = [p.c4] + [0.0] * 2


def load_spec(p: Params = PAPER, *, scene: bool = False, effects: Iterable = (),
              timestep: float | None = None) -> mujoco.MjSpec:
    """Reads the MJCF and applies the parameters and effects: the one place the MJCF
    takes effects (as :func:`platform_sim.effects.on_analytic` is for the analytic model).

    Args:
        p: the parameters (friction and gravity included: pass ``p.without_friction()``
            or ``p.without_gravity()`` for those variants).
        scene: load ``scene.xml`` (floor, light, camera) instead of the bare mechanism.
        effects: objects with a ``modify_spec(spec, params)`` method
            (see :mod:`platform_sim.effects`), applied in order.
        timestep: the timestep [s] (None: the MJCF's). Set before the effects, some of
            which derive a constraint's stiffness from it (``solref`` = 2 timesteps).

    Returns:
        The spec, not yet compiled.
    """
    spec = _mechanism_spec(scene, p, timestep).copy()
    for effect in effects:
        effect.modify_spec(spec, p)
    return spec


@lru_cache(maxsize=32)
def _mechanism_spec(scene: bool, p: Params, timestep: float | None) -> mujoco.MjSpec:
    """The MJCF read and given the parameters and timestep, once per (scene, p, timestep):
    :func:`load_spec` hands out copies (reading the file and applying the parameters cost
    three times the compile, and diagnose builds thousands of models)."""
    spec = mujoco.MjSpec.from_file(str(SCENE_XML if scene else MECHANISM_XML))
    apply_params(spec, p)
    if timestep is not None:
        spec.option.timestep = timestep
    return spec


def build_model(p: Params = PAPER, *, scene: bool = False, effects: Iterable = ()) -> mujoco.MjModel:
    """Compiles :func:`load_spec` into an ``MjModel``."""
    return load_spec(p, scene=scene, effects=effects).compile()
