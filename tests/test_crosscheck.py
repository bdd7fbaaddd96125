"""Pinocchio reads both MJCF files unmodified and its constrained accelerations agree with
MuJoCo's (loops made hard) and with the analytic models, at 2000 closed states each."""

from __future__ import annotations

import pytest

pytest.importorskip("pinocchio", reason="Pinocchio (the 'crosscheck' extra: pip install -e '.[crosscheck]')")

from platform_sim import crosscheck  # noqa: E402

TOL = 1e-10
"""Relative agreement required of Pinocchio's accelerations (measured: ~1e-13 and below)."""


@pytest.mark.parametrize("mechanism", ["planar", "spatial"])
def test_pinocchio_agrees_with_mujoco_and_the_analytic_model(crosscheck_results, mechanism):
    r = crosscheck_results[mechanism]
    assert r.n == 2000 and r.max_gap <= 1e-14
    assert r.max_rel <= TOL and r.analytic_max_rel <= TOL
    # MuJoCo's own qacc is soft (impedance 0.9999): well off the exact constrained one.
    assert r.soft_max_rel > 1e-6


def test_mapping_covers_every_joint():
    pin = crosscheck.require_pinocchio()
    import mujoco

    from platform_sim.spatial.mjcf import MECHANISM_XML

    model = mujoco.MjModel.from_xml_path(str(MECHANISM_XML))
    pmodel, constraints = pin.buildModelAndLegacyConstraintsFromMJCF(str(MECHANISM_XML))
    mp = crosscheck.joint_mapping(model, pmodel)
    assert sorted(mp.qpos_to_q) == list(range(pmodel.nq)) and sorted(mp.qvel_to_v) == list(range(pmodel.nv))
    assert len(constraints) == 3
