"""The analytic model linearized about an equilibrium, for controller (LQR) design.

The paper's stated purpose for its model (§1) is a linearization about operating points.
With the state x = (θ, θ̇) and the input F, the analytic model
M θ̈ + ½ M' θ̇² + ∂U/∂θ + c_eff θ̇ = S' F has the equilibria (θ*, 0) held by the force

    F*(θ*) = ∂U/∂θ(θ*) / S'(θ*),

and about (θ*, 0, F*), with δx = x − (θ*, 0) and δF = F − F*,

    δẋ = A δx + B δF,   A = [[0, 1], [−k/M, −c_eff/M]],   B = [[0], [S'/M]],

where k = ∂²U/∂θ² − S'' F* is the stiffness at θ* under the constant force F*. (With an
actuator gain and offset, F* is the command whose applied force gain · F* + offset holds
the platform, and B carries the gain.) The terms
in θ̇² drop out at θ̇ = 0, and the force term S' F* − ∂U/∂θ vanishes at the equilibrium,
so these are the exact first derivatives of :func:`platform_sim.analytic.rhs`.

The working range is |θ*| ≤ 25° (:data:`THETA_RANGE`): the range of the paper's runs
and of the symbolic check of the model (``analytic/derive.py``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.linalg import expm

from . import analytic, kinematics
from .errors import InputError

THETA_RANGE = math.radians(25.0)
"""Largest |θ*| accepted [rad]: the paper's runs end at 25° (§5.3), beyond the ±13°
mechanism limit, and the analytic model is checked symbolically over ±25°."""


class StateSpace(NamedTuple):
    """The linear model δẋ = A δx + B δF, y = C δx + D δF about (θ*, 0, F*).

    Attributes:
        A: state matrix, shape (2, 2) [1/s², 1/s]; state δx = (θ − θ* [rad], θ̇ [rad/s]).
        B: input matrix, shape (2, 1) [rad/(N s²)]; input δF = F − F* [N].
        C: output matrix, shape (1, 2): the output is θ − θ* [rad].
        D: feedthrough, shape (1, 1), zero.
        theta_star: equilibrium angle θ* [rad].
        F_star: holding force F*(θ*) [N] (the command; with an actuator gain and offset
            the shaft exerts gain · F* + offset = ∂U/∂θ / S').
        M: generalized inertia M(θ*) [kg m²].
        c_eff: generalized viscous coefficient at θ* [N m s/rad].
        stiffness: k = ∂²U/∂θ² − S'' F_shaft [N m/rad], F_shaft the force the shaft
            exerts at equilibrium; k > 0 restores θ towards θ*.
        Q_per_F: S'(θ*) [m/rad].
        eigenvalues: the two poles of A [1/s], complex, shape (2,).
        wn: natural frequency sqrt(k/M) [rad/s]; NaN when k ≤ 0 (no oscillator).
        zeta: damping ratio c_eff / (2 sqrt(k M)); NaN when k ≤ 0.
        stable: True if θ* is asymptotically stable open loop (both poles in Re < 0).
        stability: "asymptotically stable", "marginally stable" (a pole on the
            imaginary axis, none to its right) or "unstable".
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    theta_star: float
    F_star: float
    M: float
    c_eff: float
    stiffness: float
    Q_per_F: float
    eigenvalues: np.ndarray
    wn: float
    zeta: float
    stable: bool
    stability: str

    def response(self, t, dx0=(0.0, 0.0), dF: float = 0.0) -> np.ndarray:
        """The linear response to an initial deviation and a force step.

        Args:
            t: times [s], shape (n,), t ≥ 0.
            dx0: initial deviation (θ − θ* [rad], θ̇ [rad/s]).
            dF: constant force deviation F − F* from t = 0 [N].

        Returns:
            δx(t), shape (n, 2): expm(A t) δx0 + ∫₀ᵗ expm(A s) ds B δF.
        """
        # The augmented matrix [[A, B dF], [0, 0]] carries the step input in its
        # exponential, so one expm per time gives both parts exactly.
        aug = np.zeros((3, 3))
        aug[:2, :2], aug[:2, 2] = self.A, self.B[:, 0] * dF
        z0 = np.array([dx0[0], dx0[1], 1.0], dtype=float)
        return np.array([(expm(aug * float(ti)) @ z0)[:2] for ti in np.atleast_1d(t)])


def _second_derivative_potential(theta: float, model: analytic.Model, kin: kinematics.Kinematics) -> float:
    """∂²U/∂θ² [N m/rad] of the motor body, shaft and payloads at θ.

    With w = (cos α, sin α) and u = (−sin α, cos α), w' = α' u and u' = −α' w:
    C'' = c (α'' u − α'² w) and, for the shaft CoM P = C + (S − S0) u,
    P'' = C'' + S'' u − 2 S' α' w − (S − S0)(α'' w + α'² u). A payload at A + R(θ) r
    has R(θ) r'' = −R(θ) r.
    """
    p = model.effective_params
    gx, gy = p.g * math.sin(model.base_tilt), p.g * math.cos(model.base_tilt)
    al, da, dda = float(kin.alpha), float(kin.dalpha), float(kin.ddalpha)
    dS, ddS, s = float(kin.dS), float(kin.ddS), float(kin.S) - kinematics.rest_length(p)
    w = np.array([math.cos(al), math.sin(al)])
    u = np.array([-math.sin(al), math.cos(al)])
    ddC = p.c * (dda * u - da**2 * w)
    ddP = ddC + ddS * u - 2 * dS * da * w - s * (dda * w + da**2 * u)
    g_dot = lambda v: gx * v[0] + gy * v[1]  # noqa: E731 — U = Σ m (gx x + gy y)
    ddU = p.m_m * g_dot(ddC) + p.m_sh * g_dot(ddP)
    for pl in model.payloads:
        rx = pl.x * math.cos(theta) - pl.y * math.sin(theta)
        ry = pl.x * math.sin(theta) + pl.y * math.cos(theta)
        ddU -= pl.mass * g_dot((rx, ry))
    return ddU


def check_theta(theta_star, model: analytic.Model = analytic.Model()) -> float:
    """Validates θ* [rad]; returns it as a float.

    Raises:
        InputError: if θ* is not a finite number or |θ*| > 25°.
        kinematics.LoopClosureError: if the loop cannot close at θ*.
    """
    try:
        theta = float(theta_star)
    except (TypeError, ValueError):
        raise InputError(f"theta* must be a number, got {theta_star!r}") from None
    if not math.isfinite(theta):
        raise InputError(f"theta* must be a finite angle, got {theta_star!r}")
    if abs(theta) > THETA_RANGE:
        raise InputError(
            f"theta* = {math.degrees(theta):g} deg is outside the working range "
            f"|theta*| <= {math.degrees(THETA_RANGE):g} deg of the linearization"
        )
    kinematics.check_closes(theta, model.effective_params)
    return theta


def _check_supported(theta: float, model: analytic.Model) -> None:
    """Rejects the model features that have no linearization about θ* (one line each)."""
    if model.extra_torque:
        raise InputError("linearize does not support a model with extra_torque terms (a joint spring or Stribeck friction)")
    if any(level > 0 for _, level in (*model.coulomb, *model.load_friction)):
        raise InputError("linearize does not support dry (coulomb) friction: it has no derivative at rest")
    if model.has_lag:
        raise InputError("linearize does not support an actuator lag (it adds a third state)")
    for stop in model.end_stops:
        if not stop.lower < theta < stop.upper:
            raise InputError(
                f"theta* = {math.degrees(theta):g} deg is not strictly between the end stops "
                f"[{math.degrees(stop.lower):g}, {math.degrees(stop.upper):g}] deg"
            )


def linearize(theta_star: float, model: analytic.Model = analytic.Model()) -> StateSpace:
    """The state-space model of the analytic model about the equilibrium θ*.

    Args:
        theta_star: equilibrium platform angle θ* [rad], |θ*| ≤ 25°.
        model: the analytic model: bodies, c2 variant, payloads, base tilt, extra viscous
            friction, actuator gain and offset (applied force = gain · F + offset), end
            stops not touched at θ*; gravity and friction through its params. Dry
            friction, an actuator lag and ``extra_torque`` terms are not supported.

    Returns:
        The :class:`StateSpace` about (θ*, θ̇ = 0, F*(θ*)).

    Raises:
        InputError: bad θ*, an unsupported model, or no holding force (S'(θ*) = 0 or a
            zero actuator gain).
        kinematics.LoopClosureError: if the loop cannot close at θ*.
    """
    theta = check_theta(theta_star, model)
    _check_supported(theta, model)
    p = model.effective_params
    kin = kinematics.evaluate(theta, p)
    T = analytic.terms(theta, model)
    M, dU, c_eff, dS = float(T.M), float(T.dU), float(T.c_eff), float(T.Q_per_F)
    gain, offset = float(model.actuator_gain), float(model.actuator_offset)
    # S' = 0 is the dead point where F cannot move θ: no force holds the platform there.
    if abs(dS) <= 1e-12 * max(p.a, p.b, p.c, p.d, p.e) or gain == 0:
        raise InputError(
            f"no holding force at theta* = {math.degrees(theta):g} deg: the motor has no leverage there "
            f"(dS/dtheta = {dS:.3g} m/rad, actuator gain {gain:g})"
        )
    applied = dU / dS  # the force the shaft must exert
    F_star = (applied - offset) / gain
    k = _second_derivative_potential(theta, model, kin) - float(kin.ddS) * applied

    # + 0.0 turns the −0.0 of a zero stiffness or damping into 0.0 for printing.
    A = np.array([[0.0, 1.0], [-k / M, -c_eff / M]]) + 0.0
    B = np.array([[0.0], [gain * dS / M]]) + 0.0
    eig = np.linalg.eigvals(A).astype(complex)
    eig = eig[np.argsort(eig.imag)]
    # Classify from k and c_eff (exact signs) rather than from rounded eigenvalues:
    # k > 0, c > 0: damped oscillator; c = 0 or k = 0 (with c > 0): a pole on the axis.
    if k > 0 and c_eff > 0:
        stability = "asymptotically stable"
    elif (k > 0 and c_eff == 0) or (k == 0 and c_eff > 0):
        stability = "marginally stable"
    else:
        stability = "unstable"
    wn = math.sqrt(k / M) if k > 0 else math.nan
    zeta = c_eff / (2 * math.sqrt(k * M)) if k > 0 else math.nan
    return StateSpace(
        A=A, B=B, C=np.array([[1.0, 0.0]]), D=np.zeros((1, 1)), theta_star=theta, F_star=F_star,
        M=M, c_eff=c_eff, stiffness=k, Q_per_F=dS, eigenvalues=eig + 0.0, wn=wn, zeta=zeta,
        stable=stability == "asymptotically stable", stability=stability,
    )
