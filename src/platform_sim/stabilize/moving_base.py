"""The analytic model on a moving base (CONVENTIONS §9), written for ``solve_ivp``.

The base rotates by ψ(t) about O and O moves vertically by z(t). θ, α, S stay relative to
the base. Seen from the base's (non-inertial) frame, the Lagrange equation of
:mod:`platform_sim.analytic` gains the inertial forces of that frame, and reads

    M θ̈ + ½ M' θ̇² + c_eff θ̇ = S' F − (g + z̈) (sin ψ Σ m x' + cos ψ Σ m y')
                                − N(θ) ψ̈ + ½ I_O'(θ) ψ̇²,

with every sum over the centres of mass r = (x, y) (base axes, origin O) of the motor
body, the shaft and any payload, ' = d/dθ along the loop, and

    N = J_p + (J_m + J_sh) α' + Σ m (x y' − y x')   (the base–platform coupling inertia),
    I_O = Σ m (x² + y²)                               (the inertia about O that varies).

The terms are, in order: gravity plus the base's vertical acceleration (O accelerating
upwards by z̈ weighs like g → g + z̈), seen in base axes turned by ψ (the static case is
the ``base_tilt`` of :mod:`platform_sim.analytic`); the Euler force −m ψ̈ k × r and the
rotors' −J ψ̈, whose generalized force is −N ψ̈; the centrifugal force m ψ̇² r, whose
generalized force is ψ̇² Σ m r·r' = ½ I_O' ψ̇². The Coriolis force −2 m ψ̇ k × ṙ does no
work along the one-degree-of-freedom loop (ṙ = r' θ̇ ⟂ k × r'), so it has no term.
Friction acts on the rates across the joints, which are relative rates: c_eff θ̇ is
unchanged. ``analytic/derive_moving_base.py`` derives the same equation symbolically
from the inertial kinetic energy; ``tests/test_stabilize_moving_base.py`` compares.

The camera's inertial angle is φ = θ + ψ.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple, Sequence, Union

import numpy as np
from scipy.integrate import solve_ivp

from .. import analytic, kinematics
from ..linearize import linearize
from .disturbances import Disturbance

ForceLike = Union[float, Callable[[float, float, float], float]]
"""A motor force [N]: a constant, or a function of (t, θ, θ̇)."""


class BaseTerms(NamedTuple):
    """The moving-base coefficients at θ (arrays shaped like θ).

    Attributes:
        N: coupling inertia [kg m²]: the generalized force of ψ̈ is −N ψ̈.
        dI: dI_O/dθ [kg m²/rad]: the generalized force of ψ̇ is ½ dI ψ̇².
        mx, my: Σ m x', Σ m y' over the centres of mass [kg m/rad]: gravity's lever.
    """

    N: np.ndarray
    dI: np.ndarray
    mx: np.ndarray
    my: np.ndarray


def _supported(model: analytic.Model) -> None:
    if (model.dry or model.end_stops or model.has_lag or model.extra_torque
            or model.eq44_sign != 1):
        raise ValueError(
            "the moving-base analytic model supports friction, payloads, gain, offset and tilt only "
            "(no dry friction, end stops, actuator lag, extra torques or the eq. (44) sign)"
        )


def base_terms(theta, model: analytic.Model) -> BaseTerms:
    """N, I_O' and the gravity levers at θ [rad] (float or array)."""
    p = model.effective_params
    theta = np.asarray(theta, dtype=float)
    kin = kinematics.evaluate(theta, p)
    pts = kinematics.points(theta, p)
    ca, sa, da, dS = np.cos(kin.alpha), np.sin(kin.alpha), kin.dalpha, kin.dS
    s = kin.S - kinematics.rest_length(p)
    # r' along the loop (as in analytic.terms): C' = c α' (−sin α, cos α), and the shaft's
    # P' = C' + S' u − (S − S0) α' (cos α, sin α).
    dC = np.stack([-p.c * sa * da, p.c * ca * da], -1)
    dP = dC + np.stack([-dS * sa - s * da * ca, dS * ca - s * da * sa], -1)
    bodies = [(p.m_m, pts["C"], dC), (p.m_sh, pts["shaft_com"], dP)]
    for pl in model.payloads:
        c, sn = np.cos(theta), np.sin(theta)
        r = np.stack([pl.x * c - pl.y * sn, p.a + pl.x * sn + pl.y * c], -1)
        dr = np.stack([-pl.x * sn - pl.y * c, pl.x * c - pl.y * sn], -1)
        bodies.append((pl.mass, r, dr))
    N = p.J_p22 + (p.J_m22 + p.J_sh22) * da
    dI = np.zeros_like(theta)
    mx, my = np.zeros_like(theta), np.zeros_like(theta)
    for m, r, dr in bodies:
        N = N + m * (r[..., 0] * dr[..., 1] - r[..., 1] * dr[..., 0])
        dI = dI + 2 * m * (r[..., 0] * dr[..., 0] + r[..., 1] * dr[..., 1])
        mx, my = mx + m * dr[..., 0], my + m * dr[..., 1]
    return BaseTerms(N, dI, mx, my)


