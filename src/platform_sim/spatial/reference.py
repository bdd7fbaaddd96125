"""The figures docs/conventions.md §10 quotes, as printed (numbers only; checked in
:mod:`.validation`, each to half a unit of its last printed digit)."""

from __future__ import annotations

from ..reference import Value

COND_HOME = Value(1.18, "-", 5e-3)
"""cond(J_S) at home, β = 60°."""
WORST_INV_COND = {
    20.0: Value(0.04, "-", 5e-3),
    30.0: Value(0.24, "-", 5e-3),
    45.0: Value(0.52, "-", 5e-3),
    60.0: Value(0.56, "-", 5e-3),
    75.0: Value(0.54, "-", 5e-3),
    90.0: Value(0.55, "-", 5e-3),
}
"""The smallest 1/cond(J_S) over tilt ≤ 13° (any direction) and |yaw| ≤ 10°, by β [deg]."""
YAW_SINGULARITY_DEG = Value(33.5, "deg", 0.25)
"""§10: "a pure yaw of +33.5° is singular". The exact singularity (det J_S = 0) is at
33.91°, where B_i lines up with D_i seen from above; 33.5° is the first yaw of a 0.5° grid
at which 1/cond(J_S) has fallen below the stop level 0.02 (docs/conventions.md §10)."""
GRAVITY_YAW_MOMENT = Value(7.95e-3, "N m", 5e-6)
"""Gravity's moment on the platform at home, a pure yaw, β = 60°."""
F_STAR = Value(0.10964, "N", 5e-6)
"""The equal force on every leg that holds home."""
