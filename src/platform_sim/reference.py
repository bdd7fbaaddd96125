"""The standard protocol's constants and the reference values (docs/conventions.md §4-5).

Numbers only: this module imports nothing from the package, so that the MuJoCo runner,
the analytic model, the standard experiments, the commands, the tests and the symbolic
derivation all take them from this one place. The experiments themselves are built in
:mod:`platform_sim.experiments`; the checks against these values run in
:mod:`platform_sim.validation`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

THETA_LIMIT = math.radians(13.0)
"""The mechanism limit, where the standard runs start [rad]."""
THETA_STOP = math.radians(25.0)
"""|θ| at which a run without an end time stops (paper §5.3) [rad]."""
THETA_REACH = math.pi / 2
"""|θ| beyond which a pose is none of the mechanism's [rad]: the platform would lie past
vertical on its column (the loop's closed form is periodic in θ and would accept it). A
free run may swing past THETA_STOP (a fall from −13° without friction reaches +31°), never
past this."""
PUSH_FORCE = 0.2
"""The constant force of the push/pull experiments [N] (the paper gives none; §3.5)."""


class Value(NamedTuple):
    """A reference value as the conventions print it.

    Attributes:
        value: the printed number [unit].
        unit: its unit.
        tol: half a unit of its last printed digit [unit].
    """

    value: float
    unit: str
    tol: float


STATIC: dict[str, Value] = {
    "S(0)": Value(58.840653, "mm", 5e-7),
    "alpha(0)": Value(70.558356, "deg", 5e-7),
    "dalpha/dtheta(0)": Value(-0.576776, "-", 5e-7),
    "dS/dtheta(0)": Value(29.022885, "mm/rad", 5e-7),
    "M(-13 deg)": Value(8.424236e-5, "kg m^2", 5e-12),
    "M(0)": Value(7.861132e-5, "kg m^2", 5e-12),
    "M(+13 deg)": Value(7.565796e-5, "kg m^2", 5e-12),
}
"""Kinematics at θ = 0 and the three-body generalized inertia, Table 1 parameters."""

INERTIA_ANGLES_DEG = {"M(-13 deg)": -13.0, "M(0)": 0.0, "M(+13 deg)": 13.0}
"""The platform angle of each inertia value of :data:`STATIC` [°]."""


class RunValue(NamedTuple):
    """θ at one time of a standard experiment on the analytic three-body model (exact c2).

    Attributes:
        label: what the row says in ``metrics.json``.
        experiment: the name of the standard experiment (:func:`experiments.standard_experiments`).
        t: time [s].
        theta_deg: θ(t) [°].
    """

    label: str
    experiment: str
    t: float
    theta_deg: float


RUNS: tuple[RunValue, ...] = (
    RunValue("fall from -13 deg, theta(0.05 s)", "fall", 0.05, -10.937497),
    RunValue("fall from -13 deg, theta(0.1 s)", "fall", 0.1, -5.113712),
    RunValue("push +0.2 N from -13 deg, theta(0.1 s)", "push_gravity_friction", 0.1, 8.696694),
    RunValue("pull -0.2 N from +13 deg, theta(0.1 s)", "pull_gravity_friction", 0.1, -7.099081),
    RunValue("push +0.2 N from -13 deg, no gravity, theta(0.1 s)", "push_nogravity_friction", 0.1, -0.044520),
)
RUN_TOL_DEG = 1e-5
"""Agreement required of the analytic model with :data:`RUNS` [°]."""
