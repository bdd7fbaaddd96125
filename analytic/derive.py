"""The platform's equation of motion derived symbolically from first principles (sympy).

Paper: Rohani et al. (2013), §2-4; geometry and notation: docs/conventions.md §1. Nothing here
is copied from :mod:`platform_sim.analytic`; the test ``tests/test_derivation.py``
compares the two.

The derivation (:func:`derive`) starts from the positions of the three centres of mass
in the generalized coordinates q = (θ, α, S):

    platform:    A = (0, a)                           (CoM at the column pivot)
    motor body:  C = D + c (cos α, sin α),  D = (e, d)
    shaft:       P = C + (S − S0) u,        u = (−sin α, cos α)
    payload:     L = A + R(θ) (x_l, y_l)    (an optional point mass on the platform)

and forms, with q̇ = (θ̇, α̇, Ṡ),

    K = ½ m_p |Ȧ|² + ½ J_p22 θ̇² + ½ m_m |Ċ|² + ½ J_m22 α̇² + ½ m_sh |Ṗ|² + ½ J_sh22 α̇²
        + ½ m_l |L̇|²                                                    (eq. 49)
    U = −Σ m g·r,  g = −g (sin β, cos β)   (β: base tilt; β = 0 is eq. 53)
    D = ½ c1 α̇² + ½ c2 ρ² + ½ c3 θ̇² + ½ c4 Ṡ²,  ρ = θ̇ − α̇ (exact) or α̇ (eq. 22)
    δW = F δS                                                            (eq. 16)

The loop closure B = C + S u (eqs. 1-4) makes α and S functions of θ. Their first and
second θ-derivatives come from implicit differentiation of the two loop equations; their
values from the closed form of eqs. (9)-(11), itself solved here from eqs. (3)-(4).
Eliminating α̇ = α' θ̇ and Ṡ = S' θ̇ gives K = ½ M(θ) θ̇², and the Lagrange equation
(eq. 56) in θ alone:

    M θ̈ + ½ M' θ̇² + ∂U/∂θ + c_eff θ̇ = S' F.

As an independent check of that reduction, :class:`Numeric` also solves the Lagrange
equations in all three coordinates with the loop closure enforced by multipliers.

Run ``python analytic/derive.py`` to print every number quoted in
``analytic/DERIVATION.md``. Importing this module does not import sympy; :func:`derive`
does (sympy is the ``derive`` extra).
"""

from __future__ import annotations

import functools
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

PARAM_NAMES = (
    "a", "b", "c", "d", "e", "m_p", "J_p22", "m_m", "J_m22", "m_sh", "J_sh22",
    "c1", "c2", "c3", "c4", "g",
)
"""The fields of :class:`platform_sim.params.Params`, in the order of the symbols."""
EXTRA_NAMES = ("S0", "beta", "m_l", "x_l", "y_l")
"""Further symbols: shaft rest length [m], base tilt [rad], payload mass [kg] and place [m]."""
ARG_NAMES = ("theta", "alpha", "S", "a1", "s1", "a2", "s2", "dtheta", "F")
"""The state-like arguments of every lambdified expression: θ, α, S, α', S', α'', S'', θ̇, F."""

SIGNS = (1, -1)
"""+1: the shaft speed from the CoM positions; −1: eq. (44)/(50) as printed."""
C2_VARIANTS = ("exact", "paper")


@dataclass
class Derivation:
    """The symbolic results (sympy expressions). See :func:`derive`.

    Attributes:
        sym: every symbol by name (ARG_NAMES, PARAM_NAMES, EXTRA_NAMES, and "dalpha",
            "dS", "ddtheta" for the full-coordinate velocities and the acceleration).
        q, qd: the coordinates (θ, α, S) and their rates (θ̇, α̇, Ṡ), sympy Matrices.
        positions: CoM positions (2-vectors) keyed "A", "C", "P", "L", plus "B".
        loop: the loop-closure residual B − (C + S u), zero on the mechanism (eqs. 3-4).
        S_closed, sin_alpha, cos_alpha: eqs. (9), (10), (11) in θ and the parameters.
        kin: α', S', α'', S'' in terms of (θ, α, S) by implicit differentiation.
        K: kinetic energy in (q, q̇), keyed by sign (+1 from the positions, −1 eq. (50)).
        U: potential energy in q.   D: Rayleigh function in (q, q̇), keyed by c2 variant.
        Qq: generalized forces of F in q, shape (3, 1).
        M, dM: generalized inertia and its θ-derivative, keyed by sign (ARG_NAMES form).
        dU, ddU: ∂U/∂θ and ∂²U/∂θ² (ARG_NAMES form).
        c_eff: keyed by c2 variant.  Q_per_F: generalized force per unit F.
        ddtheta: θ̈ from the reduced Lagrange equation, keyed by (sign, c2).
    """

    sym: dict
    q: Any
    qd: Any
    positions: dict
    loop: Any
    S_closed: Any
    sin_alpha: Any
    cos_alpha: Any
    kin: dict
    K: dict
    U: Any
    D: dict
    Qq: Any
    M: dict
    dM: dict
    dU: Any
    ddU: Any
    c_eff: dict
    Q_per_F: Any
    ddtheta: dict


