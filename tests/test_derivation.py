"""The symbolic derivation (analytic/derive.py) against the hand-written analytic model.

The derivation starts from the centres of mass and the loop closure and shares no code
with platform_sim.analytic; agreement to 1e-10 over ±25° therefore checks the package's
M, M', ∂U/∂θ, c_eff, S' and θ̈ (and the paper slips of docs/conventions.md §3 they avoid).
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sp = pytest.importorskip(
    "sympy", reason="sympy (the 'derive' extra: pip install -e '.[derive]') is needed for the symbolic derivation"
)

from platform_sim import PAPER, analytic, kinematics, reference  # noqa: E402
from platform_sim.analytic import Payload  # noqa: E402
from platform_sim.linearize import linearize  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
N_POINTS = 2000
RTOL = 1e-10
"""Agreement required: |derived − package| ≤ RTOL · max |package| over the sample (the
scale is the sample's largest value because ∂U/∂θ and θ̈ cross zero in ±25°)."""


def _load_derive():
    spec = importlib.util.spec_from_file_location("platform_sim_derive", ROOT / "analytic" / "derive.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


derive = _load_derive()


@pytest.fixture(scope="module")
def num():
    return derive.Numeric(derive.derive())


@pytest.fixture(scope="module")
def points():
    """2000 random (θ, θ̇, F): θ in ±25° [rad], θ̇ in ±20 rad/s, F in ±0.5 N."""
    return derive.sample(N_POINTS)


MODELS = {
    "three_body_exact": analytic.Model(),
    "three_body_paper_c2": analytic.Model(c2="paper"),
    "three_body_eq44_printed": analytic.Model(eq44_sign=-1),
    "one_body_exact": analytic.Model(bodies=1),
    "one_body_paper_c2": analytic.Model(bodies=1, c2="paper"),
    "payload_and_tilt": analytic.Model(payloads=(Payload(0.015, 0.012, 0.005),), base_tilt=0.05),
    "no_gravity_no_friction": analytic.Model(params=PAPER.without_friction().without_gravity()),
}


def _close(derived, package) -> float:
    package = np.broadcast_to(np.asarray(package, dtype=float), np.shape(derived))
    scale = np.max(np.abs(package))
    err = np.max(np.abs(derived - package))
    return float(err / scale) if scale > 0 else float(err)


@pytest.mark.parametrize("name", MODELS)
def test_terms_match_the_package(num, points, name):
    """M, M', ∂U/∂θ, c_eff, S' from the derivation equal analytic.terms to 1e-10."""
    model = MODELS[name]
    theta, dtheta, F = points
    vals = derive.param_values(model.effective_params, beta=model.base_tilt,
                               payload=model.payloads[0] if model.payloads else None)
    der = num.terms(theta, vals, dtheta=dtheta, F=F, sign=model.eq44_sign, c2=model.c2)
    pkg = analytic.terms(theta, model)
    errs = {k: _close(der[k], getattr(pkg, k)) for k in ("M", "dM", "dU", "c_eff", "Q_per_F")}
    assert max(errs.values()) <= RTOL, errs


@pytest.mark.parametrize("name", MODELS)
def test_acceleration_matches_the_package(num, points, name):
    """θ̈ of analytic.rhs equals the reduced Lagrange equation and the three-coordinate
    equations with loop-closure multipliers, to 1e-10, at 2000 random states."""
    model = MODELS[name]
    theta, dtheta, F = points
    vals = derive.param_values(model.effective_params, beta=model.base_tilt,
                               payload=model.payloads[0] if model.payloads else None)
    pkg = np.array([analytic.rhs(0.0, [t, w], model, f)[1] for t, w, f in zip(theta, dtheta, F)])
    reduced = num.terms(theta, vals, dtheta=dtheta, F=F, sign=model.eq44_sign, c2=model.c2)["ddtheta"]
    full = num.ddtheta_multipliers(theta, dtheta, F, vals, sign=model.eq44_sign, c2=model.c2)
    assert _close(reduced, pkg) <= RTOL
    assert _close(full, pkg) <= RTOL


def test_kinematics_match_the_package(num, points):
    """α, S from eqs. (9)-(11) and α', S', α'', S'' by implicit differentiation equal
    kinematics.evaluate (closed-form derivatives written by hand) to 1e-10."""
    theta = points[0]
    kin = num.kinematics(theta, derive.param_values(PAPER))
    ref = kinematics.evaluate(theta, PAPER)
    pairs = (("alpha", "alpha"), ("S", "S"), ("a1", "dalpha"), ("s1", "dS"), ("a2", "ddalpha"), ("s2", "ddS"))
    for mine, theirs in pairs:
        assert _close(kin[mine], getattr(ref, theirs)) <= RTOL, mine


def test_conventions_reference_values(num):
    """docs/conventions.md §4: S(0), α(0), α'(0), S'(0) and M at −13°, 0°, 13° to their 7 digits."""
    vals = derive.param_values(PAPER)
    k0 = num.kinematics(0.0, vals)
    got = {"S(0)": float(k0["S"]) * 1e3, "alpha(0)": math.degrees(float(k0["alpha"])),
           "dalpha/dtheta(0)": float(k0["a1"]), "dS/dtheta(0)": float(k0["s1"]) * 1e3}
    M = num.terms(np.radians(list(reference.INERTIA_ANGLES_DEG.values())), vals)["M"]
    got.update(zip(reference.INERTIA_ANGLES_DEG, M))
    for key, value in got.items():
        assert value == pytest.approx(reference.STATIC[key].value, abs=reference.STATIC[key].tol), key


def test_eq44_sign_is_the_only_difference_from_eq50():
    """K from the CoM positions − K of eq. (50) as printed = 2 m_sh c α̇ Ṡ exactly, so that
    M(+) − M(eq. 44) = 4 m_sh c α' S' (docs/conventions.md §3.2)."""
    dv = derive.derive()
    s = dv.sym
    K_pos = dv.K[1].subs(s["m_l"], 0)
    assert sp.simplify(K_pos - dv.K[-1] - 2 * s["m_sh"] * s["c"] * s["dalpha"] * s["dS"]) == 0
    dM = sp.trigsimp(sp.expand(dv.M[1].subs(s["m_l"], 0) - dv.M[-1]))
    assert sp.simplify(dM - 4 * s["m_sh"] * s["c"] * s["a1"] * s["s1"]) == 0


def test_shaft_mass_on_the_pin_moves_with_the_pin(num):
    """With S0 = 0 the shaft's mass point is B, whose speed is b θ̇: the + sign gives it
    to 1e-12 at every θ of a ±25° grid, eq. (44)'s − sign misses it by over 30 %."""
    dv = derive.derive()
    s = dv.sym
    v = dv.positions["P"].subs(s["S0"], 0).jacobian(dv.q) * dv.qd
    plus = (v.T * v)[0, 0]
    minus = (s["c"] * s["dalpha"] - s["dS"]) ** 2 + s["S"] ** 2 * s["dalpha"] ** 2
    grid = np.radians(np.linspace(-25, 25, 201))
    vals = derive.param_values(PAPER)
    ratio_plus = num.at(plus / (s["b"] * s["dtheta"]) ** 2, grid, vals, dtheta=1.0)
    ratio_minus = num.at(minus / (s["b"] * s["dtheta"]) ** 2, grid, vals, dtheta=1.0)
    np.testing.assert_allclose(ratio_plus, 1.0, rtol=0, atol=1e-12)
    assert np.min(np.abs(ratio_minus - 1.0)) > 0.3


def test_one_body_is_three_body_without_motor_and_shaft_masses():
    """m_m = J_m22 = m_sh = J_sh22 = 0 turns the three-body equation into eq. (26)."""
    dv = derive.derive()
    s = dv.sym
    zero = {s[n]: 0 for n in ("m_m", "J_m22", "m_sh", "J_sh22", "m_l")}
    assert sp.simplify(dv.M[1].subs(zero) - s["J_p22"]) == 0
    assert dv.dM[1].subs(zero) == 0
    assert sp.simplify(dv.dU.subs(zero)) == 0
    w = s["dtheta"]
    damping = s["c3"] * w + (s["c1"] * s["a1"] * w + s["c2"] * s["a1"] * w) * s["a1"] + s["c4"] * s["s1"] * w * s["s1"]
    eq26 = (s["F"] * s["s1"] - damping) / s["J_p22"]
    assert sp.simplify(dv.ddtheta[(1, "paper")].subs(zero) - eq26) == 0


def test_closed_form_is_eqs_9_to_12():
    """The loop equations solved here give eqs. (9)-(11), and the implicit α', S' solve eq. (12)."""
    dv = derive.derive()
    s = dv.sym
    th, al, S, a, b, c, d, e = (s[n] for n in ("theta", "alpha", "S", "a", "b", "c", "d", "e"))
    A_, B_, C_ = e**2 - c**2 + (a - d) ** 2 + b**2, 2 * e * b, 2 * b * (a - d)
    assert sp.simplify(dv.S_closed**2 - (A_ - B_ * sp.cos(th) + C_ * sp.sin(th))) == 0
    sin10 = (-S * b * sp.cos(th) + a * c + b * c * sp.sin(th) + S * e - d * c) / (S**2 + c**2)
    cos11 = (b * c * sp.cos(th) + a * S + b * S * sp.sin(th) - e * c - d * S) / (S**2 + c**2)
    assert sp.simplify(dv.sin_alpha - sin10) == 0 and sp.simplify(dv.cos_alpha - cos11) == 0
    M12 = sp.Matrix([[c * sp.sin(al) + S * sp.cos(al), sp.sin(al)], [c * sp.cos(al) - S * sp.sin(al), sp.cos(al)]])
    r12 = M12 * sp.Matrix([dv.kin["a1"], dv.kin["s1"]]) - sp.Matrix([b * sp.sin(th), b * sp.cos(th)])
    assert list(sp.simplify(r12)) == [0, 0]


@pytest.mark.parametrize("name", ["three_body_exact", "payload_and_tilt", "one_body_exact"])
def test_linearization_stiffness_matches_the_derivation(num, name):
    """linearize's F* = ∂U/∂θ / S' and k = ∂²U/∂θ² − S'' F* (hand-written second
    derivatives) equal the derivation's at 25 angles in ±25°, to 1e-10."""
    model = MODELS[name]
    vals = derive.param_values(model.effective_params, beta=model.base_tilt,
                               payload=model.payloads[0] if model.payloads else None)
    grid = np.radians(np.linspace(-25, 25, 25))
    der = num.terms(grid, vals)
    F_der = der["dU"] / der["Q_per_F"]
    k_der = der["ddU"] - der["kin"]["s2"] * F_der
    lin = [linearize(t, model) for t in grid]
    assert _close(np.array([x.F_star for x in lin]), F_der) <= RTOL
    assert _close(np.array([x.stiffness for x in lin]), k_der) <= RTOL


