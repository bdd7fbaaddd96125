"""``validate --model spatial``: the spatial standard experiments on MuJoCo and the analytic model.

:func:`run` executes every experiment of docs/conventions.md §10 on both models and
compares roll, pitch and yaw sample by sample, checks the loop gaps, the 120° symmetry,
the energy balance with damping and force off, the kinematics (closed-form inverse
kinematics against MuJoCo's own loop closure, forward kinematics, J_S against finite
differences) and the figures §10 quotes. :mod:`.report` writes the result.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from . import analytic, experiments, mjcf, reference, stops
from . import kinematics as kin
from . import rotations as rot
from .experiments import Experiment, Trace
from .linearize import linearize
from .params import SPATIAL, SpatialParams

DYNAMIC_TOL_DEG = 1e-4
"""MuJoCo against the analytic model: max |Δroll|, |Δpitch|, |Δyaw| over a run [°]."""
LOOP_GAP_TOL = 1e-9
"""Largest loop gap over a MuJoCo run [m]."""
SYMMETRY_TOL_DEG = 1e-9
"""push_leg0 on leg 1 against push_leg0 turned by 120° about z: max rotation between them [°]."""
ENERGY_DRIFT_TOL = 1e-8
"""Analytic model, damping and force off: max |E − E0| / max kinetic energy."""
KIN_TOL = 1e-12
"""Closed-form inverse kinematics against MuJoCo's own loop closure [rad, m]."""
FK_TOL = 1e-11
"""Forward kinematics (Newton to 1e-14 m in the strokes) back to the orientation [rad]."""
JS_FD_TOL = 1e-7
"""J_S against central differences of the inverse kinematics, relative to max |J_S|."""


@dataclass
class Comparison:
    """One experiment on both models.

    Attributes:
        experiment: what was run.  mujoco, analytic: the two traces (same grid).
    """

    experiment: Experiment
    mujoco: Trace
    analytic: Trace

    @property
    def dev_deg(self) -> np.ndarray:
        """MuJoCo − analytic (roll, pitch, yaw) [°], shape (n, 3)."""
        n = len(self.analytic.t)
        d = self.mujoco.euler[:n] - self.analytic.euler
        return np.degrees((d + math.pi) % (2 * math.pi) - math.pi)

    @property
    def max_loop_gap(self) -> float:
        return float(np.max(self.mujoco.extra["loop_gap"]))

    @property
    def passed(self) -> bool:
        return bool(np.max(np.abs(self.dev_deg)) <= DYNAMIC_TOL_DEG and self.max_loop_gap <= LOOP_GAP_TOL)

    def row(self) -> dict:
        e, dev = self.experiment, self.dev_deg
        R0 = np.degrees([e.roll, e.pitch, e.yaw])
        forces = self.mujoco.extra["force"][0]
        out = {
            "name": e.name,
            "description": f"from rest at roll {R0[0]:g}, pitch {R0[1]:g}, yaw {R0[2]:g} deg; "
                           f"F = ({', '.join(f'{f:.6g}' for f in forces)}) N; "
                           f"{stops.describe(self.mujoco.stop, float(self.mujoco.t[-1]))}",
            "max_abs_dev_deg": float(np.max(np.abs(dev))),
            "rms_dev_deg": float(np.sqrt(np.mean(dev**2))),
            "tolerance_deg": DYNAMIC_TOL_DEG,
        }
        for k, axis in enumerate(("roll", "pitch", "yaw")):
            out[f"max_abs_dev_{axis}_deg"] = float(np.max(np.abs(dev[:, k])))
        out.update({
            "max_loop_gap_m": self.max_loop_gap, "loop_gap_tolerance_m": LOOP_GAP_TOL,
            "pass": self.passed, "samples": int(len(self.analytic.t)), "t_end_s": float(self.mujoco.t[-1]),
            "stop": self.mujoco.stop, "forces_n": [float(f) for f in forces],
        })
        return out


