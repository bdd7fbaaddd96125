"""Kinematic identities over the θ range (paper §2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platform_sim import PAPER, Params, kinematics
from platform_sim.kinematics import LoopClosureError

THETAS = np.radians(np.linspace(-25.0, 25.0, 101))


def test_loop_closes_to_1e12_m():
    k = kinematics.evaluate(THETAS, PAPER)
    assert np.max(np.abs(kinematics.loop_residual(THETAS, k.alpha, k.S, PAPER))) < 1e-12


def test_paper_sin_cos_alpha_eqs_10_11():
    k = kinematics.evaluate(THETAS, PAPER)
    a, b, c, d, e = PAPER.a, PAPER.b, PAPER.c, PAPER.d, PAPER.e
    S, th = k.S, THETAS
    sin_a = (-S * b * np.cos(th) + a * c + b * c * np.sin(th) + S * e - d * c) / (S**2 + c**2)
    cos_a = (b * c * np.cos(th) + a * S + b * S * np.sin(th) - e * c - d * S) / (S**2 + c**2)
    np.testing.assert_allclose(np.sin(k.alpha), sin_a, atol=1e-13)
    np.testing.assert_allclose(np.cos(k.alpha), cos_a, atol=1e-13)


@pytest.mark.parametrize("field, of", [("dS", "S"), ("dalpha", "alpha"), ("ddS", "dS"), ("ddalpha", "dalpha")])
def test_rates_against_finite_differences(field, of):
    h = 1e-5
    kp, km = kinematics.evaluate(THETAS + h, PAPER), kinematics.evaluate(THETAS - h, PAPER)
    fd = (getattr(kp, of) - getattr(km, of)) / (2 * h)
    exact = getattr(kinematics.evaluate(THETAS, PAPER), field)
    # Central differences: error ~ h² f''' / 6, far below 1e-7 of the values here.
    np.testing.assert_allclose(exact, fd, rtol=1e-7, atol=1e-10)


def test_velocity_relation_eq_12():
    k = kinematics.evaluate(THETAS, PAPER)
    a, S = k.alpha, k.S
    c, b = PAPER.c, PAPER.b
    lhs1 = (c * np.sin(a) + S * np.cos(a)) * k.dalpha + np.sin(a) * k.dS
    lhs2 = (c * np.cos(a) - S * np.sin(a)) * k.dalpha + np.cos(a) * k.dS
    np.testing.assert_allclose(lhs1, b * np.sin(THETAS), atol=1e-14)
    np.testing.assert_allclose(lhs2, b * np.cos(THETAS), atol=1e-14)


def test_loop_that_cannot_close_is_named():
    # A column so short and a motor so far that |B - D| < c at theta = 0.
    p = Params(a=0.02, b=0.03, c=0.05, d=0.01, e=0.03)
    with pytest.raises(LoopClosureError, match=r"the loop cannot close at theta = 0 deg"):
        kinematics.evaluate(0.0, p)


def test_rest_length_is_the_shaft_length_at_level():
    # S0 = S(0) = sqrt(A - B) (eq. 8 at θ = 0): the shaft's CoM then sits at C.
    A, B, _ = kinematics.abc_terms(PAPER)
    assert kinematics.rest_length(PAPER) == pytest.approx(math.sqrt(A - B), rel=1e-15)
    pts = kinematics.points(0.0, PAPER)
    np.testing.assert_allclose(pts["shaft_com"], pts["C"], atol=1e-17)
