"""A third implementation: Pinocchio's constrained dynamics against MuJoCo's, on the MJCF files.

Pinocchio (``pip install pin``, the ``crosscheck`` extra) reads ``models/platform.xml``
and ``models/platform3d.xml`` with its own MJCF parser, the ``connect`` loop closures
included (``buildModelAndLegacyConstraintsFromMJCF``), and solves the constrained
dynamics with ``constraintDynamics``. :func:`compare` evaluates both at random closed
states (positions on the loops, velocities tangent to them) under the same applied
generalized forces, and returns the largest relative difference of the accelerations.

MuJoCo's loop closures are soft: its ``qacc`` lets the loops open by (1 − d) ≈ 1e-4 of
the constraint's acceleration, so it is not the exact constrained acceleration. The
comparison therefore makes the constraint hard with MuJoCo's own quantities (the mass
matrix (``mj_fullM``), the bias ``qfrc_bias``, the loops' Jacobians from ``mj_jacSite`` and their
derivatives from ``mj_jacDot``): the KKT system [[M, Jᵀ], [J, 0]] (q̈, −λ) =
(τ − c, −J̇ q̇) is the exact constrained acceleration, as Pinocchio's is with its
Baumgarte gains at 0 and no compliance. MuJoCo's soft ``qacc`` is reported beside it.
Redundant loop rows (the planar loop's out-of-plane row) are removed by an SVD.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np

from .errors import InputError

N_STATES = 2000


def require_pinocchio():
    """The ``pinocchio`` module; InputError (one line) where it is not installed."""
    try:
        import pinocchio
    except ImportError:
        raise InputError("the cross-check needs Pinocchio: pip install -e '.[crosscheck]' (package 'pin')") from None
    return pinocchio


class Mapping(NamedTuple):
    """Where each MuJoCo coordinate sits in Pinocchio's q and v (by joint name)."""

    qpos_to_q: np.ndarray
    """Pinocchio q index for each MuJoCo qpos entry (a ball's (w, x, y, z) → (x, y, z, w))."""
    qvel_to_v: np.ndarray
    """Pinocchio v index for each MuJoCo qvel entry."""


def joint_mapping(model: mujoco.MjModel, pmodel) -> Mapping:
    """MuJoCo's coordinates in Pinocchio's order. Pinocchio names a joint after the MJCF
    joint; the joints of one body form a ``Composite_<first joint>`` in MuJoCo's order."""
    qpos_to_q = np.full(model.nq, -1)
    qvel_to_v = np.full(model.nv, -1)
    for j in range(1, pmodel.njoints):
        name = pmodel.names[j]
        first = name[len("Composite_"):] if name.startswith("Composite_") else name
        body = model.joint(first).bodyid[0]
        joints = [k for k in range(model.njnt) if model.jnt_bodyid[k] == body] if name.startswith("Composite_") \
            else [model.joint(first).id]
        iq, iv = pmodel.joints[j].idx_q, pmodel.joints[j].idx_v
        for k in joints:
            adr, dadr = model.jnt_qposadr[k], model.jnt_dofadr[k]
            if model.jnt_type[k] == mujoco.mjtJoint.mjJNT_BALL:
                qpos_to_q[adr:adr + 4] = [iq + 3, iq, iq + 1, iq + 2]
                qvel_to_v[dadr:dadr + 3] = [iv, iv + 1, iv + 2]
                iq, iv = iq + 4, iv + 3
            else:
                qpos_to_q[adr], qvel_to_v[dadr] = iq, iv
                iq, iv = iq + 1, iv + 1
    if np.any(qpos_to_q < 0) or np.any(qvel_to_v < 0):
        raise RuntimeError("Pinocchio's model does not cover every MuJoCo joint")
    return Mapping(qpos_to_q, qvel_to_v)


