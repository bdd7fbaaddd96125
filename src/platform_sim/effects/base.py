"""``base_tilt``: the gravity direction (docs/conventions.md §7).

MuJoCo: gravity = −g (sin β, 0, cos β) (paper (x, y) = MuJoCo (x, z)) | analytic model:
``Model.base_tilt``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .declare import SMOOTH, Crossval, gravity_signature
from .registry import EffectKind, ParamInfo


def _tilt_spec(spec, params, where, v) -> None:
    # Gravity in base axes is R(−β) (0, −g); applied to the current vector so that tilts add.
    gx, gy, gz = (float(x) for x in spec.option.gravity)
    c, s = math.cos(v["angle"]), math.sin(v["angle"])
    spec.option.gravity = [c * gx + s * gz, gy, -s * gx + c * gz]


def _tilt_analytic(model, where, v):
    return dataclasses.replace(model, base_tilt=model.base_tilt + v["angle"])


TILT = EffectKind(
    name="base_tilt",
    doc="the base is rotated counter-clockwise by angle",
    section="7",
    # Plausible: ±0.1 rad (5.7°), a bench or a robot's trunk levelled by eye.
    params=(ParamInfo("angle", "rad", -0.5, 0.5, 0.02, doc="tilt of the base", plausible=(-0.1, 0.1)),),
    joints=(),
    spec_fn=_tilt_spec,
    analytic_fn=_tilt_analytic,
    # The gravity torque of a small tilt (linear in the angle to first order).
    signature=lambda s, where: np.column_stack([gravity_signature(s, base_tilt=1e-3)]),
    crossval=Crossval({None: {"angle": 0.02}}, SMOOTH),
)
