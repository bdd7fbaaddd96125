"""The mechanism interface: one registry, the planar entry delegating to the existing
modules (same results), the spatial one to platform_sim.spatial."""

from __future__ import annotations

import numpy as np
import pytest

from platform_sim import PAPER, experiments, mechanism
from platform_sim.errors import InputError
from platform_sim.spatial import SPATIAL


def test_registry_holds_both_mechanisms():
    assert list(mechanism.MECHANISMS) == ["planar", "spatial"] == list(mechanism.NAMES)
    assert mechanism.get("planar").params is PAPER and mechanism.get("spatial").params is SPATIAL
    assert mechanism.get("spatial").columns == ("t", "roll", "pitch", "yaw", "S0", "S1", "S2")
    with pytest.raises(InputError, match="unknown mechanism"):
        mechanism.get("hexapod")


@pytest.mark.parametrize("name", ["planar", "spatial"])
def test_each_mechanism_runs_its_first_standard_experiment_on_both_models(name):
    mech = mechanism.get(name)
    exp = mech.standard_experiments()[0]
    mj = mech.run_mujoco(exp)
    an = mech.run_analytic(exp, mj.t)
    if name == "planar":
        ref = experiments.run_mujoco(exp)
        np.testing.assert_array_equal(mj.theta, ref.theta)  # delegation: the same run
        assert np.degrees(np.max(np.abs(mj.theta[: len(an.t)] - an.theta))) <= 1e-4
    else:
        assert np.degrees(np.max(np.abs(mj.euler[: len(an.t)] - an.euler))) <= 1e-4
    assert mech.build_model(mech.params).nu == (1 if name == "planar" else 3)
