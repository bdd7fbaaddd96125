"""The spatial platform's equation of motion derived symbolically (sympy), for checking.

Geometry and notation: docs/conventions.md §10. Nothing here is taken from
:mod:`platform_sim.spatial`; ``tests/test_spatial_derivation.py`` compares the two.

**One leg** in its joint coordinates q = (ψ, α, S) (pan, tilt, stroke). The motor body's
orientation is R_m = Rz(φ + ψ) · R(−y, α), where φ is the azimuth of the leg plane's
outward direction o and R(−y, α) the planar hinge turn, so that its x axis points from D
to C and its z axis along the shaft u. The centres of mass are

    C = D + R_m (c, 0, 0),        P = D + R_m (c, 0, S − S0)   (shaft: C + (S − S0) u),

the body's angular velocity ω_m = vee(Ṙ_m R_mᵀ) (the shaft turns with it), and

    T = ½ m_m |Ċ|² + ½ m_sh |Ṗ|² + ½ ω_mᵀ R_m (J_m I + diag(J_sh, J_sh, J_ax)) R_mᵀ ω_m,
    U = g (m_m C_z + m_sh P_z),   D = ½ c1 (ψ̇² + α̇²) + ½ c4 Ṡ²,  δW = F δS.

Lagrange's equations give M_leg = ∂²T/∂q̇², the velocity terms h_i = Σ_jk (∂M_ij/∂q_k −
½ ∂M_jk/∂q_i) q̇_j q̇_k and ∇U.

**The inverse kinematics** of a leg, from p = B − D: ψ = atan2(−p·n, −p·o) with
n = z × o, S = sqrt(|p|² − c²), α = atan2(p_z, −|p_xy|) − atan2(S, c); its Jacobian
G = ∂q/∂p and its second directional derivative ṗᵀ (∂²q/∂p²) ṗ are sympy's.

**The platform**: orientation quaternion q, body angular velocity ω, pin B = A + R ρ0
(ρ0 = b r_i), so ṗ = R (ω × ρ0) and, at ω̇ = 0, p̈ = R (ω × (ω × ρ0)). The legs follow
with q̇_i = J_i ω, J_i = −G R [ρ0]×, and q̈_i = J_i ω̇ + q̈_i⁰. D'Alembert's principle
with the virtual displacements δq_i = J_i δφ gives

    (I_p + Σ J_iᵀ M_i J_i) ω̇ = −ω × I_p ω − c3 ω − Σ J_iᵀ (M_i q̈_i⁰ + h_i + ∇U_i + D q̇_i − F_i e_S).

**An independent check** of that reduction (:meth:`Numeric.omega_dot_multipliers`): the
Lagrange equations in all twelve velocities (ω and the nine leg rates) with the three pins
as constraints B_leg(q_i) = A + R ρ0, solved with multipliers. It uses the legs' forward
kinematics only, none of the inverse kinematics' derivatives.

Run ``python analytic/derive_spatial.py`` to print the checks. Importing this module does
not import sympy; :func:`derive` does (the ``derive`` extra).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

LEG_PARAMS = ("c", "m_m", "m_sh", "J_m", "J_sh", "J_ax", "g", "S0", "c1", "c4", "phi", "Dx", "Dy", "Dz")
"""The symbols a leg's terms depend on; φ is the azimuth of o, (Dx, Dy, Dz) the pivot."""


@dataclass
class Derivation:
    """The symbolic results (sympy expressions). See :func:`derive`.

    Attributes:
        sym: every symbol by name.
        q, qd: (ψ, α, S) and (ψ̇, α̇, Ṡ).
        C, P, B_leg: the motor body's and the shaft's centres of mass, the shaft tip.
        omega_m: the motor body's angular velocity (world axes).
        T, U, D: kinetic energy, potential energy, Rayleigh function of a leg.
        M, h, gradU, Dq: the leg's mass matrix, velocity terms, ∇U and ∂D/∂q̇.
        ik: (ψ, α, S) in terms of p = (px, py, pz).  G: ∂ik/∂p.  ik2: ṗᵀ ∂²ik/∂p² ṗ.
        Jq: ∂B_leg/∂q.  Jq_dot_qd: (d/dt Jq) q̇.
        R: the platform's rotation in the quaternion (w, x, y, z).
    """

    sym: dict
    q: Any
    qd: Any
    C: Any
    P: Any
    B_leg: Any
    omega_m: Any
    T: Any
    U: Any
    D: Any
    M: Any
    h: Any
    gradU: Any
    Dq: Any
    ik: Any
    G: Any
    ik2: Any
    Jq: Any
    Jq_dot_qd: Any
    R: Any


