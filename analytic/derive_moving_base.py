"""The platform on a moving base (CONVENTIONS §9), derived symbolically (sympy).

The base rotates by ψ(t) about O and O moves vertically by z(t); θ, α, S stay relative
to the base. Starting from the geometry of ``derive.py`` (the centres of mass in base
axes, the loop closure and its implicit derivatives α', S', α'', S''), every centre of
mass is placed in inertial axes,

    r_I = (0, z) + R(ψ) r,

every body's inertial angle is its relative angle plus ψ, and

    K = ½ Σ m |ṙ_I|² + ½ J_p22 (θ̇ + ψ̇)² + ½ (J_m22 + J_sh22) (α̇ + ψ̇)²,
    U = g Σ m y_I,   D = the Rayleigh function of ``derive.py`` in the relative rates,

with ṙ_I = ∂r_I/∂q q̇ + ∂r_I/∂ψ ψ̇ + ∂r_I/∂z ż. Eliminating α̇ = α' θ̇, Ṡ = S' θ̇ gives
a Lagrangian L(θ, θ̇, ψ, ψ̇, ż); the Lagrange equation in θ, with the time derivative
d/dt = θ̇ ∂/∂θ|loop + θ̈ ∂/∂θ̇ + ψ̇ ∂/∂ψ + ψ̈ ∂/∂ψ̇ + z̈ ∂/∂ż, is solved for θ̈. The base's
motion is prescribed, so ψ, ψ̇, ψ̈ and z̈ are inputs (z and ż drop out).

Nothing here is copied from ``platform_sim.stabilize.moving_base``; the test
``tests/test_stabilize_moving_base.py`` compares the two at random states. Run
``python analytic/derive_moving_base.py`` to print the checks of docs/stabilize.md.
"""

from __future__ import annotations

import functools
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np

BASE_NAMES = ("psi", "dpsi", "ddpsi", "dz", "ddz")
"""The base's inputs: ψ [rad], ψ̇ [rad/s], ψ̈ [rad/s²], ż [m/s], z̈ [m/s²]."""


def _load_derive():
    """``analytic/derive.py`` (the fixed-base derivation) as a module."""
    name = "platform_sim_derive"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, Path(__file__).resolve().parent / "derive.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


derive = _load_derive()


@functools.lru_cache(maxsize=1)
def derive_moving_base() -> dict:
    """θ̈ on the moving base and the pieces it is made of (sympy expressions; cached).

    Returns:
        {"sym": symbols (those of ``derive.derive()`` plus BASE_NAMES), "K": the reduced
        kinetic energy, "U": the potential, "ddtheta": θ̈ in ARG_NAMES, BASE_NAMES and the
        parameters, "fixed": the fixed-base θ̈ of ``derive.py`` (exact c2, + sign)}.
    """
    import sympy as sp

    dv = derive.derive()
    s = dict(dv.sym)
    for n in BASE_NAMES:
        s[n] = sp.Symbol(n, real=True)
    psi, dpsi, ddpsi, dz, ddz = (s[n] for n in BASE_NAMES)
    th, al, S, thd, F = (s[n] for n in ("theta", "alpha", "S", "dtheta", "F"))
    a1, s1, a2, s2 = (s[n] for n in ("a1", "s1", "a2", "s2"))
    ald, Sd, thdd = s["dalpha"], s["dS"], s["ddtheta"]
    zsym = sp.Symbol("z", real=True)

    Rpsi = sp.Matrix([[sp.cos(psi), -sp.sin(psi)], [sp.sin(psi), sp.cos(psi)]])

    def inertial(r):
        return sp.Matrix([0, zsym]) + Rpsi * r

    def speed2(r):
        rI = inertial(r)
        v = rI.jacobian(dv.q) * dv.qd + sp.diff(rI, psi) * dpsi + sp.diff(rI, zsym) * dz
        return sp.expand((v.T * v)[0, 0])

    pos = dv.positions
    masses = ((s["m_p"], pos["A"]), (s["m_m"], pos["C"]), (s["m_sh"], pos["P"]), (s["m_l"], pos["L"]))
    K = sp.Rational(1, 2) * (
        sum((m * speed2(r) for m, r in masses), sp.S(0))
        + s["J_p22"] * (thd + dpsi) ** 2 + (s["J_m22"] + s["J_sh22"]) * (ald + dpsi) ** 2
    )
    U = s["g"] * sum((m * inertial(r)[1] for m, r in masses), sp.S(0)).subs(s["beta"], 0)
    on_loop = {ald: a1 * thd, Sd: s1 * thd}
    K_red = sp.expand(K.subs(on_loop))
    c_eff = sp.expand(sp.diff(dv.D["exact"].subs(on_loop), thd, 2))

    def loop_d(expr):  # d/dθ along the loop (α, S and their θ-derivatives follow θ)
        return sum((sp.diff(expr, x) * dx for x, dx in ((th, 1), (al, a1), (S, s1), (a1, a2), (s1, s2))), sp.S(0))

    Lag = K_red - U
    mom = sp.diff(Lag, thd)
    ddt_mom = (loop_d(mom) * thd + sp.diff(mom, thd) * thdd + sp.diff(mom, psi) * dpsi
               + sp.diff(mom, dpsi) * ddpsi + sp.diff(mom, zsym) * dz + sp.diff(mom, dz) * ddz)
    eq = ddt_mom - loop_d(Lag) + c_eff * thd - s1 * F
    J = sp.diff(eq, thdd)
    ddtheta = -eq.subs(thdd, 0) / J
    if zsym in ddtheta.free_symbols:  # the height of O cannot matter, only its acceleration
        raise AssertionError("z appears in the moving-base equation")
    return {"sym": s, "K": K_red, "U": U, "ddtheta": ddtheta, "fixed": dv.ddtheta[(1, "exact")]}