def _solve_linear(sp, equations, unknowns) -> dict:
    """Solves equations linear in the unknowns exactly (Cramer's rule, no simplification)."""
    J = sp.Matrix([[sp.diff(eq, x) for x in unknowns] for eq in equations])
    rest = sp.Matrix([eq.subs({x: 0 for x in unknowns}) for eq in equations])
    return dict(zip(unknowns, J.LUsolve(-rest)))


@functools.lru_cache(maxsize=1)
def derive() -> Derivation:
    """Derives the equation of motion symbolically (a few seconds; cached)."""
    import sympy as sp

    sym = {n: sp.Symbol(n, real=True) for n in ARG_NAMES + PARAM_NAMES + EXTRA_NAMES}
    for n in ("dalpha", "dS", "ddtheta"):
        sym[n] = sp.Symbol(n, real=True)
    th, al, S, thd, F = (sym[n] for n in ("theta", "alpha", "S", "dtheta", "F"))
    ald, Sd = sym["dalpha"], sym["dS"]
    a, b, c, d, e = (sym[n] for n in "abcde")
    m_p, J_p, m_m, J_m, m_sh, J_sh = (sym[n] for n in ("m_p", "J_p22", "m_m", "J_m22", "m_sh", "J_sh22"))
    c1, c2, c3, c4, g = (sym[n] for n in ("c1", "c2", "c3", "c4", "g"))
    S0, beta, m_l, x_l, y_l = (sym[n] for n in EXTRA_NAMES)
    q = sp.Matrix([th, al, S])
    qd = sp.Matrix([thd, ald, Sd])

    # --- Geometry (docs/conventions.md §1, paper eq. 2) ---------------------------------------
    A = sp.Matrix([0, a])
    B = A + b * sp.Matrix([sp.cos(th), sp.sin(th)])
    D_pt = sp.Matrix([e, d])
    C = D_pt + c * sp.Matrix([sp.cos(al), sp.sin(al)])
    u = sp.Matrix([-sp.sin(al), sp.cos(al)])
    P = C + (S - S0) * u
    R = sp.Matrix([[sp.cos(th), -sp.sin(th)], [sp.sin(th), sp.cos(th)]])
    L = A + R * sp.Matrix([x_l, y_l])
    loop = B - (C + S * u)  # eqs. (3)-(4) as residuals

    # Closed form: eqs. (3)-(4) are linear in (cos α, sin α) for given S (eqs. 10-11);
    # the sum of their squares eliminates α (eqs. 5-9).
    X, Y = b * sp.cos(th) - e, a + b * sp.sin(th) - d
    ca_s, sa_s = sp.symbols("ca sa")
    sol = _solve_linear(sp, [c * ca_s - S * sa_s - X, S * ca_s + c * sa_s - Y], [ca_s, sa_s])
    S_closed = sp.sqrt(sp.expand(X**2 + Y**2 - c**2))

    # --- α(θ), S(θ): implicit differentiation of the loop equations ---------------------
    # Along the mechanism every quantity is a function of θ alone; its θ-derivative is
    # the total derivative d/dθ = ∂/∂θ + α' ∂/∂α + S' ∂/∂S + α'' ∂/∂α' + S'' ∂/∂S'.
    a1, s1, a2, s2 = (sym[n] for n in ("a1", "s1", "a2", "s2"))

    def total_d(expr):
        return sum((sp.diff(expr, x) * dx for x, dx in ((th, 1), (al, a1), (S, s1), (a1, a2), (s1, s2))), sp.S(0))

    # dΦ/dθ = 0 is linear in (α', S') (eq. 12); d²Φ/dθ² = 0 is linear in (α'', S'').
    first = _solve_linear(sp, list(loop.applyfunc(total_d)), [a1, s1])
    second = _solve_linear(sp, [x.subs(first) for x in loop.applyfunc(total_d).applyfunc(total_d)], [a2, s2])
    kin = {"a1": first[a1], "s1": first[s1], "a2": second[a2], "s2": second[s2]}

    # --- Energies, dissipation, virtual work ------------------------------------------
    def speed2(r):
        v = r.jacobian(q) * qd  # chain rule: ṙ = (∂r/∂q) q̇
        return (v.T * v)[0, 0]

    K_pos = sp.Rational(1, 2) * (
        m_p * speed2(A) + J_p * thd**2 + m_m * speed2(C) + J_m * ald**2
        + m_sh * speed2(P) + J_sh * ald**2 + m_l * speed2(L)
    )
    # Eq. (50) as printed (no payload), with the shaft term of eq. (44).
    K_50 = sp.Rational(1, 2) * (
        m_m * c**2 * ald**2 + J_m * ald**2 + m_sh * ((c * ald - Sd) ** 2 + (S - S0) ** 2 * ald**2)
        + J_sh * ald**2 + J_p * thd**2
    )
    K = {1: K_pos, -1: K_50}

    grav = -g * sp.Matrix([sp.sin(beta), sp.cos(beta)])
    U = -sum(((m * (grav.T * r))[0, 0] for m, r in ((m_p, A), (m_m, C), (m_sh, P), (m_l, L))), sp.S(0))

    D = {
        "exact": sp.Rational(1, 2) * (c1 * ald**2 + c2 * (thd - ald) ** 2 + c3 * thd**2 + c4 * Sd**2),
        "paper": sp.Rational(1, 2) * (c1 * ald**2 + c2 * ald**2 + c3 * thd**2 + c4 * Sd**2),
    }
    # δW = F δS: F does work only on the S coordinate (the reaction on the motor body
    # makes it an internal force pair along u).
    Qq = sp.Matrix([0, 0, F])

    # --- Reduction to θ (eqs. 51-56) ----------------------------------------------------
    Jred = sp.Matrix([1, sym["a1"], sym["s1"]])  # q̇ = Jred θ̇
    on_loop = {ald: sym["a1"] * thd, Sd: sym["s1"] * thd}
    thdd = sym["ddtheta"]

    def reduce_lagrange(Kq, Dq):
        M = sp.expand(sp.diff(Kq.subs(on_loop), thd, 2))
        dM = total_d(M)
        dU = total_d(U)
        c_eff = sp.expand(sp.diff(Dq.subs(on_loop), thd, 2))
        Q_per_F = (Jred.T * Qq)[0, 0] / F
        # Lagrange (eq. 56) on L = ½ M θ̇² − U with D and Q; d/dt of a function of (θ, θ̇)
        # is ∂/∂θ · θ̇ + ∂/∂θ̇ · θ̈ (α, S and their derivatives follow θ).
        Lag = sp.Rational(1, 2) * M * thd**2 - U
        mom = sp.diff(Lag, thd)
        ddt_mom = total_d(mom) * thd + sp.diff(mom, thd) * thdd
        eq = ddt_mom - total_d(Lag) + c_eff * thd - Q_per_F * F
        ddtheta = _solve_linear(sp, [eq], [thdd])[thdd]
        return M, dM, dU, c_eff, Q_per_F, ddtheta

    M, dM, c_eff, ddtheta = {}, {}, {}, {}
    for sign in SIGNS:
        for variant in C2_VARIANTS:
            Ms, dMs, dU, ce, Q_per_F, ddt = reduce_lagrange(K[sign], D[variant])
            M[sign], dM[sign], c_eff[variant], ddtheta[(sign, variant)] = Ms, dMs, ce, ddt
    ddU = total_d(total_d(U))

    return Derivation(
        sym=sym, q=q, qd=qd, positions={"A": A, "B": B, "C": C, "P": P, "L": L}, loop=loop,
        S_closed=S_closed, sin_alpha=sol[sa_s], cos_alpha=sol[ca_s], kin=kin, K=K, U=U, D=D,
        Qq=Qq, M=M, dM=dM, dU=dU, ddU=ddU, c_eff=c_eff, Q_per_F=Q_per_F, ddtheta=ddtheta,
    )