@functools.lru_cache(maxsize=1)
def derive() -> Derivation:
    """Derives one leg's Lagrangian and inverse kinematics symbolically (cached)."""
    import sympy as sp

    names = ("psi", "alpha", "S", "dpsi", "dalpha", "dS", "px", "py", "pz", "vx", "vy", "vz",
             "qw", "qx", "qy", "qz") + LEG_PARAMS
    s = {n: sp.Symbol(n, real=True) for n in names}
    psi, al, S = s["psi"], s["alpha"], s["S"]
    q = sp.Matrix([psi, al, S])
    qd = sp.Matrix([s["dpsi"], s["dalpha"], s["dS"]])
    c, m_m, m_sh, J_m, J_sh, J_ax, g, S0, c1, c4, phi = (s[n] for n in LEG_PARAMS[:11])
    Dp = sp.Matrix([s["Dx"], s["Dy"], s["Dz"]])

    def rz(a):
        return sp.Matrix([[sp.cos(a), -sp.sin(a), 0], [sp.sin(a), sp.cos(a), 0], [0, 0, 1]])

    def r_minus_y(a):  # a turn by a about -y: x -> cos a x + sin a z
        return sp.Matrix([[sp.cos(a), 0, -sp.sin(a)], [0, 1, 0], [sp.sin(a), 0, sp.cos(a)]])

    Rm = rz(phi + psi) * r_minus_y(al)
    C = Dp + Rm * sp.Matrix([c, 0, 0])
    P = Dp + Rm * sp.Matrix([c, 0, S - S0])
    B_leg = Dp + Rm * sp.Matrix([c, 0, S])

    def ddt(expr):
        return expr.jacobian(q) * qd if isinstance(expr, sp.MatrixBase) else (sp.Matrix([expr]).jacobian(q) * qd)[0]

    Rm_dot = sp.zeros(3, 3)
    for k in range(3):
        Rm_dot += Rm.diff(q[k]) * qd[k]
    W = Rm_dot * Rm.T
    omega_m = sp.Matrix([W[2, 1], W[0, 2], W[1, 0]])
    I_body = J_m * sp.eye(3) + sp.diag(J_sh, J_sh, J_ax)
    vC, vP = ddt(C), ddt(P)
    T = sp.Rational(1, 2) * ((m_m * vC.T * vC)[0] + (m_sh * vP.T * vP)[0]
                             + (omega_m.T * Rm * I_body * Rm.T * omega_m)[0])
    U = g * (m_m * C[2] + m_sh * P[2])
    Dr = sp.Rational(1, 2) * (c1 * (qd[0] ** 2 + qd[1] ** 2) + c4 * qd[2] ** 2)

    M = sp.hessian(T, qd)
    h = sp.Matrix([sum((sp.diff(M[i, j], q[k]) - sp.Rational(1, 2) * sp.diff(M[j, k], q[i])) * qd[j] * qd[k]
                       for j in range(3) for k in range(3)) for i in range(3)])
    gradU = sp.Matrix([U]).jacobian(q).T
    Dq = sp.Matrix([Dr]).jacobian(qd).T

    # Inverse kinematics from p = B - D (world axes) for the leg plane at azimuth phi.
    p = sp.Matrix([s["px"], s["py"], s["pz"]])
    v = sp.Matrix([s["vx"], s["vy"], s["vz"]])
    o = sp.Matrix([sp.cos(phi), sp.sin(phi), 0])
    n = sp.Matrix([-sp.sin(phi), sp.cos(phi), 0])
    rho = sp.sqrt(p[0] ** 2 + p[1] ** 2)
    S_ik = sp.sqrt(p[0] ** 2 + p[1] ** 2 + p[2] ** 2 - c ** 2)
    ik = sp.Matrix([sp.atan2(-(p.T * n)[0], -(p.T * o)[0]), sp.atan2(p[2], -rho) - sp.atan2(S_ik, c), S_ik])
    G = ik.jacobian(p)
    ik2 = sp.Matrix([(v.T * sp.hessian(ik[k], p) * v)[0] for k in range(3)])

    Jq = B_leg.jacobian(q)
    Jq_dot = sp.zeros(3, 3)
    for k in range(3):
        Jq_dot += Jq.diff(q[k]) * qd[k]
    Jq_dot_qd = Jq_dot * qd

    w_, x_, y_, z_ = (s[n] for n in ("qw", "qx", "qy", "qz"))
    R = sp.Matrix([
        [1 - 2 * (y_**2 + z_**2), 2 * (x_ * y_ - w_ * z_), 2 * (x_ * z_ + w_ * y_)],
        [2 * (x_ * y_ + w_ * z_), 1 - 2 * (x_**2 + z_**2), 2 * (y_ * z_ - w_ * x_)],
        [2 * (x_ * z_ - w_ * y_), 2 * (y_ * z_ + w_ * x_), 1 - 2 * (x_**2 + y_**2)],
    ])
    return Derivation(sym=s, q=q, qd=qd, C=C, P=P, B_leg=B_leg, omega_m=omega_m, T=T, U=U, D=Dr, M=M, h=h,
                      gradU=gradU, Dq=Dq, ik=ik, G=G, ik2=ik2, Jq=Jq, Jq_dot_qd=Jq_dot_qd, R=R)


