"""MuJoCo against the analytic three-body model, experiment by experiment (paper §5)."""

from __future__ import annotations

import numpy as np
import pytest

from platform_sim import experiments, validation

EXPERIMENTS = {e.name: e for e in experiments.standard_experiments()}


@pytest.mark.parametrize("name", list(EXPERIMENTS))
def test_mujoco_matches_analytic_three_body(name):
    exp = EXPERIMENTS[name]
    mj = experiments.run_mujoco(exp)
    an = experiments.run_analytic(exp, mj.t)
    dev = np.degrees(mj.deviation(an))
    assert len(dev) > 1000  # the whole run to |θ| = 25°, not a prefix
    assert abs(np.degrees(mj.theta[len(dev) - 1])) == pytest.approx(25.0, abs=0.1)
    assert np.max(np.abs(dev)) < validation.DYNAMIC_TOL_DEG
    assert np.max(mj.extra["loop_gap"]) < 1e-8


def test_kinematic_sweep_matches_closed_form():
    k = validation.kinematic_sweep()
    assert k.max_dev_S < validation.KIN_S_TOL
    assert k.max_dev_alpha_deg < validation.KIN_ALPHA_TOL_DEG
    assert k.residual_closed < 1e-12


def test_mujoco_energy_drift_is_small():
    e = validation.energy_checks()
    assert e["analytic"]["relative_drift"] < validation.ENERGY_DRIFT_TOL
    # MuJoCo's RK4 with the soft-but-stiff loop closure: reported, and bounded here.
    assert e["mujoco"]["relative_drift"] < 1e-6


@pytest.mark.parametrize("kw, at_least_deg", [(dict(bodies=1), 0.5), (dict(c2="paper"), 1.0), (dict(eq44_sign=-1), 5.0)])
def test_paper_approximations_are_visible_against_mujoco(kw, at_least_deg):
    # The approximations must differ from MuJoCo by far more than the agreement tolerance,
    # so the cross-validation can tell them apart.
    exp = EXPERIMENTS["push_gravity_friction"]
    mj = experiments.run_mujoco(exp)
    approx = experiments.run_analytic(exp, mj.t, **kw)
    assert np.max(np.abs(np.degrees(mj.deviation(approx)))) > at_least_deg