def param_values(p, *, S0: float | None = None, beta: float = 0.0, payload=None) -> dict[str, float]:
    """Numbers for every parameter symbol.

    Args:
        p: a :class:`platform_sim.params.Params` (or any object with its fields).
        S0: shaft rest length [m]; default S(θ = 0) from this module's eq. (9).
        beta: base tilt [rad].
        payload: an object with ``mass``, ``x``, ``y`` (one point mass), or None.

    Returns:
        {symbol name: value} for PARAM_NAMES + EXTRA_NAMES.
    """
    vals = {n: float(getattr(p, n)) for n in PARAM_NAMES}
    if S0 is None:
        A_ = vals["e"] ** 2 - vals["c"] ** 2 + (vals["a"] - vals["d"]) ** 2 + vals["b"] ** 2
        S0 = math.sqrt(A_ - 2 * vals["e"] * vals["b"])
    vals.update(S0=float(S0), beta=float(beta))
    vals.update(m_l=0.0, x_l=0.0, y_l=0.0) if payload is None else vals.update(
        m_l=float(payload.mass), x_l=float(payload.x), y_l=float(payload.y))
    return vals


class Numeric:
    """The derivation's expressions as vectorized numpy functions (``sympy.lambdify``)."""

    def __init__(self, deriv: Derivation | None = None):
        import sympy as sp

        self.deriv = deriv = deriv or derive()
        s = deriv.sym
        self._pnames = PARAM_NAMES + EXTRA_NAMES
        args = [s[n] for n in ARG_NAMES + self._pnames]

        def lam(expr):
            return sp.lambdify(args, expr, modules="numpy", cse=True)

        self._lam = lam

        self._S_closed = lam(deriv.S_closed)
        self._sincos = lam([deriv.sin_alpha, deriv.cos_alpha])
        self._kin = lam([deriv.kin[k] for k in ("a1", "s1", "a2", "s2")])
        self._M = {k: lam(v) for k, v in deriv.M.items()}
        self._dM = {k: lam(v) for k, v in deriv.dM.items()}
        self._dU, self._ddU, self._Q = lam(deriv.dU), lam(deriv.ddU), lam(deriv.Q_per_F)
        self._U = lam(deriv.U)
        self._c_eff = {k: lam(v) for k, v in deriv.c_eff.items()}
        self._ddtheta = {k: lam(v) for k, v in deriv.ddtheta.items()}

        # Full coordinates with multipliers: M3 q̈ + h + ∇U + ∂D/∂q̇ = Q + Φ_qᵀ λ,
        # Φ_q q̈ = −(∂(Φ_q q̇)/∂q) q̇.
        q, qd = deriv.q, deriv.qd
        full_args = [s[n] for n in ("theta", "alpha", "S", "dtheta", "dalpha", "dS", "F") + self._pnames]
        self._full = {}
        for sign in SIGNS:
            M3 = sp.hessian(deriv.K[sign], qd)
            h = sp.Matrix([
                sum((sp.diff(M3[i, j], q[k]) - sp.Rational(1, 2) * sp.diff(M3[j, k], q[i])) * qd[j] * qd[k]
                    for j in range(3) for k in range(3))
                for i in range(3)
            ])
            gradU = sp.Matrix([deriv.U]).jacobian(q).T
            Phi_q = deriv.loop.jacobian(q)
            gamma = -(Phi_q * qd).jacobian(q) * qd
            for variant in C2_VARIANTS:
                Dq = sp.Matrix([deriv.D[variant]]).jacobian(qd).T
                rhs = deriv.Qq - h - gradU - Dq
                self._full[(sign, variant)] = sp.lambdify(full_args, [M3, Phi_q, rhs, gamma], modules="numpy", cse=True)

    def _call(self, fn, vals, **state):
        st = [np.asarray(state.get(n, 0.0), dtype=float) for n in ARG_NAMES]
        return fn(*st, *(vals[n] for n in self._pnames))

    def at(self, expr, theta, vals: dict, **state) -> np.ndarray:
        """Any expression in ARG_NAMES and the parameters, on the mechanism at θ [rad].

        α, S, α', S', α'', S'' come from :meth:`kinematics`; θ̇, F and the full-coordinate
        rates dalpha, dS (as α' θ̇, S' θ̇) from ``state`` (default 0).
        """
        kin = self.kinematics(theta, vals)
        s = self.deriv.sym
        w = state.get("dtheta", 0.0)
        expr = expr.subs({s["dalpha"]: s["a1"] * s["dtheta"], s["dS"]: s["s1"] * s["dtheta"]})
        out = self._call(self._lam(expr), vals, **dict(kin, dtheta=w, F=state.get("F", 0.0)))
        return np.broadcast_to(np.asarray(out, dtype=float), kin["theta"].shape).copy()

    def kinematics(self, theta, vals: dict) -> dict[str, np.ndarray]:
        """α, S from eqs. (9)-(11) and α', S', α'', S'' from implicit differentiation."""
        theta = np.asarray(theta, dtype=float)
        S = np.broadcast_to(self._call(self._S_closed, vals, theta=theta), theta.shape)
        sa, ca = self._call(self._sincos, vals, theta=theta, S=S)
        kin = dict(theta=theta, alpha=np.arctan2(sa, ca), S=np.asarray(S, dtype=float))
        a1, s1, a2, s2 = self._call(self._kin, vals, **kin)
        kin.update(a1=a1, s1=s1, a2=a2, s2=s2)
        return kin

    def terms(self, theta, vals: dict, *, dtheta=0.0, F=0.0, sign: int = 1, c2: str = "exact") -> dict:
        """M, dM, dU, ddU, c_eff, Q_per_F, U and θ̈ of the reduced equation at θ [rad]."""
        kin = self.kinematics(theta, vals)
        st = dict(kin, dtheta=dtheta, F=F)
        shape = kin["theta"].shape

        def ev(fn):
            return np.broadcast_to(np.asarray(self._call(fn, vals, **st), dtype=float), shape).copy()

        return {
            "M": ev(self._M[sign]), "dM": ev(self._dM[sign]), "dU": ev(self._dU), "ddU": ev(self._ddU),
            "c_eff": ev(self._c_eff[c2]), "Q_per_F": ev(self._Q), "U": ev(self._U),
            "ddtheta": ev(self._ddtheta[(sign, c2)]), "kin": kin,
        }

    def ddtheta_multipliers(self, theta, dtheta, F, vals: dict, *, sign: int = 1, c2: str = "exact") -> np.ndarray:
        """θ̈ from the three-coordinate Lagrange equations with loop-closure multipliers.

        The system [[M3, −Φ_qᵀ], [Φ_q, 0]] (q̈, λ) = (Q − h − ∇U − ∂D/∂q̇, γ) is solved
        point by point; its rows are scaled to unit size first (masses ~1e-5, Φ_q ~1e-2).
        """
        theta, dtheta, F = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (theta, dtheta, F)))
        kin = self.kinematics(theta, vals)
        ald, Sd = kin["a1"] * dtheta, kin["s1"] * dtheta
        pv = [vals[n] for n in self._pnames]
        fn = self._full[(sign, c2)]
        out = np.empty(theta.size)
        for i, (t, al, S, td, ad, sd, f) in enumerate(zip(
                theta.flat, kin["alpha"].flat, kin["S"].flat, dtheta.flat, ald.flat, Sd.flat, F.flat)):
            M3, Phi_q, rhs, gamma = (np.asarray(x, dtype=float) for x in fn(t, al, S, td, ad, sd, f, *pv))
            K = np.zeros((5, 5))
            K[:3, :3], K[:3, 3:], K[3:, :3] = M3, -Phi_q.T, Phi_q
            r = np.concatenate([rhs.ravel(), gamma.ravel()])
            scale = 1.0 / np.abs(K).max(axis=1)
            col = 1.0 / np.abs(K * scale[:, None]).max(axis=0)
            out[i] = (np.linalg.solve(K * scale[:, None] * col[None, :], r * scale) * col)[0]
        return out.reshape(theta.shape)


