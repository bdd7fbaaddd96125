"""``payload``: a point mass fixed to the platform (docs/conventions.md §7).

MuJoCo: a body with a point mass on the platform | analytic model: ``Model.payloads``.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from .. import analytic
from ..params import Params
from .declare import SMOOTH, Codec, Crossval, gravity_signature
from .registry import EffectKind, ParamInfo

PAYLOAD_INERTIA = 1e-12
"""The payload body's inertia [kg m²]: MuJoCo needs one > 0; ~1e-7 of J_p22."""


def _payload_spec(spec: mujoco.MjSpec, params: Params, where, v) -> None:
    n = sum(1 for b in spec.bodies if b.name.startswith("payload"))
    body = spec.body("platform").add_body(name=f"payload_{n}", pos=[v["x"], 0.0, v["y"]])
    # A point mass: MuJoCo needs a positive inertia, 1e-12 kg m² is ~1e-7 of J_p22.
    # (ipos must be set: MjSpec leaves it NaN, "from the geoms", by default.)
    body.mass, body.ipos, body.inertia, body.explicitinertial = v["mass"], [0, 0, 0], [PAYLOAD_INERTIA] * 3, True
    body.add_geom(
        name=f"payload_{n}_visual", type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[0.004 + 0.1 * v["mass"] ** (1 / 3) * 0.05, 0, 0], rgba=[0.2, 0.7, 0.3, 1],
        contype=0, conaffinity=0, density=0,
    )


def _payload_analytic(model: analytic.Model, where, v) -> analytic.Model:
    pl = analytic.Payload(v["mass"], v["x"], v["y"])
    return dataclasses.replace(model, payloads=(*model.payloads, pl))


class PayloadCodec(Codec):
    """A payload as (m, m·x, m·y): its gravity torque is linear in the last two and its
    inertia m (x² + y²) follows; in (m, x, y) the fit crawls along the valley m·x = const.
    The mass is kept ≥ 1e-4 of its scale so that x and y stay defined."""

    def __init__(self, params, bounds, label):
        super().__init__(params, bounds, label)
        (m_lo, m_hi), (x_lo, x_hi), (y_lo, y_hi) = self.bounds
        sm, sx, sy = self.scales
        self.m_min = max(m_lo, 1e-4 * sm)
        self._zb = (
            np.array([self.m_min / sm, m_hi * x_lo / (sm * sx), m_hi * y_lo / (sm * sy)]),
            np.array([m_hi / sm, m_hi * x_hi / (sm * sx), m_hi * y_hi / (sm * sy)]),
        )
        self.labels = [f"{label}.mass", f"{label}.mass*x", f"{label}.mass*y"]

    def z_bounds(self):
        return self._zb

    def encode(self, values):
        v = self.clip(values)
        m = max(v["mass"], self.m_min)
        sm, sx, sy = self.scales
        return np.clip(np.array([m / sm, m * v["x"] / (sm * sx), m * v["y"] / (sm * sy)]), *self._zb)

    def decode(self, z):
        sm, sx, sy = self.scales
        m = max(float(z[0]) * sm, self.m_min)
        return self.clip({"mass": m, "x": float(z[1]) * sm * sx / m, "y": float(z[2]) * sm * sy / m})


def _payload_signature(s, where):
    # The gravity torques of a small mass at unit x and at unit y (its inertia is second
    # order for a small mass): linear in m·x and m·y.
    eps = 1e-3
    return np.column_stack([gravity_signature(s, payloads=(analytic.Payload(eps, 1.0, 0.0),)),
                            gravity_signature(s, payloads=(analytic.Payload(eps, 0.0, 1.0),))])


PAYLOAD = EffectKind(
    name="payload",
    doc="point mass fixed to the platform at (x, y) in the platform frame",
    section="7",
    params=(
        # Plausible: up to 0.15 kg, 1.6 x the platform's 92 g (a small camera); and on the
        # platform: Table 1's J_p22 and m_p make it a plate √(12 J/m) = 84 mm long, so
        # |x| ≤ 50 mm (its half-length and a margin), |y| ≤ 50 mm (a sensor on top).
        ParamInfo("mass", "kg", 0.0, 1.0, 0.02, doc="mass", plausible=(0.0, 0.15)),
        ParamInfo("x", "m", -0.1, 0.1, 0.01, doc="position along the platform (towards B)",
                  plausible=(-0.05, 0.05), magnitude=False),
        ParamInfo("y", "m", -0.1, 0.1, 0.01, doc="height above the platform's axis",
                  plausible=(-0.05, 0.05), magnitude=False),
    ),
    joints=(),
    spec_fn=_payload_spec,
    analytic_fn=_payload_analytic,
    codec=PayloadCodec,
    signature=_payload_signature,
    crossval=Crossval({None: {"mass": 0.03, "x": -0.005, "y": 0.01}}, SMOOTH),
)