def angle_between(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """The rotation angle of Ra Rbᵀ [rad], shape (...,)."""
    rel = np.einsum("...ij,...kj->...ik", Ra, Rb)
    c = np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1.0, 1.0)
    # For tiny angles acos loses digits: use the skew part's norm there.
    s = 0.5 * np.linalg.norm(np.stack([rel[..., 2, 1] - rel[..., 1, 2], rel[..., 0, 2] - rel[..., 2, 0],
                                       rel[..., 1, 0] - rel[..., 0, 1]], -1), axis=-1)
    return np.arctan2(s, c)


def symmetry_check(sp: SpatialParams, base_run: Trace, model) -> dict:
    """push_leg0 with the leg index shifted by one against push_leg0 turned by 120° about z."""
    exp = experiments.standard("push_leg0")
    shifted = experiments.run_mujoco(exp.shifted(1), sp, model)
    Rz = rot.rot_z(2 * math.pi / 3)
    n = min(len(shifted.t), len(base_run.t))
    turned = Rz @ base_run.R[:n] @ Rz.T
    err = float(np.degrees(np.max(angle_between(shifted.R[:n], turned))))
    return {"description": "push_leg0 with the force on leg 1 against push_leg0 turned by 120 deg about z "
                           "(MuJoCo): max rotation between them", "max_deg": err, "tolerance_deg": SYMMETRY_TOL_DEG,
            "samples": n, "same_length": len(shifted.t) == len(base_run.t), "pass": bool(err <= SYMMETRY_TOL_DEG)}


def energy_check(sp: SpatialParams, traces: dict) -> dict:
    """Energy drift with damping and force off (gravity on) from rest at roll 7°, pitch 7°."""
    exp = Experiment("energy", roll=7 * math.pi / 180, pitch=7 * math.pi / 180, hold=False, friction=False)
    p = exp.params(sp)
    mj = experiments.run_mujoco(exp, sp)
    model = analytic.Model(p)
    # Every millisecond (the energy costs a mass matrix per sample).
    k = np.arange(0, len(mj.t), max(1, int(round(1e-3 / (mj.t[1] - mj.t[0])))))
    an = experiments.run_analytic(exp, mj.t[k], sp)
    U = analytic.potential(an.R, model)
    e_an = np.array([analytic.energy(R, w, model) for R, w in zip(an.R, an.omega)])
    ke_an = e_an - U
    e_mj = mj.extra["energy"][k][: len(an.t)]
    drift_an = float(np.max(np.abs(e_an - e_an[0])) / np.max(ke_an))
    drift_mj = float(np.max(np.abs(e_mj - e_mj[0])) / np.max(ke_an))
    traces["energy"] = {"t": an.t, "analytic": e_an - e_an[0], "mujoco": e_mj - e_mj[0]}
    return {
        "description": "damping and force off, gravity on, from rest at roll 7, pitch 7 deg; "
                       f"{stops.describe(mj.stop, float(mj.t[-1]))}; drift = max|E - E0| / max kinetic energy",
        "analytic": {"relative_drift": drift_an, "tolerance": ENERGY_DRIFT_TOL, "pass": drift_an <= ENERGY_DRIFT_TOL},
        "mujoco": {"relative_drift": drift_mj, "informational": True},
        "max_kinetic_energy_J": float(np.max(ke_an)),
    }


def workspace_orientations(n_tilt: int = 5, n_azimuth: int = 8, n_yaw: int = 5) -> np.ndarray:
    """A grid over tilt ≤ 13° (every direction) and |yaw| ≤ 10°, shape (m, 3, 3)."""
    T, Az, Y = np.meshgrid(np.linspace(0, kin.WORKSPACE_TILT, n_tilt),
                           np.linspace(0, 2 * math.pi, n_azimuth, endpoint=False),
                           np.linspace(-kin.WORKSPACE_YAW, kin.WORKSPACE_YAW, n_yaw), indexing="ij")
    return rot.tilted(T.ravel(), Az.ravel(), Y.ravel())