def ddtheta(theta, dtheta, F, base, model: analytic.Model) -> np.ndarray:
    """θ̈ [rad/s²] on the moving base.

    Args:
        theta, dtheta: θ [rad], θ̇ [rad/s] (relative to the base), floats or arrays.
        F: commanded motor force [N] (the applied force is gain · F + offset).
        base: a :class:`~.disturbances.BaseState` (or any object with psi, dpsi, ddpsi,
            ddz) at the same time(s).
        model: the analytic model (see :func:`_supported` for what it may contain).
    """
    _supported(model)
    p = model.effective_params
    T = analytic.terms(theta, model)  # its dU (gravity) is unused: G below replaces it
    B = base_terms(theta, model)
    psi = np.asarray(base.psi) + model.base_tilt
    G = p.g + np.asarray(base.ddz)
    applied = model.actuator_gain * np.asarray(F, dtype=float) + model.actuator_offset
    Q = (
        T.Q_per_F * applied - 0.5 * T.dM * dtheta**2 - T.c_eff * dtheta
        - G * (np.sin(psi) * B.mx + np.cos(psi) * B.my)
        - B.N * np.asarray(base.ddpsi) + 0.5 * B.dI * np.asarray(base.dpsi) ** 2
    )
    return Q / T.M


def rhs(t: float, y: Sequence[float], model: analytic.Model, motion: Disturbance, force: ForceLike = 0.0) -> np.ndarray:
    """dy/dt for y = (θ, θ̇) on the base ``motion``; ``solve_ivp(rhs, ..., args=(model, motion, force))``."""
    theta, dtheta = float(y[0]), float(y[1])
    F = force(t, theta, dtheta) if callable(force) else float(force)
    return np.array([dtheta, float(ddtheta(theta, dtheta, F, motion.state(t), model))])


def impulse_jump(theta: float, dpsi_jump: float, model: analytic.Model, psi: float = 0.0,
                 dz_jump: float = 0.0) -> float:
    """The jump of θ̇ [rad/s] when the base's rates jump (an impact): ψ̇ by ``dpsi_jump``
    [rad/s] and ż by ``dz_jump`` [m/s], at base pitch ``psi`` [rad].

    Across the impulse only the terms in ψ̈ and z̈ of the moving-base equation are
    unbounded (θ, ψ, θ̇ and ψ̇ stay finite). Integrating it across gives

        M Δθ̇ = −N Δψ̇ − Δż (sin ψ' Σ m x' + cos ψ' Σ m y'),   ψ' = ψ + the base tilt:

    a jump of ż acts like an impulse of gravity on the mechanism, and jumps θ̇ too.
    """
    T = analytic.terms(theta, model)
    B = base_terms(theta, model)
    tilt = psi + model.base_tilt
    return float(-(B.N * dpsi_jump + dz_jump * (math.sin(tilt) * B.mx + math.cos(tilt) * B.my)) / T.M)


class Trajectory(NamedTuple):
    """A moving-base run: t [s], θ, θ̇ (relative), ψ, ψ̇ (base), φ = θ + ψ [rad], φ̇ [rad/s]."""

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    psi: np.ndarray
    dpsi: np.ndarray

    @property
    def phi(self) -> np.ndarray:
        return self.theta + self.psi

    @property
    def dphi(self) -> np.ndarray:
        return self.dtheta + self.dpsi


def simulate(
    model: analytic.Model,
    motion: Disturbance,
    theta0: float,
    force: ForceLike,
    t_eval: np.ndarray,
    *,
    dtheta0: float = 0.0,
    t0: float = 0.0,
    rtol: float = 1e-11,
    atol: float = 1e-13,
) -> Trajectory:
    """Integrates from (θ0, θ̇0) at t0 (DOP853), applying the base's impulses on the way.

    Args:
        model: the analytic model.
        motion: the base motion.
        theta0, dtheta0: initial relative angle [rad] and rate [rad/s] (default: at rest
            relative to the base).
        force: motor force (see :data:`ForceLike`).
        t_eval: output times [s], increasing, the last one the end of the run.
        t0: start time [s], ≤ t_eval[0]. An impulse at t0 is applied at the start; one
            at the end is not (the state at t_end is the one before it), so that runs
            chained period by period apply each impulse once.
        rtol, atol: tolerances of DOP853.
    """
    kinematics.check_closes(theta0, model.effective_params)
    t_eval = np.asarray(t_eval, dtype=float)
    t_end = float(t_eval[-1])
    eps = 1e-12 * max(1.0, abs(t_end))  # an impulse this close to t0 happens at t0
    inside = [i for i in motion.impulses if t0 - eps <= i.t < t_end - eps]
    cuts = [t0] + [i.t for i in inside if i.t > t0 + eps] + [t_end]
    y = np.array([theta0, dtheta0], dtype=float)
    out = np.empty((2, t_eval.size))
    for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:])):
        for imp in inside:
            if abs(imp.t - a) <= eps:
                y[1] += impulse_jump(y[0], imp.dpsi, model, float(motion.state(np.array([imp.t])).psi[0]), imp.dz)
        sel = (t_eval >= a) & ((t_eval < b) if k < len(cuts) - 2 else (t_eval <= b))
        if b > a:
            res = solve_ivp(rhs, (a, b), y, method="DOP853", args=(model, motion, force), rtol=rtol, atol=atol,
                            dense_output=True)
            if res.status < 0:
                raise RuntimeError(f"moving-base integration failed: {res.message}")
            if np.any(sel):
                out[:, sel] = res.sol(t_eval[sel])
            y = res.y[:, -1].copy()
        elif np.any(sel):
            out[:, sel] = y[:, None]
    base = motion.state(t_eval)
    return Trajectory(t_eval, out[0], out[1], np.asarray(base.psi), np.asarray(base.dpsi))


def holding_force(theta: float, model: analytic.Model) -> float:
    """F* [N]: the command that holds θ on a still base (``linearize``'s F*)."""
    return float(linearize(theta, model).F_star)
