"""The single source of truth for the mechanism's parameters.

Every number of the MJCF model and of the analytic model comes from :class:`Params`.
Values are SI. The defaults are Table 1 of Rohani et al. (2013) in SI (docs/conventions.md §2);
each field's metadata names its source and unit. The shaft's rest length S0, which
Table 1 omits, follows from the geometry: :func:`platform_sim.kinematics.rest_length`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from .errors import InputError

DEG = math.pi / 180.0


def _p(value: float, unit: str, source: str) -> float:
    return field(default=value, metadata={"unit": unit, "source": source})


@dataclass(frozen=True)
class Params:
    """Geometry, mass properties and friction of the planar stabilized platform.

    Points (docs/conventions.md §1): O = (0, 0), A = (0, a) is the column pivot, D = (e, d) the
    motor pivot, B = A + b (cos θ, sin θ) the shaft pin, C = D + c (cos α, sin α) the
    motor body's centre of mass.
    """

    a: float = _p(57.48e-3, "m", "Table 1: a = 57.48 mm, height of A above O")
    b: float = _p(35.99e-3, "m", "Table 1: b = 35.99 mm, |AB|")
    c: float = _p(29.55e-3, "m", "Table 1: c = 29.55 mm, |DC|")
    d: float = _p(10.03e-3, "m", "Table 1: d = 10.03 mm, height of D")
    e: float = _p(81.64e-3, "m", "Table 1: e = 81.64 mm, horizontal offset of D")
    m_p: float = _p(92.33e-3, "kg", "Table 1: m_p = 92.33 g, platform mass (CoM at A)")
    J_p22: float = _p(53.87012e-6, "kg m^2", "Table 1: platform inertia about A")
    m_m: float = _p(48.1e-3, "kg", "Table 1: m_m = 48.1 g, motor body mass (CoM at C)")
    J_m22: float = _p(11.1857e-6, "kg m^2", "Table 1: motor body inertia about C")
    m_sh: float = _p(19.1e-3, "kg", "Table 1: m_sh = 19.1 g, shaft mass")
    J_sh22: float = _p(12.94578e-6, "kg m^2", "Table 1: shaft inertia about its CoM")
    c1: float = _p(1.5260e-06 / DEG, "N m s/rad", "Table 1: 1.5260e-6 N m s/deg, motor_pivot")
    c2: float = _p(1.5260e-06 / DEG, "N m s/rad", "Table 1: 1.5260e-6 N m s/deg, shaft_pin")
    c3: float = _p(1.2543e-08 / DEG, "N m s/rad", "Table 1: 1.2543e-8 N m s/deg, column_pivot")
    c4: float = _p(8.9949e-06, "N s/m", "Table 1: 8.9949e-6 N s/m, shaft_slide")
    g: float = _p(9.81, "m/s^2", "docs/conventions.md §1: gravity along -y")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"parameter {f.name} must be a finite number, got {v!r}")
            if v < 0 and f.name not in ("g",):
                raise InputError(f"parameter {f.name} must be >= 0, got {v!r}")
        for name in ("a", "b", "c", "e", "J_p22"):
            if getattr(self, name) <= 0:
                raise InputError(f"parameter {name} must be > 0, got {getattr(self, name)!r}")

    def replace(self, **changes: float) -> "Params":
        """Returns a copy with some fields changed (validated like the constructor)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise InputError(f"unknown parameter(s): {', '.join(sorted(unknown))}")
        return dataclasses.replace(self, **changes)

    def without_friction(self) -> "Params":
        """The same mechanism with all four viscous coefficients set to zero."""
        return self.replace(c1=0.0, c2=0.0, c3=0.0, c4=0.0)

    def without_gravity(self) -> "Params":
        return self.replace(g=0.0)

    def one_body(self) -> "Params":
        """The one-body approximation (paper §3): motor body and shaft massless."""
        return self.replace(m_m=0.0, J_m22=0.0, m_sh=0.0, J_sh22=0.0)

    @staticmethod
    def units() -> dict[str, str]:
        return {f.name: f.metadata["unit"] for f in dataclasses.fields(Params)}

    @staticmethod
    def sources() -> dict[str, str]:
        return {f.name: f.metadata["source"] for f in dataclasses.fields(Params)}


PAPER = Params()
"""Table 1 of the paper, in SI."""
