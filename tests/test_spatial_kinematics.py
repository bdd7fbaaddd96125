"""The spatial platform's kinematics (docs/conventions.md §10): closed-form inverse
kinematics against the planar leg, forward kinematics, the actuator Jacobian against
finite differences, and the conditioning figures §10 quotes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platform_sim import PAPER, kinematics as planar
from platform_sim.spatial import SPATIAL, kinematics as kin, reference, rotations as rot
from platform_sim.spatial.params import SpatialParams

DEG = math.pi / 180


def _random_orientations(n: int, seed: int = 3, tilt_max=kin.WORKSPACE_TILT, yaw_max=kin.WORKSPACE_YAW):
    rng = np.random.default_rng(seed)
    return rot.tilted(tilt_max * np.sqrt(rng.uniform(0, 1, n)), rng.uniform(0, 2 * math.pi, n),
                      rng.uniform(-yaw_max, yaw_max, n))


def test_home_is_the_planar_level_leg():
    q = kin.inverse(np.eye(3))
    k0 = planar.evaluate(0.0, PAPER)
    np.testing.assert_allclose(q.pan, 0.0, atol=1e-15)
    np.testing.assert_allclose(q.alpha, float(k0.alpha), rtol=0, atol=1e-15)
    np.testing.assert_allclose(q.S, float(k0.S), rtol=0, atol=1e-16)


@pytest.mark.parametrize("theta_deg", [-25.0, -13.0, -4.0, 0.0, 7.5, 13.0, 25.0])
def test_beta0_turn_about_t0_is_the_planar_mechanism(theta_deg):
    """§10: with β = 0 and the platform turning about t_0 only, leg 0 is the planar leg:
    its α and S are the planar ones at θ, its pan stays 0. A planar θ lifts B, a turn by
    θ about −t_0 (= +x for leg 0 on +y)."""
    sp0 = SPATIAL.replace(beta=0.0)
    geo = kin.legs(sp0)
    theta = theta_deg * DEG
    q = kin.inverse(rot.axis_angle(-geo.t[0], theta), sp0)
    k = planar.evaluate(theta, PAPER)
    assert abs(q.pan[0]) <= 1e-15
    assert abs(q.alpha[0] - float(k.alpha)) <= 1e-14
    assert abs(q.S[0] - float(k.S)) <= 1e-16


@pytest.mark.parametrize("R", list(_random_orientations(5)) + [np.eye(3)])
def test_inverse_kinematics_closes_each_leg(R):
    """B_i = C_i + S_i u_i with C_i and u_i from the joint values (the forward chain)."""
    pts = kin.points(R)
    q = kin.inverse(R)
    np.testing.assert_allclose(pts["C"] + q.S[:, None] * pts["u"], pts["B"], rtol=0, atol=1e-16)
    # u_i lies in the turned leg plane (vertical, through D_i and o_i').
    n_turned = np.cross(rot.Z, pts["o_turned"])
    np.testing.assert_allclose(np.sum(pts["u"] * n_turned, -1), 0.0, atol=1e-15)


def test_actuator_and_leg_jacobians_against_finite_differences():
    h = 1e-6
    for R in _random_orientations(20, seed=5, tilt_max=25 * DEG, yaw_max=30 * DEG):
        J = kin.leg_jacobian(R)  # (leg, coordinate, axis)
        fd = np.stack([(np.stack(kin.inverse(rot.exp_map(e) @ R), -1) - np.stack(kin.inverse(rot.exp_map(-e) @ R), -1))
                       / (2 * h) for e in h * np.eye(3)], -1)
        assert np.max(np.abs(fd - J)) <= 1e-8 * np.max(np.abs(J))
        np.testing.assert_allclose(kin.actuator_jacobian(R), J[:, 2, :], rtol=0, atol=1e-15)


def test_leg_motion_second_derivative_against_finite_differences():
    """q̈ of the legs along p(t) = p + ṗ t + ½ p̈ t² equals the second difference of q(t)."""
    rng = np.random.default_rng(11)
    pv, _ = kin.pin_vectors(_random_orientations(1, seed=2)[0])
    dp, ddp = rng.normal(0, 0.05, (3, 3)), rng.normal(0, 0.5, (3, 3))
    _, dq, ddq = kin.leg_motion(pv, dp, ddp)
    h = 1e-4
    at = [np.stack(kin.leg_motion(pv + dp * t + 0.5 * ddp * t * t, dp, ddp)[0], -1) for t in (-h, 0.0, h)]
    np.testing.assert_allclose((at[2] - at[0]) / (2 * h), np.stack(dq, -1), rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose((at[2] - 2 * at[1] + at[0]) / h**2, np.stack(ddq, -1), rtol=1e-5, atol=1e-7)


def test_forward_kinematics_converges_from_home_over_the_workspace():
    """Newton from home finds the orientation back from its strokes in at most 6 steps,
    over 300 random orientations of tilt ≤ 13° (any direction) and |yaw| ≤ 10°."""
    worst_angle, worst_steps = 0.0, 0
    for R in _random_orientations(300, seed=7):
        R_fk, steps = kin.forward(kin.inverse(R).S)
        rel = R_fk @ R.T
        worst_angle = max(worst_angle, math.acos(min(1.0, (np.trace(rel) - 1) / 2)))
        worst_steps = max(worst_steps, steps)
    assert worst_angle <= 1e-7  # acos near 1 resolves only ~1e-8 rad
    assert worst_steps <= 6


def test_quaternion_and_euler_round_trips():
    Rs = _random_orientations(50, seed=9, tilt_max=60 * DEG, yaw_max=170 * DEG)
    np.testing.assert_allclose(rot.quat_to_matrix(rot.matrix_to_quat(Rs)), Rs, atol=1e-15)
    np.testing.assert_allclose(rot.from_euler(*rot.to_euler(Rs)), Rs, atol=1e-15)
    # A positive roll about +x lifts B_0 (leg 0 on +y), as a positive planar θ lifts B.
    assert kin.points(rot.from_euler(5 * DEG, 0, 0))["B"][0, 2] > SPATIAL.planar.a


def test_condition_number_at_home():
    cond = float(np.linalg.cond(kin.actuator_jacobian(np.eye(3))))
    assert abs(cond - reference.COND_HOME.value) <= reference.COND_HOME.tol


@pytest.mark.parametrize("beta_deg", list(reference.WORST_INV_COND))
def test_worst_conditioning_against_beta(beta_deg):
    """§10's table: the smallest 1/cond(J_S) over tilt ≤ 13° (any direction), |yaw| ≤ 10°."""
    worst, where = kin.worst_inverse_condition(SPATIAL.replace(beta=beta_deg * DEG))
    ref = reference.WORST_INV_COND[beta_deg]
    assert abs(worst - ref.value) <= ref.tol
    assert where[0] == pytest.approx(kin.WORKSPACE_TILT)  # the worst lies on the tilt boundary