def legs_of(sp_params) -> list[dict]:
    """The numbers of every symbol of :data:`LEG_PARAMS` for the three legs, and each
    leg's pin ρ0 = b r_i, from the parameters as docs/conventions.md §10 defines them
    (computed here from the text, not from :mod:`platform_sim.spatial.kinematics`)."""
    p, beta = sp_params.planar, sp_params.beta
    c = p.c
    # The stroke at home: p = B - D = -(e - b) o + (a - d) z, |p|^2 = S0^2 + c^2.
    S0 = math.sqrt((p.e - p.b) ** 2 + (p.a - p.d) ** 2 - c**2)
    out = []
    for i in range(3):
        gam = math.radians(90.0 + 120.0 * i)
        r = np.array([math.cos(gam), math.sin(gam), 0.0])
        t = np.array([-math.sin(gam), math.cos(gam), 0.0])
        o = math.cos(beta) * r + math.sin(beta) * t
        D = np.array([0.0, 0.0, p.a]) + p.b * r + (p.e - p.b) * o + np.array([0.0, 0.0, p.d - p.a])
        out.append({"c": c, "m_m": p.m_m, "m_sh": p.m_sh, "J_m": p.J_m22, "J_sh": p.J_sh22,
                    "J_ax": 0.5 * p.m_sh * sp_params.shaft_radius**2, "g": p.g, "S0": S0, "c1": p.c1, "c4": p.c4,
                    "phi": math.atan2(o[1], o[0]), "Dx": D[0], "Dy": D[1], "Dz": D[2], "rho0": p.b * r})
    return out