def mujoco_hard_acceleration(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The exact constrained acceleration from MuJoCo's own M, bias, applied forces and
    loop Jacobians at the state in ``data`` (after ``mj_forward``), shape (nv,)."""
    nv = model.nv
    M = np.zeros((nv, nv))
    mujoco.mj_fullM(model, data, M)
    tau = data.qfrc_actuator + data.qfrc_passive - data.qfrc_bias
    rows, drift = [], []
    jp, jr = np.zeros((3, nv)), np.zeros((3, nv))
    for e in range(model.neq):
        if model.eq_type[e] != mujoco.mjtEq.mjEQ_CONNECT or model.eq_objtype[e] != mujoco.mjtObj.mjOBJ_SITE:
            raise RuntimeError("only site-to-site connect constraints are supported")
        J, Jdot_qd = np.zeros((3, nv)), np.zeros(3)
        for site, sign in ((model.eq_obj1id[e], 1.0), (model.eq_obj2id[e], -1.0)):
            body = model.site_bodyid[site]
            point = data.site_xpos[site]
            mujoco.mj_jac(model, data, jp, jr, point, body)
            J += sign * jp
            mujoco.mj_jacDot(model, data, jp, jr, point, body)
            Jdot_qd += sign * (jp @ data.qvel)
        rows.append(J)
        drift.append(Jdot_qd)
    J, drift = np.vstack(rows), np.concatenate(drift)
    U, s, _ = np.linalg.svd(J, full_matrices=False)
    keep = s > 1e-10 * s[0]
    Jk, dk = U[:, keep].T @ J, U[:, keep].T @ drift
    k = Jk.shape[0]
    K = np.zeros((nv + k, nv + k))
    K[:nv, :nv], K[:nv, nv:], K[nv:, :nv] = M, Jk.T, Jk
    return np.linalg.solve(K, np.concatenate([tau, -dk]))[:nv]


class Result(NamedTuple):
    """Pinocchio against MuJoCo at n closed states.

    Attributes:
        mechanism: ``planar`` or ``spatial``.
        n: the number of states.
        max_rel: max over the states of max |q̈_pin − q̈_mj| / max |q̈_mj| (MuJoCo made hard).
        median_rel: the median of that ratio.
        soft_max_rel: the same for MuJoCo's own soft ``qacc`` against its hard one (the
            softness of its loop closures; informational).
        analytic_max_rel: Pinocchio's platform acceleration (θ̈, or the body-frame ω̇)
            against the analytic model's, max difference over the largest of the
            analytic values (the analytic model shares nothing with either MJCF reader).
        max_gap: the largest loop gap of the states [m].
    """

    mechanism: str
    n: int
    max_rel: float
    median_rel: float
    soft_max_rel: float
    analytic_max_rel: float
    max_gap: float


def _planar_states(model, n, rng):
    from . import kinematics
    from .params import PAPER

    theta = np.radians(rng.uniform(-25.0, 25.0, n))
    k = kinematics.evaluate(theta, PAPER)
    w = rng.uniform(-20.0, 20.0, n)
    out = []
    for i in range(n):
        qpos, qvel = np.zeros(model.nq), np.zeros(model.nv)
        for name, q, v in (("column_pivot", theta[i], w[i]), ("motor_pivot", k.alpha[i], k.dalpha[i] * w[i]),
                           ("shaft_slide", k.S[i], k.dS[i] * w[i])):
            qpos[model.joint(name).qposadr[0]], qvel[model.joint(name).dofadr[0]] = q, v
        out.append((qpos, qvel, rng.uniform(-0.5, 0.5, model.nu)))
    return out


def _spatial_states(model, n, rng):
    from .spatial import kinematics as kin, rotations as rot
    from .spatial.params import SPATIAL

    tilt = np.radians(25.0) * np.sqrt(rng.uniform(0, 1, n))
    Rs = rot.tilted(tilt, rng.uniform(0, 2 * math.pi, n), np.radians(rng.uniform(-30.0, 30.0, n)))
    out = []
    for R in Rs:
        w_body = rng.uniform(-5.0, 5.0, 3)
        q = kin.inverse(R, SPATIAL)
        dq = kin.leg_jacobian(R, SPATIAL) @ (R @ w_body)  # (leg, coordinate)
        qpos, qvel = np.zeros(model.nq), np.zeros(model.nv)
        ball = model.joint("column_ball")
        qpos[ball.qposadr[0]:ball.qposadr[0] + 4] = rot.matrix_to_quat(R)
        qvel[ball.dofadr[0]:ball.dofadr[0] + 3] = w_body
        for i in range(kin.N_LEGS):
            for c, joint in enumerate(("pan", "tilt", "slide")):
                jt = model.joint(f"{joint}_{i}")
                qpos[jt.qposadr[0]] = (q.pan, q.alpha, q.S)[c][i]
                qvel[jt.dofadr[0]] = dq[i, c]
        out.append((qpos, qvel, rng.uniform(-0.5, 0.5, model.nu)))
    return out


def compare(mechanism: str, n: int = N_STATES, seed: int = 0) -> Result:
    """Pinocchio's and MuJoCo's accelerations at n random closed states of a mechanism.

    Planar: θ in ±25°, θ̇ in ±20 rad/s, F in ±0.5 N. Spatial: tilt ≤ 25° in any
    direction, |yaw| ≤ 30°, each body-axis rate in ±5 rad/s, each F_i in ±0.5 N.
    """
    pin = require_pinocchio()
    if mechanism == "planar":
        from .mjcf import MECHANISM_XML
        states_of, analytic_of, platform = _planar_states, _planar_analytic, "column_pivot"
    elif mechanism == "spatial":
        from .spatial.mjcf import MECHANISM_XML
        states_of, analytic_of, platform = _spatial_states, _spatial_analytic, "column_ball"
    else:
        raise InputError(f"unknown mechanism {mechanism!r} (planar or spatial)")
    model = mujoco.MjModel.from_xml_path(str(MECHANISM_XML))
    data = mujoco.MjData(model)
    pmodel, constraints = pin.buildModelAndLegacyConstraintsFromMJCF(str(MECHANISM_XML))
    pdata = pmodel.createData()
    cdatas = pin.StdVec_RigidConstraintData()
    for c in constraints:
        cdatas.append(c.createData())
    pin.initConstraintDynamics(pmodel, pdata, constraints, cdatas)
    settings = pin.ProximalSettings(1e-14, 1e-12, 50)
    mp = joint_mapping(model, pmodel)
    rng = np.random.default_rng(seed)
    rel, soft, gap = [], [], 0.0
    jp = model.joint(platform)
    cols = slice(jp.dofadr[0], jp.dofadr[0] + (3 if mechanism == "spatial" else 1))
    an_diff, an_scale = 0.0, 0.0
    for qpos, qvel, ctrl in states_of(model, n, rng):
        data.qpos[:], data.qvel[:], data.ctrl[:] = qpos, qvel, ctrl
        mujoco.mj_forward(model, data)
        gap = max(gap, max(float(np.linalg.norm(data.sensor(s).data)) for s in _gap_sensors(model)))
        hard = mujoco_hard_acceleration(model, data)
        q, v, tau = np.zeros(pmodel.nq), np.zeros(pmodel.nv), np.zeros(pmodel.nv)
        q[mp.qpos_to_q], v[mp.qvel_to_v] = qpos, qvel
        tau[mp.qvel_to_v] = data.qfrc_actuator + data.qfrc_passive
        a = pin.constraintDynamics(pmodel, pdata, q, v, tau, constraints, cdatas, settings)[mp.qvel_to_v]
        scale = np.max(np.abs(hard))
        rel.append(float(np.max(np.abs(a - hard)) / scale))
        soft.append(float(np.max(np.abs(data.qacc - hard)) / scale))
        an = analytic_of(qpos[model.joint(platform).qposadr[0]:], qvel[cols], ctrl)
        an_diff = max(an_diff, float(np.max(np.abs(a[cols] - an))))
        an_scale = max(an_scale, float(np.max(np.abs(an))))
    return Result(mechanism, n, max(rel), float(np.median(rel)), max(soft), an_diff / an_scale, gap)


def _planar_analytic(qpos_from_platform, w, F) -> np.ndarray:
    from . import analytic

    return np.atleast_1d(analytic.rhs(0.0, [qpos_from_platform[0], w[0]], analytic.Model(), float(F[0]))[1])


def _spatial_analytic(qpos_from_platform, w, F) -> np.ndarray:
    from .spatial import analytic, rotations

    R = rotations.quat_to_matrix(qpos_from_platform[:4])
    return analytic.angular_acceleration(R, w, F)


def _gap_sensors(model) -> list[str]:
    return [model.sensor(i).name for i in range(model.nsensor) if model.sensor(i).name.startswith("loop_gap")]


def main(argv: list[str] | None = None) -> int:
    """``python -m platform_sim.crosscheck``: prints both mechanisms' figures (the quoted ones:
    ``python validation/quotes.py collect crosscheck``)."""
    import argparse

    argparse.ArgumentParser(description="Pinocchio against MuJoCo and the analytic models").parse_args(argv)
    for r in (compare(name) for name in ("planar", "spatial")):
        print(f"{r.mechanism}: {r.n} closed states; Pinocchio against MuJoCo (loops made hard): max {r.max_rel:.1e}, "
              f"median {r.median_rel:.1e} relative; against the analytic model: {r.analytic_max_rel:.1e}; "
              f"MuJoCo's soft qacc against its hard one: {r.soft_max_rel:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
