"""The analytic model against the reference values of docs/conventions.md §4 and physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platform_sim import PAPER, analytic, reference, validation


@pytest.mark.parametrize("quantity", list(reference.STATIC))
def test_reference_static_values(quantity):
    ref = reference.STATIC[quantity]
    assert abs(validation.static_quantities(PAPER)[quantity] - ref.value) <= ref.tol


@pytest.mark.parametrize("row", reference.RUNS, ids=[r.label for r in reference.RUNS])
def test_reference_trajectory_values(row):
    assert validation.reference_run(row) == pytest.approx(row.theta_deg, abs=reference.RUN_TOL_DEG)


def test_energy_is_conserved_without_damping_and_force():
    model = analytic.Model(PAPER.without_friction())
    t = np.linspace(0, 0.3, 301)
    tr = analytic.simulate(model, math.radians(-13), 0.0, t_end=0.3, t_eval=t)
    e = analytic.energy(np.stack([tr.theta, tr.dtheta], -1), model)
    ke = 0.5 * analytic.terms(tr.theta, model).M * tr.dtheta**2
    assert np.max(np.abs(e - e[0])) / np.max(ke) < 1e-8


def test_damping_dissipates_at_the_rayleigh_rate():
    # dE/dt = -c_eff θ̇² + S' F θ̇ (the power balance of eq. 56).
    model = analytic.Model(PAPER)
    theta, dtheta, force = math.radians(4.0), 3.0, 0.1
    T = analytic.terms(theta, model)
    ddtheta = analytic.rhs(0.0, [theta, dtheta], model, force)[1]
    h = 1e-6
    dU = (analytic.potential(theta + h, model) - analytic.potential(theta - h, model)) / (2 * h)
    dEdt = T.M * dtheta * ddtheta + 0.5 * T.dM * dtheta**3 + dU * dtheta
    assert float(dEdt) == pytest.approx(float(-T.c_eff * dtheta**2 + T.Q_per_F * force * dtheta), rel=1e-7)


@pytest.mark.parametrize("theta_deg", [-25.0, -13.0, 0.0, 13.0, 25.0])
def test_potential_gradient_matches_potential(theta_deg):
    model = analytic.Model(PAPER, payloads=(analytic.Payload(0.03, 0.01, 0.02),), base_tilt=0.05)
    th, h = math.radians(theta_deg), 1e-6
    fd = (analytic.potential(th + h, model) - analytic.potential(th - h, model)) / (2 * h)
    assert float(analytic.terms(th, model).dU) == pytest.approx(float(fd), rel=1e-7)


def test_inertia_derivative_matches_inertia():
    th = np.radians(np.linspace(-25, 25, 51))
    model = analytic.Model(PAPER)
    h = 1e-6
    fd = (analytic.terms(th + h, model).M - analytic.terms(th - h, model).M) / (2 * h)
    np.testing.assert_allclose(analytic.terms(th, model).dM, fd, rtol=1e-6, atol=1e-14)


def test_one_body_is_three_body_without_motor_and_shaft_masses():
    th = np.radians(np.linspace(-25, 25, 11))
    one = analytic.terms(th, analytic.Model(PAPER, bodies=1))
    massless = analytic.terms(th, analytic.Model(PAPER.one_body()))
    for a, b in zip(one, massless):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(one.M, PAPER.J_p22)  # eq. (26): J_p22 θ̈
    np.testing.assert_allclose(one.dU, 0.0)


def test_eq44_sign_changes_inertia_by_about_48_percent():
    th = 0.0
    good = float(analytic.terms(th, analytic.Model(PAPER)).M)
    printed = float(analytic.terms(th, analytic.Model(PAPER, eq44_sign=-1)).M)
    # docs/conventions.md §3.2: the sign changes the three-body inertia M(0) by about 48 %.
    assert (printed - good) / good == pytest.approx(0.48, abs=0.005)