class Numeric:
    """The derivation as numpy functions (``sympy.lambdify``) and the assembled platform."""

    def __init__(self, deriv: Derivation | None = None):
        import sympy as sp

        self.deriv = dv = deriv or derive()
        s = dv.sym
        leg_args = [s[n] for n in ("psi", "alpha", "S", "dpsi", "dalpha", "dS") + LEG_PARAMS]
        self._leg = sp.lambdify(leg_args, [dv.M, dv.h + dv.gradU + dv.Dq], modules="numpy", cse=True)
        ik_args = [s[n] for n in ("px", "py", "pz", "vx", "vy", "vz", "c", "phi")]
        self._ik = sp.lambdify(ik_args, [dv.ik, dv.G, dv.ik2], modules="numpy", cse=True)
        self._fwd = sp.lambdify(leg_args, [dv.B_leg, dv.Jq, dv.Jq_dot_qd], modules="numpy", cse=True)
        self._R = sp.lambdify([s[n] for n in ("qw", "qx", "qy", "qz")], dv.R, modules="numpy")

    @staticmethod
    def _pv(leg: dict) -> list[float]:
        return [leg[n] for n in LEG_PARAMS]

    def leg_terms(self, q, dq, leg: dict):
        """(M_leg (3, 3), h + ∇U + D q̇ (3,)) of one leg at (q, q̇)."""
        M, b = self._leg(*q, *dq, *self._pv(leg))
        return np.asarray(M, dtype=float), np.asarray(b, dtype=float).ravel()

    def rotation(self, quat) -> np.ndarray:
        w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
        return np.asarray(self._R(w, x, y, z), dtype=float)

    def legs_state(self, quat, omega, sp_params):
        """Per leg: (q, q̇, q̈ at ω̇ = 0, J = ∂q̇/∂ω) from the inverse kinematics."""
        R = self.rotation(quat)
        a = np.array([0.0, 0.0, sp_params.planar.a])
        out = []
        for leg in legs_of(sp_params):
            rho0 = leg["rho0"]
            p = a + R @ rho0 - np.array([leg["Dx"], leg["Dy"], leg["Dz"]])
            v = R @ np.cross(omega, rho0)
            acc0 = R @ np.cross(omega, np.cross(omega, rho0))
            q, G, ik2 = self._ik(*p, *v, leg["c"], leg["phi"])
            q, G, ik2 = (np.asarray(x, dtype=float) for x in (q, G, ik2))
            J = -G @ R @ _skew(rho0)
            out.append((q.ravel(), J @ omega, G @ acc0 + ik2.ravel(), J, leg))
        return out

    def mass_and_forces(self, quat, omega, F, sp_params):
        """(M, f) of M ω̇ = f at one state (body axes), F the three motor forces [N]."""
        p = sp_params.planar
        Ip = np.diag([p.J_p22, p.J_p22, 2 * p.J_p22])
        M = Ip.copy()
        f = -np.cross(omega, Ip @ omega) - p.c3 * np.asarray(omega, dtype=float)
        for k, (q, dq, ddq0, J, leg) in enumerate(self.legs_state(quat, omega, sp_params)):
            Ml, b = self.leg_terms(q, dq, leg)
            M += J.T @ Ml @ J
            f -= J.T @ (Ml @ ddq0 + b - np.array([0.0, 0.0, F[k]]))
        return M, f

    def omega_dot(self, quat, omega, F, sp_params) -> np.ndarray:
        M, f = self.mass_and_forces(quat, omega, F, sp_params)
        return np.linalg.solve(M, f)

    def omega_dot_multipliers(self, quat, omega, F, sp_params) -> np.ndarray:
        """ω̇ from the twelve-velocity Lagrange equations with the pins as constraints.

        The leg positions come from the inverse kinematics (only its values); the leg
        rates solve Jq q̇ = Ṗin, the pin's velocity; [[M, −Φᵀ], [Φ, 0]] (a, λ) = (f, γ)
        is solved with its rows scaled to unit size.
        """
        p = sp_params.planar
        R = self.rotation(quat)
        omega = np.asarray(omega, dtype=float)
        a = np.array([0.0, 0.0, p.a])
        Ip = np.diag([p.J_p22, p.J_p22, 2 * p.J_p22])
        Mf = np.zeros((12, 12))
        ff = np.zeros(12)
        Phi = np.zeros((9, 12))
        gam = np.zeros(9)
        Mf[:3, :3] = Ip
        ff[:3] = -np.cross(omega, Ip @ omega) - p.c3 * omega
        for k, leg in enumerate(legs_of(sp_params)):
            rho0 = leg["rho0"]
            pv = a + R @ rho0 - np.array([leg["Dx"], leg["Dy"], leg["Dz"]])
            q = np.asarray(self._ik(*pv, 0.0, 0.0, 0.0, leg["c"], leg["phi"])[0], dtype=float).ravel()
            _, Jq, _ = self._fwd(*q, 0.0, 0.0, 0.0, *self._pv(leg))
            Jq = np.asarray(Jq, dtype=float)
            dq = np.linalg.solve(Jq, R @ np.cross(omega, rho0))
            _, _, jdq = self._fwd(*q, *dq, *self._pv(leg))
            Ml, b = self.leg_terms(q, dq, leg)
            sl = slice(3 + 3 * k, 6 + 3 * k)
            Mf[sl, sl] = Ml
            ff[sl] = -b + np.array([0.0, 0.0, F[k]])
            # Φ = B_leg(q) − (A + R ρ0): Φ̇ = Jq q̇ − R (ω × ρ0) = Jq q̇ + R [ρ0]× ω.
            rows = slice(3 * k, 3 * k + 3)
            Phi[rows, :3] = R @ _skew(rho0)
            Phi[rows, sl] = Jq
            gam[rows] = -np.asarray(jdq, dtype=float).ravel() + R @ np.cross(omega, np.cross(omega, rho0))
        K = np.zeros((21, 21))
        K[:12, :12], K[:12, 12:], K[12:, :12] = Mf, -Phi.T, Phi
        rhs = np.concatenate([ff, gam])
        scale = 1.0 / np.max(np.abs(K), axis=1)
        return np.linalg.solve(K * scale[:, None], rhs * scale)[:3]