class Numeric:
    """θ̈ of :func:`derive_moving_base` as a numpy function of the state, base and parameters."""

    def __init__(self):
        import sympy as sp

        d = derive_moving_base()
        s = d["sym"]
        self.base = derive.Numeric()
        self._pnames = derive.PARAM_NAMES + derive.EXTRA_NAMES
        args = [s[n] for n in derive.ARG_NAMES + BASE_NAMES + self._pnames]
        self._dd = sp.lambdify(args, d["ddtheta"], modules="numpy", cse=True)

    def ddtheta(self, theta, dtheta, F, base: dict, vals: dict) -> np.ndarray:
        """θ̈ [rad/s²] at θ [rad], θ̇ [rad/s], F [N] and base inputs {BASE_NAMES: arrays}."""
        kin = self.base.kinematics(np.asarray(theta, dtype=float), vals)
        st = dict(kin, dtheta=np.asarray(dtheta, dtype=float), F=np.asarray(F, dtype=float))
        a = [st[n] for n in derive.ARG_NAMES] + [np.asarray(base.get(n, 0.0), dtype=float) for n in BASE_NAMES]
        return np.asarray(self._dd(*a, *(vals[n] for n in self._pnames)), dtype=float)


def sample(n: int = 2000, seed: int = 20261214) -> dict[str, np.ndarray]:
    """Random states: θ in ±25°, θ̇ in ±20 rad/s, F in ±0.5 N, ψ in ±10°, ψ̇ in ±5 rad/s,
    ψ̈ in ±200 rad/s², ż in ±0.5 m/s, z̈ in ±20 m/s²."""
    rng = np.random.default_rng(seed)
    u = lambda scale: rng.uniform(-1, 1, n) * scale  # noqa: E731
    return {"theta": u(math.radians(25)), "dtheta": u(20.0), "F": u(0.5), "psi": u(math.radians(10)),
            "dpsi": u(5.0), "ddpsi": u(200.0), "dz": u(0.5), "ddz": u(20.0)}


def _same(sp, a, b, psi) -> bool:
    """a == b for two quotients, by comparing expanded numerators and denominators (with
    sin²ψ = 1 − cos²ψ). sympy's simplify is far too slow on the full expression."""
    def canon(x):
        return sp.expand(sp.expand(x).subs(sp.sin(psi) ** 2, 1 - sp.cos(psi) ** 2))

    (na, da), (nb, db) = sp.fraction(sp.together(a)), sp.fraction(sp.together(b))
    if canon(da - db) == 0:
        return canon(na - nb) == 0
    return canon(na * db - nb * da) == 0


def report() -> str:
    """The symbolic checks quoted in docs/stabilize.md."""
    import sympy as sp

    d = derive_moving_base()
    s, dd = d["sym"], d["ddtheta"]
    psi = s["psi"]
    lines = []
    # Limit 1: massless motor and shaft, no payload, friction off, F = 0: φ̈ = θ̈ + ψ̈ = 0.
    free = {s[n]: 0 for n in ("m_m", "J_m22", "m_sh", "J_sh22", "m_l", "c1", "c2", "c3", "c4", "F")}
    lines.append("massless motor and shaft, friction off, F = 0: theta_ddot + psi_ddot = "
                 f"{sp.simplify(dd.subs(free) + s['ddpsi'])}")
    # Limit 2: a pure bounce is gravity g -> g + z_ddot in the fixed-base equation.
    still = {psi: 0, s["dpsi"]: 0, s["ddpsi"]: 0}
    fixed = d["fixed"].subs(s["beta"], 0).subs(s["g"], s["g"] + s["ddz"])
    lines.append("pure bounce equals the fixed-base equation with g -> g + z_ddot: "
                 f"{_same(sp, dd.subs(still), fixed, psi)}")
    # Limit 3: a still base at pitch ψ is the fixed-base equation with base tilt β = ψ.
    tilt = {s["dpsi"]: 0, s["ddpsi"]: 0, s["ddz"]: 0}
    lines.append("still base at pitch psi equals the fixed-base equation with base tilt beta = psi: "
                 f"{_same(sp, dd.subs(tilt), d['fixed'].subs(s['beta'], psi), psi)}")
    lines.append("theta_ddot does not depend on z_dot (the base's vertical speed does not act): "
                 f"{_same(sp, sp.diff(dd, s['dz']), sp.S(0), psi)}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(report())