def mujoco_leg_closure(model: mujoco.MjModel, R: np.ndarray, guess: kin.LegCoordinates) -> np.ndarray:
    """The legs' (pan, α, S) that close MuJoCo's loops at R, by Newton on MuJoCo's own
    geometry (the ``loop_gap`` sensors' sites and ``mj_jacSite``), shape (3, 3): none of
    the closed form is used, so this checks it."""
    data = mujoco.MjData(model)
    data.joint("column_ball").qpos = rot.matrix_to_quat(R)
    x = np.stack(guess, -1).astype(float)  # (leg, coordinate)
    jt, jp = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for i in range(kin.N_LEGS):
        names = [f"{j}_{i}" for j in mjcf.LEG_JOINTS]
        cols = [model.joint(n).dofadr[0] for n in names]
        tip, pin = model.site(f"shaft_tip_{i}").id, model.site(f"platform_pin_{i}").id
        for _ in range(50):
            for n, v in zip(names, x[i]):
                data.joint(n).qpos = v
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            gap = data.site_xpos[tip] - data.site_xpos[pin]
            if np.max(np.abs(gap)) < 1e-16:
                break
            mujoco.mj_jacSite(model, data, jt, None, tip)
            mujoco.mj_jacSite(model, data, jp, None, pin)
            x[i] = x[i] - np.linalg.solve((jt - jp)[:, cols], gap)
    return x


def kinematics_check(sp: SpatialParams) -> dict:
    """Inverse kinematics against MuJoCo's loop closure, forward kinematics round trips
    and J_S against finite differences, over the workspace grid."""
    model = mjcf.build_model(sp)
    Rs = workspace_orientations()
    home = kin.inverse(np.eye(3), sp)
    ik_err, fk_err, fk_iter, js_err = 0.0, 0.0, 0, 0.0
    h = 1e-6
    for R in Rs:
        q = kin.inverse(R, sp)
        x = mujoco_leg_closure(model, R, home)
        ik_err = max(ik_err, float(np.max(np.abs(x - np.stack(q, -1)))))
        R_fk, it = kin.forward(q.S, sp)
        fk_err, fk_iter = max(fk_err, float(np.max(angle_between(R_fk, R)))), max(fk_iter, it)
        J = kin.actuator_jacobian(R, sp)
        fd = np.stack([(kin.inverse(rot.exp_map(e) @ R, sp).S - kin.inverse(rot.exp_map(-e) @ R, sp).S) / (2 * h)
                       for e in h * np.eye(3)], -1)
        js_err = max(js_err, float(np.max(np.abs(fd - J)) / np.max(np.abs(J))))
    passed = ik_err <= KIN_TOL and fk_err <= FK_TOL and js_err <= JS_FD_TOL
    return {
        "description": f"{len(Rs)} orientations over tilt <= 13 deg (8 directions) and |yaw| <= 10 deg",
        "orientations": len(Rs),
        "ik_vs_mujoco_closure_max": ik_err, "ik_tolerance": KIN_TOL,
        "fk_roundtrip_max_rad": fk_err, "fk_tolerance_rad": FK_TOL, "fk_max_newton_steps": fk_iter,
        "js_vs_finite_differences_rel": js_err, "js_tolerance_rel": JS_FD_TOL,
        "pass": bool(passed),
    }


def _ref_row(label: str, ref, got: float) -> dict:
    err = abs(got - ref.value)
    return {"quantity": label, "expected": ref.value, "got": got, "abs_error": err, "tolerance": ref.tol,
            "unit": ref.unit, "pass": bool(err <= ref.tol)}


def yaw_stop_grid(sp: SpatialParams, step_deg: float = 0.5) -> float:
    """The first pure yaw [°] on a grid of ``step_deg`` at which 1/cond(J_S) ≤ 0.02."""
    for y in np.arange(0.0, 90.0 + 1e-9, step_deg):
        if kin.inverse_condition(rot.rot_z(math.radians(y)), sp) <= stops.INV_COND_STOP:
            return float(y)
    return math.nan