def _skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def sample(n: int = 2000, seed: int = 17):
    """n random states: orientations with tilt ≤ 25° and |yaw| ≤ 30°, ω within ±5 rad/s
    per axis, forces within ±0.5 N. Returns (quaternions (n, 4), ω (n, 3), F (n, 3))."""
    rng = np.random.default_rng(seed)
    tilt = np.radians(25.0) * np.sqrt(rng.uniform(0, 1, n))
    az = rng.uniform(0, 2 * np.pi, n)
    yaw = np.radians(rng.uniform(-30.0, 30.0, n))
    # Rz(yaw) times a turn by the tilt about the horizontal axis at az, as quaternions.
    qt = np.stack([np.cos(tilt / 2), np.cos(az) * np.sin(tilt / 2), np.sin(az) * np.sin(tilt / 2), 0 * tilt], -1)
    qz = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], -1)
    w1, x1, y1, z1 = qz.T
    w2, x2, y2, z2 = qt.T
    quat = np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], -1)
    return quat, rng.uniform(-5, 5, (n, 3)), rng.uniform(-0.5, 0.5, (n, 3))


def report(n: int = 2000) -> str:
    """The checks, as printed by ``python analytic/derive_spatial.py``."""
    import sympy as sp

    from platform_sim.spatial import analytic, rotations
    from platform_sim.spatial.params import SPATIAL

    dv = derive()
    s = dv.sym
    lines = ["== 1. One leg's kinetic energy: the pan decouples from (alpha, S) =="]
    Ms = dv.M.applyfunc(lambda e: sp.simplify(sp.trigsimp(e)))
    lines.append(f"M[pan, alpha] = {sp.simplify(Ms[0, 1])}, M[pan, S] = {sp.simplify(Ms[0, 2])}")
    a_, S_ = s["alpha"], s["S"]
    lever = s["c"] * sp.cos(a_) - (S_ - s["S0"]) * sp.sin(a_)
    hand = (s["m_m"] * s["c"] ** 2 * sp.cos(a_) ** 2 + s["J_m"] + s["m_sh"] * lever**2 + s["J_sh"] * sp.sin(a_) ** 2
            + s["J_ax"] * sp.cos(a_) ** 2)
    lines.append("M[pan, pan] - (m_m c^2 cos^2 alpha + J_m + m_sh (c cos alpha - (S - S0) sin alpha)^2 "
                 f"+ J_sh sin^2 alpha + J_ax cos^2 alpha) = {sp.simplify(Ms[0, 0] - hand)}")
    lines.append(f"M[alpha, alpha] = {sp.factor(sp.simplify(Ms[1, 1]))}")
    lines.append(f"M[alpha, S] = {sp.simplify(Ms[1, 2])}, M[S, S] = {sp.simplify(Ms[2, 2])}")
    lines.append(f"free of the leg's azimuth and pivot: {not (Ms.free_symbols & {s['phi'], s['Dx'], s['Dy'], s['Dz']})}")
    num = Numeric(dv)
    quat, omega, F = sample(n)
    rel_M = rel_f = rel_w = rel_mult = 0.0
    model = analytic.Model(SPATIAL)
    for qq, w, f in zip(quat, omega, F):
        R = rotations.quat_to_matrix(qq)
        T = analytic.terms(R, w, model)
        M, fd = num.mass_and_forces(qq, w, f, SPATIAL)
        fp = T.f + T.per_force @ f
        wd_pkg = np.linalg.solve(T.M, fp)
        rel_M = max(rel_M, np.max(np.abs(M - T.M)) / np.max(np.abs(T.M)))
        rel_f = max(rel_f, np.max(np.abs(fd - fp)) / np.max(np.abs(fp)))
        rel_w = max(rel_w, np.max(np.abs(np.linalg.solve(M, fd) - wd_pkg)) / np.max(np.abs(wd_pkg)))
        rel_mult = max(rel_mult, np.max(np.abs(num.omega_dot_multipliers(qq, w, f, SPATIAL) - wd_pkg))
                       / np.max(np.abs(wd_pkg)))
    lines += ["", f"== 2. Against platform_sim.spatial.analytic at {n} random states "
              "(tilt <= 25 deg, |yaw| <= 30 deg, |omega_k| <= 5 rad/s, |F_i| <= 0.5 N) ==",
              f"max relative difference: M {rel_M:.1e}, generalized forces {rel_f:.1e}, omega_dot {rel_w:.1e}",
              f"twelve velocities with multipliers against the package: omega_dot {rel_mult:.1e}"]
    return "\n".join(lines)


if __name__ == "__main__":
    print(report())