def test_yaw_singularity():
    """det J_S = 0 for the pure yaw that lines B_i up with D_i seen from above: the strokes
    are then stationary in yaw (yawing moves only the pans). §10's 33.5° is the first yaw of
    a 0.5° grid with 1/cond(J_S) below the stop level 0.02."""
    p = SPATIAL.planar
    beta = SPATIAL.beta
    exact = math.atan2((p.e - p.b) * math.sin(beta), p.b + (p.e - p.b) * math.cos(beta))
    y = kin.yaw_singularity()
    assert abs(y - exact) <= 1e-12
    np.testing.assert_allclose(kin.actuator_jacobian(rot.rot_z(y))[:, 2], 0.0, atol=1e-14)
    grid = np.arange(0, 60.001, 0.5)
    first = next(g for g in grid if kin.inverse_condition(rot.rot_z(g * DEG)) <= 0.02)
    assert abs(first - reference.YAW_SINGULARITY_DEG.value) <= reference.YAW_SINGULARITY_DEG.tol


def test_unreachable_orientation_is_a_clear_error():
    from platform_sim.kinematics import LoopClosureError

    # With e = b each motor pivot lies straight below its pin at home.
    odd = SPATIAL.replace(e=SPATIAL.planar.b)
    with pytest.raises(LoopClosureError, match="cannot close"):
        kin.inverse(np.eye(3), odd)


def test_parameters_carry_units_and_sources():
    units, sources = SpatialParams.units(), SpatialParams.sources()
    assert {"beta", "shaft_radius"} <= set(units) and set(units) == set(sources)
    assert units["beta"] == "rad" and "§10" in sources["beta"]
    assert SPATIAL.J_sh_axial == pytest.approx(3.094e-8, rel=1e-3)  # §10: m_sh r²/2
    assert SPATIAL.replace(m_sh=0.02, beta=0.5).planar.m_sh == 0.02


def test_stops_conditioning_bound_gives_the_exact_stops():
    """The runner's stop check bounds 1/cond(J_S) from below by |det J_S| / ‖J_S‖_F³ and
    takes the SVD only where the bound is at the stop: over orientations reaching past the
    yaw singularity it stays below the exact value, and where and why a run would stop is
    the same as with the exact margins."""
    from platform_sim.spatial import stops

    rng = np.random.default_rng(7)
    n = 4000
    # Half anywhere out to tilt 30° and |yaw| 60°, half about the pure-yaw singularity (33.9°).
    yaw = np.where(np.arange(n) % 2 == 0, rng.uniform(-60.0, 60.0, n), rng.choice([-1, 1], n) * rng.uniform(30, 38, n))
    tilt = np.where(np.arange(n) % 2 == 0, 30.0, 5.0) * np.sqrt(rng.uniform(0, 1, n))
    Rs = rot.tilted(np.radians(tilt), rng.uniform(0, 2 * np.pi, n), np.radians(yaw))
    S = rng.uniform(0.035, 0.085, (n, 3))
    exact = stops.margins(Rs, S, SPATIAL)
    fast = stops.margins(Rs, S, SPATIAL, bound=True)
    assert np.all(fast[:, 3] <= exact[:, 3] + 1e-15)
    np.testing.assert_array_equal(fast <= 0, exact <= 0)
    low = exact[:, 3] <= 0
    assert 100 < np.count_nonzero(low) < n - 100  # both sides of the conditioning stop
    np.testing.assert_array_equal(fast[low, 3], exact[low, 3])
    for k in rng.integers(0, n - 50, 40):
        i, why = stops.first_stop(Rs[k:k + 50], S[k:k + 50], SPATIAL)
        bad = np.any(exact[k:k + 50] <= 0, axis=1)
        j = int(np.argmax(bad)) if bad.any() else None
        assert i == j and why == (None if j is None else stops.REASONS[int(np.argmin(exact[k + j]))])