def reference_checks(sp: SpatialParams) -> tuple[list[dict], dict]:
    """The figures of docs/conventions.md §10 recomputed (rows), and the linearization
    about home under the constant forces F* (yaw unstable, tilt stable)."""
    model = analytic.Model(sp)
    rows = [_ref_row("cond(J_S) at home", reference.COND_HOME, float(np.linalg.cond(kin.actuator_jacobian(np.eye(3), sp))))]
    for beta, ref in reference.WORST_INV_COND.items():
        worst, _ = kin.worst_inverse_condition(sp.replace(beta=math.radians(beta)))
        rows.append(_ref_row(f"worst 1/cond(J_S), tilt <= 13 deg, yaw within +-10 deg, beta = {beta:g} deg", ref, worst))
    rows.append(_ref_row("pure yaw where 1/cond(J_S) first falls to 0.02 (0.5 deg grid) [deg]",
                         reference.YAW_SINGULARITY_DEG, yaw_stop_grid(sp)))
    g = analytic.gravity_moment(np.eye(3), model)
    rows.append(_ref_row("gravity's yaw moment at home [N m]", reference.GRAVITY_YAW_MOMENT, float(g[2])))
    rows.append(_ref_row("F*, equal forces holding home [N]", reference.F_STAR, experiments.holding_force(sp)))
    ss = linearize(np.eye(3), model)
    stability = {
        "description": "the analytic model linearized about home under the constant forces F*",
        "yaw_eigenvalue_per_s": ss.yaw_rate, "tilt_max_real_part_per_s": ss.tilt_real_max,
        "eigenvalues": [[float(z.real), float(z.imag)] for z in ss.eigenvalues],
        "yaw_unstable": bool(ss.yaw_rate > 0), "tilt_stable": bool(ss.tilt_real_max < 0),
        "exact_yaw_singularity_deg": math.degrees(kin.yaw_singularity(sp)),
        "gravity_moment_at_home_Nm": [float(x) for x in g],
    }
    stability["pass"] = stability["yaw_unstable"] and stability["tilt_stable"]
    return rows, stability


@dataclass
class Report:
    """Everything ``validate --model spatial`` measured."""

    params: SpatialParams
    comparisons: list[Comparison]
    symmetry: dict
    energy: dict
    kinematics: dict
    references: list[dict]
    stability: dict
    traces: dict = field(default_factory=dict)
    elapsed_s: float = 0.0

    @property
    def passed(self) -> bool:
        return (all(c.passed for c in self.comparisons) and self.symmetry["pass"] and self.energy["analytic"]["pass"]
                and self.kinematics["pass"] and all(r["pass"] for r in self.references) and self.stability["pass"])

    def metrics(self) -> dict:
        return {
            "model": "spatial",
            "pass": self.passed,
            "experiments": [c.row() for c in self.comparisons],
            "symmetry": self.symmetry,
            "energy": self.energy,
            "kinematics": self.kinematics,
            "reference_values": self.references,
            "stability": self.stability,
            "timestep_s": self.traces.get("timestep"),
            "elapsed_s": self.elapsed_s,
        }


def run(sp: SpatialParams = SPATIAL) -> Report:
    """Runs the whole spatial cross-validation."""
    start = time.perf_counter()
    comparisons, models = [], {}
    for exp in experiments.standard_experiments():
        key = (exp.gravity, exp.friction)
        if key not in models:
            models[key] = experiments.build_mujoco(exp, sp)
        mj = experiments.run_mujoco(exp, sp, models[key])
        comparisons.append(Comparison(exp, mj, experiments.run_analytic(exp, mj.t, sp)))
    traces: dict = {"timestep": float(next(iter(models.values())).opt.timestep)}
    push = next(c for c in comparisons if c.experiment.name == "push_leg0")
    report = Report(
        params=sp, comparisons=comparisons,
        symmetry=symmetry_check(sp, push.mujoco, models[(True, True)]),
        energy=energy_check(sp, traces),
        kinematics=kinematics_check(sp),
        references=[], stability={}, traces=traces,
    )
    report.references, report.stability = reference_checks(sp)
    report.elapsed_s = time.perf_counter() - start
    return report

