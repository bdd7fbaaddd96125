"""The spatial analytic model (docs/conventions.md §10): gravity's moment, the holding force,
stability about home, and the planar leg inside it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platform_sim import PAPER, analytic as planar_analytic, kinematics as planar
from platform_sim.spatial import SPATIAL, analytic, reference, rotations as rot
from platform_sim.spatial.experiments import holding_force
from platform_sim.spatial.linearize import linearize

DEG = math.pi / 180


def test_gravity_moment_at_home_is_a_pure_yaw():
    g = analytic.gravity_moment(np.eye(3))
    assert abs(g[2] - reference.GRAVITY_YAW_MOMENT.value) <= reference.GRAVITY_YAW_MOMENT.tol
    assert np.max(np.abs(g[:2])) <= 1e-12 * abs(g[2])


def test_equal_forces_hold_home():
    F = holding_force()
    assert abs(F - reference.F_STAR.value) <= reference.F_STAR.tol
    np.testing.assert_allclose(analytic.holding_forces(np.eye(3)), F, rtol=1e-12)
    acc = analytic.angular_acceleration(np.eye(3), np.zeros(3), np.full(3, F))
    assert np.max(np.abs(acc)) <= 1e-9  # rad/s² (gravity alone gives ~40)
    assert np.abs(analytic.angular_acceleration(np.eye(3), np.zeros(3), np.zeros(3))[2]) > 10


def test_constant_forces_leave_yaw_unstable_and_tilt_stable_at_home():
    ss = linearize()
    assert ss.yaw_rate > 1.0  # 1/s
    assert ss.tilt_real_max < 0
    # Without friction the tilt modes lie on the imaginary axis and yaw still runs off.
    free = linearize(model=analytic.Model(SPATIAL.without_friction()))
    assert abs(free.tilt_real_max) <= 1e-6 and free.yaw_rate > 1.0
    # B is M⁻¹ J_Sᵀ: a unit force on every leg turns the platform about z alone.
    np.testing.assert_allclose(ss.B[3:].sum(axis=1)[:2], 0.0, atol=1e-6 * np.abs(ss.B).max())


@pytest.mark.parametrize("theta_deg", [-13.0, 0.0, 9.0, 25.0])
def test_beta0_leg0_carries_the_planar_leg_terms(theta_deg):
    """With β = 0 and a turn about t_0 only (θ about −t_0 = +x), leg 0's share of the
    inertia about x is the planar M(θ) − J_p22, and its share of gravity's moment the
    planar −∂U/∂θ."""
    sp0 = SPATIAL.replace(beta=0.0)
    theta = theta_deg * DEG
    R = rot.rot_x(theta)
    q, dq, _, J = analytic.legs_at(R, np.zeros(3), sp0)
    M_leg, b_leg = analytic.leg_terms(q, dq, sp0)
    Jx = J[0][:, 0]
    terms = planar_analytic.terms(theta, planar_analytic.Model(PAPER))
    assert Jx[0] == pytest.approx(0.0, abs=1e-15)  # the pan does not move
    assert Jx @ M_leg[0] @ Jx == pytest.approx(float(terms.M) - PAPER.J_p22, rel=1e-13)
    assert Jx @ b_leg[0] == pytest.approx(float(terms.dU), rel=1e-12)
    k = planar.evaluate(theta, PAPER)
    assert Jx[1:] == pytest.approx([float(k.dalpha), float(k.dS)], rel=1e-13)


def test_energy_is_kinetic_plus_potential():
    R, w = rot.from_euler(0.1, -0.05, 0.2), np.array([0.3, -1.2, 2.0])
    T = analytic.terms(R, w)
    assert analytic.energy(R, w) == pytest.approx(0.5 * w @ T.M @ w + float(analytic.potential(R)), rel=1e-14)
    assert np.all(np.linalg.eigvalsh(T.M) > 0)
