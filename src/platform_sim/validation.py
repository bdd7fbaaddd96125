"""The cross-validation of paper §5 with MuJoCo in place of SimMechanics.

:func:`run` executes every standard experiment (docs/conventions.md §5) on the MuJoCo model and on
the analytic three-body model, the kinematic sweep, the reference values of docs/conventions.md
§4 and the energy checks, and returns a :class:`Report` that ``platform-sim validate``
writes out. Informational rows measure the paper's own approximations (one-body model,
eq. (22)'s c2 α̇, eq. (44)'s sign); they never fail.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import mujoco
import numpy as np

from . import analytic, experiments, kinematics, mjcf, reference
from .experiments import Experiment
from .params import PAPER, Params

DYNAMIC_TOL_DEG = 1e-4
"""MuJoCo against analytic three-body, max |Δθ| (issue 2, item 7) [°]."""
KIN_S_TOL = 1e-6
"""Kinematic sweep, max |ΔS| [m]."""
KIN_ALPHA_TOL_DEG = 1e-4
"""Kinematic sweep, max |Δα| [°]."""
ENERGY_DRIFT_TOL = 1e-8
"""Analytic model, damping and force off: max |E − E0| / max kinetic energy over 0.3 s."""
ENERGY_T_END = 0.3


def static_quantities(p: Params = PAPER) -> dict[str, float]:
    """The quantities of :data:`reference.STATIC` computed from the closed-form
    kinematics and the analytic three-body model, in the units printed there."""
    k0 = kinematics.evaluate(0.0, p)
    out = {
        "S(0)": float(k0.S) * 1e3,
        "alpha(0)": math.degrees(float(k0.alpha)),
        "dalpha/dtheta(0)": float(k0.dalpha),
        "dS/dtheta(0)": float(k0.dS) * 1e3,
    }
    for key, theta_deg in reference.INERTIA_ANGLES_DEG.items():
        out[key] = float(analytic.terms(math.radians(theta_deg), analytic.Model(p)).M)
    return out


def reference_run(row: reference.RunValue, p: Params = PAPER) -> float:
    """θ(t) [°] of a :data:`reference.RUNS` row on the analytic three-body model."""
    exp = experiments.standard(row.experiment)
    tr = analytic.simulate(experiments.analytic_model(exp, p), exp.theta0, exp.force, t_eval=[row.t])
    return math.degrees(float(tr.theta[0]))


@dataclass
class Comparison:
    """Two θ(t) traces on the same time grid and their deviation.

    Attributes:
        name: row name in metrics.json.
        description: what is compared with what.
        t: times [s], shape (n,).
        theta_a, theta_b: the two traces [rad] (a = MuJoCo for agreement rows).
        tolerance_deg: max |θ_a − θ_b| allowed [°]; None for informational rows.
        label_a, label_b: legend labels.
    """

    name: str
    description: str
    t: np.ndarray
    theta_a: np.ndarray
    theta_b: np.ndarray
    tolerance_deg: float | None
    label_a: str = "MuJoCo"
    label_b: str = "analytic three-body"

    @property
    def dev_deg(self) -> np.ndarray:
        return np.degrees(self.theta_a - self.theta_b)

    @property
    def max_abs_dev_deg(self) -> float:
        return float(np.max(np.abs(self.dev_deg)))

    @property
    def rms_dev_deg(self) -> float:
        return float(np.sqrt(np.mean(self.dev_deg**2)))

    @property
    def passed(self) -> bool | None:
        if self.tolerance_deg is None:
            return None
        return bool(self.max_abs_dev_deg <= self.tolerance_deg)

    def row(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "max_abs_dev_deg": self.max_abs_dev_deg,
            "rms_dev_deg": self.rms_dev_deg,
            "tolerance_deg": self.tolerance_deg,
            "pass": self.passed,
            "samples": int(len(self.t)),
            "t_end_s": float(self.t[-1]),
        }


@dataclass
class KinematicSweep:
    """S(θ), α(θ) over ±13° from the closed form and from MuJoCo's own loop assembly.

    Attributes:
        theta: [rad], shape (n,).  S_closed, S_mujoco: [m].  alpha_closed, alpha_mujoco: [rad].
        residual_closed: max |loop residual| of the closed form [m].
    """

    theta: np.ndarray
    S_closed: np.ndarray
    S_mujoco: np.ndarray
    alpha_closed: np.ndarray
    alpha_mujoco: np.ndarray
    residual_closed: float

    @property
    def max_dev_S(self) -> float:
        return float(np.max(np.abs(self.S_mujoco - self.S_closed)))

    @property
    def max_dev_alpha_deg(self) -> float:
        return float(np.degrees(np.max(np.abs(self.alpha_mujoco - self.alpha_closed))))

    @property
    def passed(self) -> bool:
        return self.max_dev_S <= KIN_S_TOL and self.max_dev_alpha_deg <= KIN_ALPHA_TOL_DEG

    def row(self) -> dict:
        dev = np.degrees(self.alpha_mujoco - self.alpha_closed)
        return {
            "name": "kinematics",
            "description": "alpha(theta) and S(theta) over +-13 deg: MuJoCo loop assembly against the closed form",
            "max_abs_dev_deg": self.max_dev_alpha_deg,
            "rms_dev_deg": float(np.sqrt(np.mean(dev**2))),
            "tolerance_deg": KIN_ALPHA_TOL_DEG,
            "max_abs_dev_S_m": self.max_dev_S,
            "tolerance_S_m": KIN_S_TOL,
            "pass": self.passed,
            "samples": int(len(self.theta)),
        }


@dataclass
class Report:
    """Everything ``validate`` measured."""

    comparisons: list[Comparison]
    informational: list[Comparison]
    kinematics: KinematicSweep
    references: list[dict]
    energy: dict
    traces: dict = field(default_factory=dict)
    elapsed_s: float = 0.0

    @property
    def passed(self) -> bool:
        return (
            all(c.passed for c in self.comparisons)
            and self.kinematics.passed
            and all(r["pass"] for r in self.references)
            and self.energy["analytic"]["pass"]
        )

    def metrics(self) -> dict:
        """The metrics.json document (docs/conventions.md §8), with extra sections."""
        return {
            "pass": self.passed,
            "experiments": [self.kinematics.row()] + [c.row() for c in self.comparisons],
            "informational": [c.row() for c in self.informational],
            "reference_values": self.references,
            "energy": self.energy,
            "elapsed_s": self.elapsed_s,
        }


def mujoco_loop_assembly(model: mujoco.MjModel, theta: float, guess: tuple[float, float]) -> tuple[float, float]:
    """Closes the MuJoCo loop at θ by Newton's method on MuJoCo's own geometry.

    Unknowns are (α, S); the residual is the ``loop_gap`` sensor (x and z: the loop is
    planar), and the Jacobian comes from ``mj_jacSite``. This uses none of the closed
    form, so it checks it.

    Returns:
        (α [rad], S [m]).
    """
    data = mujoco.MjData(model)
    data.joint("column_pivot").qpos = theta
    x = np.array(guess, dtype=float)
    tip, pin = model.site("shaft_tip").id, model.site("platform_pin").id
    cols = [model.joint(j).dofadr[0] for j in ("motor_pivot", "shaft_slide")]
    jt, jp = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for _ in range(50):
        data.joint("motor_pivot").qpos, data.joint("shaft_slide").qpos = x
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        gap = (data.site_xpos[tip] - data.site_xpos[pin])[[0, 2]]
        if np.max(np.abs(gap)) < 1e-15:
            break
        mujoco.mj_jacSite(model, data, jt, None, tip)
        mujoco.mj_jacSite(model, data, jp, None, pin)
        J = (jt - jp)[[0, 2]][:, cols]
        x = x - np.linalg.solve(J, gap)
    return float(x[0]), float(x[1])


def kinematic_sweep(p: Params = PAPER, n: int = 53) -> KinematicSweep:
    """The kinematic experiment: θ over ±13° (paper Fig. 2)."""
    model = mjcf.build_model(p)
    theta = np.radians(np.linspace(-13.0, 13.0, n))
    kin = kinematics.evaluate(theta, p)
    guess = (float(kinematics.evaluate(0.0, p).alpha), kinematics.rest_length(p))
    alpha_mj, S_mj = np.empty(n), np.empty(n)
    for i, th in enumerate(theta):
        alpha_mj[i], S_mj[i] = guess = mujoco_loop_assembly(model, float(th), guess)
    residual = float(np.max(np.abs(kinematics.loop_residual(theta, kin.alpha, kin.S, p))))
    return KinematicSweep(theta, kin.S, S_mj, kin.alpha, alpha_mj, residual)


def reference_checks(p: Params = PAPER) -> list[dict]:
    """The analytic model against the reference values (docs/conventions.md §4)."""
    rows = []
    got = static_quantities(p)
    for key, ref in reference.STATIC.items():
        label = key if ref.unit == "-" else f"{key} [{ref.unit}]"
        rows.append(_reference_row(label, ref.value, got[key], ref.tol))
    for row in reference.RUNS:
        rows.append(_reference_row(row.label + " [deg]", row.theta_deg, reference_run(row, p), reference.RUN_TOL_DEG))
    return rows


def _reference_row(label: str, expected: float, got: float, tol: float) -> dict:
    err = abs(got - expected)
    return {"quantity": label, "expected": expected, "got": got, "abs_error": err, "tolerance": tol,
            "pass": bool(err <= tol)}


def energy_checks(p: Params = PAPER, traces: dict | None = None) -> dict:
    """Energy drift with damping and force off, from rest at −13°, over 0.3 s.

    The drift is max |E(t) − E(0)| divided by the largest kinetic energy of the run (the
    energy exchanged), so that the arbitrary zero of potential energy does not enter.
    """
    exp = Experiment("energy", -reference.THETA_LIMIT, 0.0, friction=False, t_end=ENERGY_T_END)
    mj = experiments.run_mujoco(exp, p)
    model = experiments.analytic_model(exp, p)
    tr = analytic.simulate(model, exp.theta0, 0.0, t_end=ENERGY_T_END, t_eval=mj.t)
    y = np.stack([tr.theta, tr.dtheta], -1)
    e_an = analytic.energy(y, model)
    ke_an = 0.5 * analytic.terms(tr.theta, model).M * tr.dtheta**2
    drift_an = float(np.max(np.abs(e_an - e_an[0])) / np.max(ke_an))
    e_mj = mj.extra["energy"]
    ke_mj = float(np.max(0.5 * analytic.terms(mj.theta, model).M * mj.dtheta**2))
    drift_mj = float(np.max(np.abs(e_mj - e_mj[0])) / ke_mj)
    if traces is not None:
        traces["energy"] = {"t": mj.t, "analytic": e_an, "mujoco": e_mj}
    return {
        "description": "damping and force off, gravity on, from rest at -13 deg over 0.3 s; "
        "drift = max|E - E0| / max kinetic energy",
        "analytic": {"relative_drift": drift_an, "tolerance": ENERGY_DRIFT_TOL, "pass": drift_an <= ENERGY_DRIFT_TOL},
        "mujoco": {"relative_drift": drift_mj, "informational": True},
        "max_kinetic_energy_J": float(np.max(ke_an)),
    }


def _compare(exp: Experiment, p: Params, traces: dict) -> Comparison:
    mj = experiments.run_mujoco(exp, p)
    an = experiments.run_analytic(exp, mj.t, p)
    n = len(an.t)
    traces[exp.name] = {"mujoco": mj, "analytic": an}
    desc = f"theta0 {math.degrees(exp.theta0):+.0f} deg, F {_force_str(exp.force)}, " \
           f"gravity {'on' if exp.gravity else 'off'}, friction {'on' if exp.friction else 'off'}"
    if exp.payloads:
        desc += ", load " + " + ".join(f"{pl.mass * 1e3:g} g at ({pl.x * 1e3:g}, {pl.y * 1e3:g}) mm" for pl in exp.payloads)
    return Comparison(exp.name, desc, mj.t[:n], mj.theta[:n], an.theta, DYNAMIC_TOL_DEG)


def _force_str(force) -> str:
    return f"{force:+g} N" if not callable(force) else "profile"


def approximations(p: Params, traces: dict) -> list[Comparison]:
    """Informational rows: how much each of the paper's approximations matters.

    Each row compares the analytic three-body model (exact) with the approximate model on
    the same grid: one-body (Fig. 7, push/pull, gravity on, friction off), c2 α̇ of
    eq. (22) (friction on), and the printed sign of eq. (44).
    """
    rows = []
    cases = [
        ("one_vs_three_body_push", "push_gravity_nofriction", dict(bodies=1), "analytic one-body"),
        ("one_vs_three_body_pull", "pull_gravity_nofriction", dict(bodies=1), "analytic one-body"),
        ("paper_c2_vs_exact_push", "push_gravity_friction", dict(c2="paper"), "analytic, paper c2"),
        ("paper_c2_vs_exact_pull", "pull_gravity_friction", dict(c2="paper"), "analytic, paper c2"),
        ("eq44_sign_push", "push_gravity_nofriction", dict(eq44_sign=-1), "analytic, eq. (44) as printed"),
        ("eq44_sign_pull", "pull_gravity_nofriction", dict(eq44_sign=-1), "analytic, eq. (44) as printed"),
    ]
    for name, exp_name, kw, label in cases:
        exact = traces[exp_name]["analytic"]
        approx = experiments.run_analytic(experiments.standard(exp_name), exact.t, p, **kw)
        n = min(len(exact.t), len(approx.t))
        rows.append(Comparison(name, f"{label} against exact analytic three-body, {exp_name}",
                               exact.t[:n], approx.theta[:n], exact.theta[:n], None,
                               label_a=label, label_b="analytic three-body"))
    return rows


def run(p: Params = PAPER, progress: Callable[[str], None] | None = None) -> Report:
    """Runs the whole cross-validation.

    Args:
        p: the parameters.
        progress: called with one line before each step (``validate`` prints them).
    """
    say = progress or (lambda line: None)
    start = time.perf_counter()
    traces: dict = {}
    standard = experiments.standard_experiments()
    comparisons = []
    for k, exp in enumerate(standard, 1):
        say(f"experiment {k}/{len(standard)}: {exp.name}, MuJoCo and analytic")
        comparisons.append(_compare(exp, p, traces))
    say("the paper's approximations, the kinematic sweep, the reference values and the energy")
    report = Report(
        comparisons=comparisons,
        informational=approximations(p, traces),
        kinematics=kinematic_sweep(p),
        references=reference_checks(p),
        energy=energy_checks(p, traces),
        traces=traces,
    )
    report.elapsed_s = time.perf_counter() - start
    return report
