"""analytic/derive_spatial.py (sympy) against the hand-written spatial analytic model.

The derivation forms one leg's Lagrangian from its centres of mass and the inverse
kinematics' derivatives symbolically, and shares no code with platform_sim.spatial; a
second route solves all twelve velocities with the pins as constraints (multipliers).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("sympy", reason="sympy (the 'derive' extra) is needed for the symbolic derivation")

from platform_sim.spatial import SPATIAL, analytic, rotations as rot  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
N_STATES = 2000
RTOL = 1e-10
N_MULTIPLIERS = 500


def _load():
    spec = importlib.util.spec_from_file_location("platform_sim_derive_spatial", ROOT / "analytic" / "derive_spatial.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


derive = _load()


@pytest.fixture(scope="module")
def num():
    return derive.Numeric(derive.derive())


@pytest.fixture(scope="module")
def states():
    return derive.sample(N_STATES)


def _rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


@pytest.mark.parametrize("params, n", [(SPATIAL, N_STATES), (SPATIAL.replace(beta=0.3, m_sh=0.03, c1=2e-4, g=7.0), 200)],
                         ids=["table1", "other"])
def test_mass_matrix_forces_and_acceleration_match_the_package(num, states, params, n):
    """At 2000 random states (200 for other parameters): M, the generalized forces and ω̇
    to 1e-10 relative by the reduced derivation, and ω̇ by the twelve-velocity one with
    multipliers at the first 500."""
    model = analytic.Model(params)
    worst = {"M": 0.0, "f": 0.0, "omega_dot": 0.0, "multipliers": 0.0}
    for k, (q, w, F) in enumerate(zip(*(x[:n] for x in states))):
        T = analytic.terms(rot.quat_to_matrix(q), w, model)
        f_pkg = T.f + T.per_force @ F
        wd_pkg = np.linalg.solve(T.M, f_pkg)
        M, f = num.mass_and_forces(q, w, F, params)
        worst["M"] = max(worst["M"], _rel(M, T.M))
        worst["f"] = max(worst["f"], _rel(f, f_pkg))
        worst["omega_dot"] = max(worst["omega_dot"], _rel(np.linalg.solve(M, f), wd_pkg))
        if k < N_MULTIPLIERS:
            worst["multipliers"] = max(worst["multipliers"], _rel(num.omega_dot_multipliers(q, w, F, params), wd_pkg))
    assert max(worst.values()) <= RTOL, worst


def test_leg_terms_do_not_depend_on_where_the_leg_stands(num):
    """One leg's M, velocity terms and gravity are the same for every azimuth and pivot."""
    leg = derive.legs_of(SPATIAL)[0]
    q, dq = np.array([0.1, 1.2, 0.06]), np.array([0.7, -2.0, 0.05])
    M0, b0 = num.leg_terms(q, dq, leg)
    M1, b1 = num.leg_terms(q, dq, dict(leg, phi=2.1, Dx=0.3, Dy=-0.2))
    np.testing.assert_allclose(M1, M0, rtol=1e-14, atol=1e-18)
    np.testing.assert_allclose(b1, b0, rtol=1e-13, atol=1e-18)
    assert max(abs(M0[0, 1]), abs(M0[0, 2])) <= 1e-13 * M0[0, 0]  # the pan decouples