# --- The numbers of DERIVATION.md -------------------------------------------------------

def _package():
    """platform_sim from the installed package or, failing that, the source tree."""
    try:
        import platform_sim  # noqa: F401
    except ModuleNotFoundError:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
    from platform_sim import PAPER, analytic, reference

    return PAPER, analytic, reference


def sample(n: int = 2000, seed: int = 20130214, theta_max_deg: float = 25.0):
    """Random (θ [rad], θ̇ [rad/s], F [N]): θ uniform in ±theta_max, θ̇ in ±20, F in ±0.5."""
    rng = np.random.default_rng(seed)
    return (rng.uniform(-1, 1, n) * math.radians(theta_max_deg), rng.uniform(-20, 20, n), rng.uniform(-0.5, 0.5, n))


def compare_with_package(num: Numeric, model, theta, dtheta, F) -> dict[str, float]:
    """Largest relative differences derivation vs ``platform_sim.analytic`` over a sample.

    Each difference is scaled by the largest |value| of that quantity over the sample (so
    that quantities that cross zero, like ∂U/∂θ, are not divided by ~0). The package's θ̈
    comes from ``analytic.rhs``; the derivation's from the reduced Lagrange equation and,
    as "ddtheta_multipliers", from the three-coordinate equations with multipliers.

    Returns:
        {quantity: max |derived − package| / max |package|}.
    """
    _, analytic, _ = _package()
    payload = model.payloads[0] if model.payloads else None
    if len(model.payloads) > 1:
        raise ValueError("the derivation has at most one payload")
    vals = param_values(model.effective_params, beta=model.base_tilt, payload=payload)
    sign, c2 = model.eq44_sign, model.c2
    der = num.terms(theta, vals, dtheta=dtheta, F=F, sign=sign, c2=c2)
    pkg = analytic.terms(theta, model)
    pkg_dd = np.array([analytic.rhs(0.0, [t, w], model, f)[1] for t, w, f in zip(theta, dtheta, F)])
    mult = num.ddtheta_multipliers(theta, dtheta, F, vals, sign=sign, c2=c2)

    def rel(x, y):
        y = np.broadcast_to(np.asarray(y, dtype=float), np.shape(x))
        scale = np.max(np.abs(y))
        return float(np.max(np.abs(x - y)) / scale) if scale > 0 else float(np.max(np.abs(x)))

    out = {k: rel(der[k], getattr(pkg, k)) for k in ("M", "dM", "dU", "c_eff", "Q_per_F")}
    out["ddtheta"] = rel(der["ddtheta"], pkg_dd)
    out["ddtheta_multipliers"] = rel(mult, pkg_dd)
    return out


