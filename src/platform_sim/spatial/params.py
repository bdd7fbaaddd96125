"""The spatial platform's parameters (docs/conventions.md §10): the planar ones plus the skew.

The three legs are copies of the planar leg, so every length, mass, inertia and damping
coefficient is a field of the planar :class:`~platform_sim.params.Params` (Table 1).
:class:`SpatialParams` adds what only the spatial mechanism has: the skew β of the leg
planes and the shaft's radius, which gives its axial inertia. Values are SI.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from ..errors import InputError
from ..params import DEG, PAPER, Params


def _p(value: float, unit: str, source: str) -> float:
    return field(default=value, metadata={"unit": unit, "source": source})


@dataclass(frozen=True)
class SpatialParams:
    """Geometry, mass properties and friction of the three-legged spatial platform.

    Attributes:
        planar: the leg's numbers (Table 1): a, b, c, d, e, the masses and inertias,
            c1 (each of the universal joint's two axes), c3 (the ball, on the relative
            angular velocity), c4 (each slide) and g; c2 is not used (a ``connect``
            cannot be damped, docs/conventions.md §10).
        beta: skew of the leg planes [rad]: leg i's outward direction is
            o_i = cos β r_i + sin β t_i.
        shaft_radius: the shaft's radius r [m]; its inertia about its own axis is
            m_sh r² / 2.
    """

    planar: Params = PAPER
    beta: float = _p(60.0 * DEG, "rad", "docs/conventions.md §10: skew of the leg planes, beta = 60 deg")
    shaft_radius: float = _p(1.8e-3, "m", "docs/conventions.md §10: r = 1.8 mm, shaft axial inertia m_sh r^2/2")

    def __post_init__(self) -> None:
        if not isinstance(self.planar, Params):
            raise InputError(f"planar must be a Params, got {type(self.planar).__name__}")
        for name in ("beta", "shaft_radius"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"parameter {name} must be a finite number, got {v!r}")
        if self.shaft_radius < 0:
            raise InputError(f"parameter shaft_radius must be >= 0, got {self.shaft_radius!r}")

    @property
    def J_sh_axial(self) -> float:
        """The shaft's inertia about its own axis, m_sh r² / 2 [kg m²]."""
        return 0.5 * self.planar.m_sh * self.shaft_radius**2

    def replace(self, **changes: float) -> "SpatialParams":
        """A copy with fields changed: ``beta``, ``shaft_radius`` here, any other name in
        the planar parameters (validated like the constructors)."""
        own = {k: changes.pop(k) for k in ("beta", "shaft_radius", "planar") if k in changes}
        planar = own.pop("planar", self.planar)
        if changes:
            planar = planar.replace(**changes)
        return dataclasses.replace(self, planar=planar, **own)

    def without_friction(self) -> "SpatialParams":
        return self.replace(planar=self.planar.without_friction())

    def without_gravity(self) -> "SpatialParams":
        return self.replace(planar=self.planar.without_gravity())

    @staticmethod
    def units() -> dict[str, str]:
        """Units of every field, the planar ones included."""
        own = {f.name: f.metadata["unit"] for f in dataclasses.fields(SpatialParams) if f.name != "planar"}
        return {**Params.units(), **own}

    @staticmethod
    def sources() -> dict[str, str]:
        own = {f.name: f.metadata["source"] for f in dataclasses.fields(SpatialParams) if f.name != "planar"}
        return {**Params.sources(), **own}


SPATIAL = SpatialParams()
"""Table 1 of the paper for each leg, β = 60°, r = 1.8 mm."""