def report() -> str:
    """Every number quoted in DERIVATION.md, as text (takes a few seconds)."""
    import sympy as sp

    PAPER, analytic, reference = _package()
    dv = derive()
    num = Numeric(dv)
    s = dv.sym
    vals = param_values(PAPER)
    deg = np.radians
    lines: list[str] = []
    out = lines.append

    out("== 1. Kinematics (eqs. 3-12, 17) ==")
    A_, B_, C_ = sp.symbols("A B C")
    S2_paper = A_ - B_ * sp.cos(s["theta"]) + C_ * sp.sin(s["theta"])
    abc = {A_: s["e"] ** 2 - s["c"] ** 2 + (s["a"] - s["d"]) ** 2 + s["b"] ** 2,
           B_: 2 * s["e"] * s["b"], C_: 2 * s["b"] * (s["a"] - s["d"])}
    out("S^2 from eqs. (3)-(4) minus eqs. (5)-(9), simplified: "
        f"{sp.simplify(dv.S_closed**2 - S2_paper.subs(abc))}")
    S_, al_, th_, a, b, c, d, e = (s[n] for n in ("S", "alpha", "theta", "a", "b", "c", "d", "e"))
    sin10 = (-S_ * b * sp.cos(th_) + a * c + b * c * sp.sin(th_) + S_ * e - d * c) / (S_**2 + c**2)
    cos11 = (b * c * sp.cos(th_) + a * S_ + b * S_ * sp.sin(th_) - e * c - d * S_) / (S_**2 + c**2)
    out(f"sin(alpha) solved minus eq. (10): {sp.simplify(dv.sin_alpha - sin10)}; "
        f"cos(alpha) solved minus eq. (11): {sp.simplify(dv.cos_alpha - cos11)}")
    # Eq. (12): the implicit derivatives solve the paper's 2x2 system.
    M12 = sp.Matrix([[c * sp.sin(al_) + S_ * sp.cos(al_), sp.sin(al_)],
                     [c * sp.cos(al_) - S_ * sp.sin(al_), sp.cos(al_)]])
    r12 = M12 * sp.Matrix([dv.kin["a1"], dv.kin["s1"]]) - sp.Matrix([b * sp.sin(th_), b * sp.cos(th_)])
    out(f"eq. (12) residual with the implicit alpha', S': {list(sp.simplify(r12))}")
    k0 = num.kinematics(0.0, vals)
    out(f"S(0) = {1e3 * float(k0['S']):.6f} mm, alpha(0) = {math.degrees(float(k0['alpha'])):.6f} deg, "
        f"alpha'(0) = {float(k0['a1']):.6f}, S'(0) = {1e3 * float(k0['s1']):.6f} mm/rad")
    grid = deg(np.linspace(-25, 25, 1001))
    kg = num.kinematics(grid, vals)
    resid = max(np.abs(num.at(r, grid, vals)).max() for r in dv.loop)
    out(f"max |loop residual| of the closed form over 1001 theta in +-25 deg below 1e-15 m: {bool(resid < 1e-15)}")
    Bn, Cn = 2 * vals["e"] * vals["b"], 2 * vals["b"] * (vals["a"] - vals["d"])
    s17 = (Bn * np.sin(grid) + Cn * np.cos(grid)) / (2 * kg["S"])
    out(f"max |S' (implicit) - eq. (17)| over the grid below 1e-15 m/rad: {bool(np.abs(kg['s1'] - s17).max() < 1e-15)}")
    # S' = 0 where B sin θ + C cos θ = 0: the force has no leverage there.
    out(f"S' = 0 at theta = {math.degrees(math.atan2(-Cn, Bn)):.3f} deg (outside +-25 deg)")

    out("")
    out("== 2. Kinetic energy and eq. (44) ==")
    ald, Sd = s["dalpha"], s["dS"]
    K_pos0 = dv.K[1].subs(s["m_l"], 0)
    diff = sp.simplify(sp.expand(K_pos0 - dv.K[-1]))
    out(f"K from the CoM positions minus eq. (50) as printed: {diff}")
    K50_plus = dv.K[-1].subs(Sd, -Sd)  # (c α̇ − Ṡ) → (c α̇ + Ṡ); the other terms are even in Ṡ
    out("K from the CoM positions minus eq. (50) with (c alpha_dot + S_dot): "
        f"{sp.simplify(sp.expand(K_pos0 - K50_plus))}")
    # S0 = 0 puts the shaft's mass point on B, whose speed is b θ̇.
    vP = dv.positions["P"].subs(s["S0"], 0).jacobian(dv.q) * dv.qd
    v2_plus = (vP.T * vP)[0, 0]
    v2_minus = (s["c"] * ald - Sd) ** 2 + S_**2 * ald**2  # eq. (44) with S0 = 0
    rp = num.at(v2_plus / (s["b"] * s["dtheta"]) ** 2, grid, vals, dtheta=1.0)
    rm = num.at(v2_minus / (s["b"] * s["dtheta"]) ** 2, grid, vals, dtheta=1.0)
    out(f"S0 = 0: |v_B|^2 / (b theta_dot)^2 over the grid: + sign {np.min(rp):.12f}..{np.max(rp):.12f}, "
        f"- sign (eq. 44) {np.min(rm):.4f}..{np.max(rm):.4f}")
    out(f"M(+) - M(eq. 44) simplified: {sp.factor(sp.trigsimp(sp.expand(dv.M[1].subs(s['m_l'], 0) - dv.M[-1])))}")
    t3 = deg(np.array([-13.0, 0.0, 13.0]))
    Mp = num.terms(t3, vals, sign=1)["M"]
    Mm = num.terms(t3, vals, sign=-1)["M"]
    for tt, x, y in zip((-13, 0, 13), Mp, Mm):
        out(f"theta = {tt:+d} deg: M(+) = {x:.6e}, M(eq. 44) = {y:.6e} kg m^2, M(eq. 44)/M(+) - 1 = {y / x - 1:+.2%}")
    Mg_p, Mg_m = num.terms(grid, vals, sign=1)["M"], num.terms(grid, vals, sign=-1)["M"]
    relg = np.abs(Mg_p - Mg_m) / Mg_p
    out(f"grid of 1001 theta in +-25 deg: the signs differ by > 1e-6 relative at {int(np.sum(relg > 1e-6))} of 1001; "
        f"relative difference {relg.min():.1%}..{relg.max():.1%}")
    out(f"they coincide only where alpha' S' = 0: min |alpha'| over the grid = {np.abs(kg['a1']).min():.4f}, "
        f"min |S'| = {1e3 * np.abs(kg['s1']).min():.3f} mm/rad")
    ref = {int(reference.INERTIA_ANGLES_DEG[k]): reference.STATIC[k].value for k in reference.INERTIA_ANGLES_DEG}
    out("docs/conventions.md §4 M: " + ", ".join(f"{k:+d} deg {v:.6e}" for k, v in ref.items())
        + f"; max relative difference to the derivation's M(+): "
        f"{max(abs(x - ref[k]) / ref[k] for k, x in zip((-13, 0, 13), Mp)):.1e}")

    out("")
    out("== 3. OE = -e (section 4, eqs. 28-34) against +e (eqs. 2-4) ==")
    e_s = s["e"]
    C_minus = dv.positions["C"] - sp.Matrix([2 * e_s, 0])  # eq. (34): x = c cos α − e
    vC = dv.positions["C"].jacobian(dv.q) * dv.qd
    vCm = C_minus.jacobian(dv.q) * dv.qd
    out(f"velocity of C with -e minus with +e: {list(sp.simplify(vCm - vC))} (a constant shift: K, M unchanged)")
    out(f"height of C with -e minus with +e: {sp.simplify(C_minus[1] - dv.positions['C'][1])} (U, dU/dtheta unchanged at beta = 0)")
    vals_m = dict(vals, e=-vals["e"])
    A_m = vals["e"] ** 2 - vals["c"] ** 2 + (vals["a"] - vals["d"]) ** 2 + vals["b"] ** 2
    km = num.kinematics(deg(np.array([-13.0, 0.0, 13.0])), dict(vals_m, S0=math.sqrt(A_m + Bn)))
    kp = num.kinematics(deg(np.array([-13.0, 0.0, 13.0])), vals)
    out("if -e went into the loop closure (D = (-e, d)): S(-13, 0, 13 deg) = "
        + ", ".join(f"{1e3 * x:.3f}" for x in km["S"]) + " mm (vs " + ", ".join(f"{1e3 * x:.3f}" for x in kp["S"])
        + " mm), alpha = " + ", ".join(f"{math.degrees(x):.2f}" for x in km["alpha"]) + " deg (vs "
        + ", ".join(f"{math.degrees(x):.2f}" for x in kp["alpha"]) + " deg), S'(0) = "
        + f"{1e3 * km['s1'][1]:.3f} mm/rad (vs {1e3 * kp['s1'][1]:.3f}): the motor on the other side of the column")

    out("")
    out("== 4. Rayleigh function: c2 alpha_dot (eq. 22) against c2 (theta_dot - alpha_dot) ==")
    out(f"c_eff exact: {dv.c_eff['exact']}")
    out(f"c_eff paper: {dv.c_eff['paper']}")
    te = num.terms(t3, vals, c2="exact")
    tp = num.terms(t3, vals, c2="paper")
    a1 = te["kin"]["a1"]
    for i, tt in enumerate((-13, 0, 13)):
        out(f"theta = {tt:+d} deg: alpha' = {a1[i]:+.6f}; c2 term exact c2 (1 - alpha')^2 = {vals['c2'] * (1 - a1[i]) ** 2:.4e}, "
            f"paper c2 alpha'^2 = {vals['c2'] * a1[i] ** 2:.4e} N m s/rad (ratio {(1 - a1[i]) ** 2 / a1[i] ** 2:.2f}); "
            f"c_eff exact {te['c_eff'][i]:.4e}, paper {tp['c_eff'][i]:.4e} (paper/exact {tp['c_eff'][i] / te['c_eff'][i]:.3f})")

    out("")
    out("== 5. Eq. (23): partial against total derivative of D ==")
    thd = s["dtheta"]
    partial = sp.diff(dv.D["exact"], thd)
    out(f"dD/d(theta_dot) at fixed alpha_dot, S_dot (the first term of eq. 23's right side): {sp.simplify(partial)}")
    out(f"the same with paper's D (eq. 22): {sp.simplify(sp.diff(dv.D['paper'], thd))}")
    for i, tt in enumerate((-13, 0, 13)):
        out(f"theta = {tt:+d} deg: partial-only coefficient c3 = {vals['c3']:.4e} vs total c_eff (eq. 24, paper D) = "
            f"{tp['c_eff'][i]:.4e} N m s/rad: read literally, eq. (23) drops {1 - vals['c3'] / tp['c_eff'][i]:.2%} of the damping")

    out("")
    out("== 6. One body (eq. 26) = three bodies with m_m = J_m22 = m_sh = J_sh22 = 0 ==")
    zero = {s[n]: 0 for n in ("m_m", "J_m22", "m_sh", "J_sh22", "m_l")}
    out(f"M -> {sp.simplify(dv.M[1].subs(zero))}, dM -> {sp.simplify(dv.dM[1].subs(zero))}, "
        f"dU -> {sp.simplify(dv.dU.subs(zero))}")
    ddt1 = sp.simplify(dv.ddtheta[(1, 'paper')].subs(zero))
    eq26 = (s["F"] * s["s1"] - (s["c3"] * thd + (s["c1"] * s["a1"] * thd + s["c2"] * s["a1"] * thd) * s["a1"]
                                 + s["c4"] * s["s1"] * thd * s["s1"])) / s["J_p22"]
    out(f"theta_ddot(one body, paper c2) - eq. (26) with dS/dtheta = S' (eq. 17): {sp.simplify(ddt1 - eq26)}")

    out("")
    out("== 7. Against platform_sim.analytic at 2000 random (theta, theta_dot, F), theta in +-25 deg ==")
    th, w, f = sample()
    from platform_sim.analytic import Payload

    cases = {
        "three-body, exact c2": analytic.Model(),
        "three-body, paper c2": analytic.Model(c2="paper"),
        "three-body, eq. (44) sign": analytic.Model(eq44_sign=-1),
        "one-body, exact c2": analytic.Model(bodies=1),
        "one-body, paper c2": analytic.Model(bodies=1, c2="paper"),
        "three-body, payload + base tilt": analytic.Model(payloads=(Payload(0.015, 0.012, 0.005),), base_tilt=0.05),
    }
    for name, model in cases.items():
        r = compare_with_package(num, model, th, w, f)
        out(f"{name}: " + ", ".join(f"{k} {v:.1e}" for k, v in r.items()))

    out("")
    out("== 8. Holding force F* = dU/dtheta / S' and stiffness d2U/dtheta2 - S'' F* ==")
    t5 = deg(np.array([-25.0, -13.0, 0.0, 13.0, 25.0]))
    tt5 = num.terms(t5, vals)
    Fs = tt5["dU"] / tt5["Q_per_F"]
    k = tt5["ddU"] - tt5["kin"]["s2"] * Fs
    for i, x in enumerate((-25, -13, 0, 13, 25)):
        out(f"theta* = {x:+d} deg: F* = {Fs[i]:+.6f} N, stiffness = {k[i]:.6e} N m/rad, "
            f"k/M = {k[i] / tt5['M'][i]:.4f} 1/s^2")
    tg = num.terms(grid, vals)
    kg_over_M = (tg["ddU"] - tg["kin"]["s2"] * tg["dU"] / tg["Q_per_F"]) / tg["M"]
    out(f"over the 1001-point grid in +-25 deg: k > 0 at {int(np.sum(kg_over_M > 0))} of 1001, "
        f"sqrt(k/M)/(2 pi) = {np.sqrt(kg_over_M.min()) / (2 * np.pi):.3f}..{np.sqrt(kg_over_M.max()) / (2 * np.pi):.3f} Hz")
    return "\n".join(lines)


if __name__ == "__main__":
    print(report())
