"""The analytic Lagrangian model of the platform (paper §3-4), written for ``solve_ivp``.

The mechanism has one degree of freedom, θ. With α(θ) and S(θ) from the loop closure,
the Lagrange equation (eq. 56) reads

    M(θ) θ̈ + ½ M'(θ) θ̇² + ∂U/∂θ + c_eff(θ) θ̇ = S'(θ) F + Q_extra,

where (three-body, docs/conventions.md §1 and §3.2)

    M = J_p + (m_m c² + J_m + J_sh + m_sh (S − S0)²) α'² + m_sh (c α' + σ S')²,
    U = g [m_m (d + c sin α) + m_sh (d + c sin α + (S − S0) cos α)],

σ = +1 is the correct shaft speed of eq. (44) (σ = −1 is the paper's printed sign), and
the Rayleigh function of eq. (22) gives

    c_eff = c3 + c1 α'² + c2 κ² + c4 S'²,   κ = 1 − α' (``exact``) or κ = α' (``paper``).

The one-body model (eq. 26) is the same with the motor body and shaft massless. The state
is y = (θ, θ̇) [rad, rad/s]. Every function here is a plain function of (t, y, model).

The effects of docs/conventions.md §7 enter through fields of :class:`Model` whose defaults leave
the equation above unchanged:

- ``viscous``: extra viscous coefficients per joint, c_eff += coef · (∂rate/∂θ̇)².
- ``coulomb``: dry friction per joint. The generalized friction force is
  −Σ level_j |J_j(θ)| sgn(θ̇) while sliding (J_j = ∂rate_j/∂θ̇). It is treated as an exact
  stick/slip law, not regularized: :func:`simulate` integrates each sliding phase with a
  fixed sign and stops at θ̇ = 0 (an event); at rest it sticks while the other forces
  stay within the friction capacity Σ level_j |J_j|. MuJoCo's ``frictionloss`` with a
  stiff ``solreffriction`` and impedance 0.9999 is this law up to a creep of order
  1e-8 rad/s in the stuck phase, so no regularization is needed to match it.
- ``load_friction``: dry friction per pin whose level is arm · |F_J|, F_J the force the
  pin transmits (:mod:`platform_sim.reactions`, Newton–Euler of the three bodies). F_J
  depends on θ̈, so while sliding the level and θ̈ are solved together
  (:func:`reactions.sliding`); at rest the pin holds while the other forces stay within
  arm · |F_J| with the holding couple in F_J (:func:`reactions.stuck_capacity`). The
  phases are those of ``coulomb``.
- ``actuator_gain``, ``actuator_offset``, ``actuator_tau``: the applied force is
  gain · u + offset, where u = F without lag, and u follows F through 1/(tau s + 1)
  from u(0) = 0 with lag (u is then a third state, y = (θ, θ̇, u)). This is MuJoCo's
  motor with ``gainprm``, an affine ``biasprm`` and ``dyntype="filter"``.
- ``end_stops``: MuJoCo's soft joint limit, written in the reduced coordinate (see
  :class:`EndStop`); :func:`simulate` restarts the integration at the kinks of its
  force (contact, release), found as events.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Literal, NamedTuple, Sequence, Union

import numpy as np

from . import kinematics, reactions
from .kinematics import JOINTS
from .params import PAPER, Params
from .reference import THETA_STOP  # noqa: F401  (kept here for callers that import it from analytic)
from .trace import Trace

ForceLike = Union[float, Callable[[float], float]]


def solve_ivp(*args, **kwargs):
    """``scipy.integrate.solve_ivp``, imported on first use: scipy.integrate adds 0.4 s to
    the start of every command, most of which never integrate the analytic model."""
    from scipy.integrate import solve_ivp as integrate

    return integrate(*args, **kwargs)


@dataclass(frozen=True)
class Payload:
    """A point mass fixed to the platform (docs/conventions.md §7 ``payload``).

    Attributes:
        mass: [kg].
        x, y: position in the platform frame (origin A, x towards B) [m].
    """

    mass: float
    x: float = 0.0
    y: float = 0.0


@dataclass(frozen=True)
class EndStop:
    """Hard stops of the platform (docs/conventions.md §7 ``end_stop``), as MuJoCo limits them.

    MuJoCo's limit is a soft constraint: while θ is past a stop (distance r < 0, with
    r = upper − θ or θ − lower) and the constraint pushes, its force f ≥ 0 along J = ∓1
    solves f = (a_ref − J θ̈₀) / (A + R) with a_ref = −B J θ̇ − K d(r) r, A = 1/M(θ),
    B = 2 / (d_max τ), K = 1 / (d_max² τ² ζ²) and R = (1 − d)/d · w0. θ̈₀ is the
    acceleration without the stop, w0 = 1/(J_p22 + Σ payload m (x² + y²)) is MuJoCo's
    ``dof_invweight0`` of ``column_pivot`` (the platform's subtree), and d(r) is the
    ``solimp`` impedance, rising from d_min at r = 0 to d_max at |r| = width. With the
    loop closure hard, this is MuJoCo's constraint solution in the reduced coordinate θ.

    Attributes:
        lower, upper: stop angles [rad], lower < upper.
        timeconst: solref time constant τ [s].
        dampratio: solref damping ratio ζ [-].
        dmin, dmax, width, midpoint, power: solimp (width in rad).
    """

    lower: float
    upper: float
    timeconst: float = 1e-3
    dampratio: float = 1.0
    dmin: float = 1e-4
    dmax: float = 0.9999
    width: float = 2e-3
    midpoint: float = 0.5
    power: float = 2.0

    def __post_init__(self) -> None:
        if not self.lower < self.upper:
            raise ValueError(f"end stop: need lower < upper, got {self.lower!r} >= {self.upper!r}")
        if not (self.timeconst > 0 and self.dampratio > 0 and 0 < self.dmin <= self.dmax < 1):
            raise ValueError("end stop: need timeconst > 0, dampratio > 0 and 0 < dmin <= dmax < 1")

    def impedance(self, r: float) -> float:
        """MuJoCo's solimp sigmoid d(r) at constraint distance r [rad]."""
        lo, hi = (min(max(x, 1e-4), 0.9999) for x in (self.dmin, self.dmax))  # mjMINIMP, mjMAXIMP
        if lo == hi or self.width <= 1e-15:
            return 0.5 * (lo + hi)
        x = abs(r) / self.width
        if x >= 1:
            return hi
        if x <= 0:
            return lo
        p, m = self.power, self.midpoint
        if p == 1:
            y = x
        elif x <= m:
            y = x**p / m ** (p - 1)
        else:
            y = 1 - (1 - x) ** p / (1 - m) ** (p - 1)
        return lo + y * (hi - lo)


@dataclass(frozen=True)
class Model:
    """Which analytic model to integrate.

    Attributes:
        params: the mechanism's parameters.
        bodies: 3 for the three-body model (eq. 56), 1 for the one-body model (eq. 26).
        c2: ``"exact"`` damps the pin on θ̇ − α̇; ``"paper"`` on α̇ as eq. (22) prints it.
        eq44_sign: +1 for the correct shaft speed (c α̇ + Ṡ); −1 for eq. (44) as printed.
        payloads: point masses on the platform.
        base_tilt: counter-clockwise rotation of the base [rad]; gravity in base axes is
            −g (sin β, cos β).
        extra_torque: further generalized forces Q(t, θ, θ̇, kin) [N m], added on the right
            (the §7b joint springs and Stribeck excess, the moving base's inertial terms).
        viscous: ((joint, coef), ...): viscous friction added at a joint [N m s/rad, or
            N s/m at shaft_slide].
        coulomb: ((joint, level), ...): dry friction at a joint [N m, or N at shaft_slide].
        load_friction: ((pin, arm), ...): dry friction of level arm · |F_J| at a pin [m].
        actuator_gain: applied force per commanded force [-].
        actuator_offset: force added to the applied force [N].
        actuator_tau: time constant of the first-order actuator lag [s]; 0 is none.
        end_stops: hard stops of the platform (:class:`EndStop`).
    """

    params: Params = PAPER
    bodies: Literal[1, 3] = 3
    c2: Literal["exact", "paper"] = "exact"
    eq44_sign: Literal[1, -1] = 1
    payloads: tuple[Payload, ...] = ()
    base_tilt: float = 0.0
    extra_torque: tuple[Callable, ...] = field(default=(), compare=False)
    viscous: tuple[tuple[str, float], ...] = ()
    coulomb: tuple[tuple[str, float], ...] = ()
    load_friction: tuple[tuple[str, float], ...] = ()
    actuator_gain: float = 1.0
    actuator_offset: float = 0.0
    actuator_tau: float = 0.0
    end_stops: tuple[EndStop, ...] = ()

    def __post_init__(self) -> None:
        for label, pairs, joints in (("viscous", self.viscous, JOINTS), ("coulomb", self.coulomb, JOINTS),
                                     ("load_friction", self.load_friction, reactions.PINS)):
            for joint, value in pairs:
                if joint not in joints:
                    raise ValueError(f"{label}: unknown joint {joint!r} (one of {', '.join(joints)})")
                if not (math.isfinite(value) and value >= 0):
                    raise ValueError(f"{label} at {joint} must be a finite number >= 0, got {value!r}")
        if not (math.isfinite(self.actuator_tau) and self.actuator_tau >= 0):
            raise ValueError(f"actuator_tau must be >= 0, got {self.actuator_tau!r}")
        if self.bodies not in (1, 3):
            raise ValueError(f"bodies must be 1 or 3, got {self.bodies!r}")
        if self.c2 not in ("exact", "paper"):
            raise ValueError(f"c2 must be 'exact' or 'paper', got {self.c2!r}")
        if self.eq44_sign not in (1, -1):
            raise ValueError(f"eq44_sign must be +1 or -1, got {self.eq44_sign!r}")

    @property
    def effective_params(self) -> Params:
        return self.params.one_body() if self.bodies == 1 else self.params

    @property
    def has_lag(self) -> bool:
        """The actuator filter state u is part of the state (y = (θ, θ̇, u))."""
        return self.actuator_tau > 0

    @property
    def is_smooth(self) -> bool:
        """No dry friction and no stops: one ``solve_ivp`` call integrates it exactly."""
        return not self.dry and not self.end_stops

    @property
    def dry(self) -> bool:
        """It has dry friction (stick/slip phases)."""
        return bool(self.coulomb or self.load_friction)


class Terms(NamedTuple):
    """The coefficients of the equation of motion at θ (arrays shaped like θ).

    Attributes:
        M: generalized inertia [kg m²].  dM: dM/dθ [kg m²/rad].
        dU: ∂U/∂θ [N m].  c_eff: generalized viscous coefficient [N m s/rad].
        Q_per_F: generalized force per unit motor force, S'(θ) [m/rad].
    """

    M: np.ndarray
    dM: np.ndarray
    dU: np.ndarray
    c_eff: np.ndarray
    Q_per_F: np.ndarray


def joint_rate_jacobians(kin: kinematics.Kinematics) -> dict[str, np.ndarray]:
    """∂(rate across each joint)/∂θ̇ (docs/conventions.md §7), keyed by joint name."""
    one = np.ones_like(kin.dalpha)
    return {
        "column_pivot": one,
        "motor_pivot": kin.dalpha,
        "shaft_pin": one - kin.dalpha,
        "shaft_slide": kin.dS,
    }


def terms(theta, model: Model) -> Terms:
    """Evaluates M, M', ∂U/∂θ, c_eff and S' at θ [rad] (float or array)."""
    p = model.effective_params
    kin = kinematics.evaluate(theta, p)
    S0 = kinematics.rest_length(p)
    da, dda, dS, ddS = kin.dalpha, kin.ddalpha, kin.dS, kin.ddS
    s = kin.S - S0
    sig = model.eq44_sign

    rot = p.m_m * p.c**2 + p.J_m22 + p.J_sh22 + p.m_sh * s**2
    lin = p.c * da + sig * dS
    M = p.J_p22 + rot * da**2 + p.m_sh * lin**2
    dM = 2 * rot * da * dda + 2 * p.m_sh * s * dS * da**2 + 2 * p.m_sh * lin * (p.c * dda + sig * ddS)

    # Gravity in base axes is -g (sin β, cos β): U = g Σ m (sin β x + cos β y).
    gx, gy = p.g * math.sin(model.base_tilt), p.g * math.cos(model.base_tilt)
    ca, sa = np.cos(kin.alpha), np.sin(kin.alpha)
    # d/dθ of the CoM positions: C' = c α' (−sin α, cos α); shaft adds S' u − s α' (cos α, sin α).
    dC = (-p.c * sa * da, p.c * ca * da)
    dSh = (dC[0] - dS * sa - s * da * ca, dC[1] + dS * ca - s * da * sa)
    dU = p.m_m * (gx * dC[0] + gy * dC[1]) + p.m_sh * (gx * dSh[0] + gy * dSh[1])

    theta = np.asarray(theta, dtype=float)
    for pl in model.payloads:
        r2 = pl.x**2 + pl.y**2
        M = M + pl.mass * r2
        # Payload at A + R(θ)(x, y): its position's θ-derivative is R(θ)(−y, x).
        dpx = -pl.x * np.sin(theta) - pl.y * np.cos(theta)
        dpy = pl.x * np.cos(theta) - pl.y * np.sin(theta)
        dU = dU + pl.mass * (gx * dpx + gy * dpy)

    jac = joint_rate_jacobians(kin)
    kappa = jac["shaft_pin"] if model.c2 == "exact" else da
    c_eff = p.c3 + p.c1 * da**2 + p.c2 * kappa**2 + p.c4 * dS**2
    for joint, coef in model.viscous:  # physical joints damp their true rate
        c_eff = c_eff + coef * jac[joint] ** 2
    return Terms(M, dM, dU, c_eff, dS)


def _force_fn(force: ForceLike) -> Callable[[float], float]:
    if callable(force):
        return force
    value = float(force)
    return lambda t: value


def rhs(t: float, y: Sequence[float], model: Model, force: ForceLike = 0.0) -> np.ndarray:
    """dy/dt for y = (θ, θ̇), ready for ``solve_ivp(rhs, ..., args=(model, force))``.

    With an actuator lag the state is y = (θ, θ̇, u) (see :class:`Model`). Dry friction
    and stops are evaluated by their instantaneous law: friction −level |J| sgn(θ̇), and,
    at θ̇ = 0, sticking while the other forces stay within its capacity; a stop pushes
    while θ is past it and its force is positive. :func:`simulate` integrates these
    non-smooth laws phase by phase instead.

    Args:
        t: time [s].
        y: state (θ [rad], θ̇ [rad/s][, u [N]]).
        model: which model (see :class:`Model`).
        force: motor force F [N], a constant or a function of t.

    Returns:
        (θ̇, θ̈[, u̇]), shape (2,) or (3,).
    """
    if not (model.has_lag or model.dry or model.end_stops or model.actuator_gain != 1.0
            or model.actuator_offset != 0.0):
        theta, dtheta = float(y[0]), float(y[1])
        T = terms(theta, model)
        Q = float(T.Q_per_F) * _force_fn(force)(t)
        if model.extra_torque:
            kin = kinematics.evaluate(theta, model.effective_params)
            Q += sum(float(f(t, theta, dtheta, kin)) for f in model.extra_torque)
        ddtheta = (Q - 0.5 * float(T.dM) * dtheta**2 - float(T.dU) - float(T.c_eff) * dtheta) / float(T.M)
        return np.array([dtheta, ddtheta])
    return _Dynamics(model, _force_fn(force)).rhs(t, y)


STICK_TOL = 1e-9
"""Relative margin of the stick test: at rest the friction holds while |Q| <= cap (1 + tol),
and breaks away when |Q| = cap (1 + 2 tol), so that each phase starts strictly inside
its own regime and its ending event cannot be missed."""


class _Dynamics:
    """The equation of motion with the non-smooth effects.

    Dry friction is a mode fixed for a phase: ``mode`` is the sliding direction (+1, −1),
    0 for stuck, or None (no dry friction). The stops are evaluated by their
    instantaneous law (their force is continuous, thanks to the impedance ramp; only its
    slope jumps), and events at their kinks only split the integration. The stop sides
    are (stop, +1) for the upper and (stop, −1) for the lower stop.
    """

    def __init__(self, model: Model, force_fn: Callable[[float], float]):
        self.model, self.force_fn = model, force_fn
        self.sides = [(st, side) for st in model.end_stops for side in (1, -1)]
        p = model.effective_params
        # MuJoCo's dof_invweight0 of column_pivot: the platform's subtree at qpos0.
        self.w0 = 1.0 / (p.J_p22 + sum(pl.mass * (pl.x**2 + pl.y**2) for pl in model.payloads))

    def parts(self, t: float, y) -> tuple[float, float, float, float | None]:
        """(M, Q, capacity, u̇): inertia [kg m²], every generalized force but dry
        friction and stops [N m], the dry friction capacity Σ level_j |J_j| [N m], and the
        filter rate [N/s] (None without lag)."""
        m = self.model
        theta, dtheta = float(y[0]), float(y[1])
        T = terms(theta, m)
        F = float(self.force_fn(t))
        if m.has_lag:
            u, du = float(y[2]), (F - float(y[2])) / m.actuator_tau
        else:
            u, du = F, None
        applied = m.actuator_gain * u + m.actuator_offset
        Q = float(T.Q_per_F) * applied - 0.5 * float(T.dM) * dtheta**2 - float(T.dU) - float(T.c_eff) * dtheta
        cap = 0.0
        if m.extra_torque or m.coulomb:
            kin = kinematics.evaluate(theta, m.effective_params)
            Q += sum(float(f(t, theta, dtheta, kin)) for f in m.extra_torque)
            jac = joint_rate_jacobians(kin)
            cap = sum(level * abs(float(jac[joint])) for joint, level in m.coulomb)
        return float(T.M), Q, cap, du

    def stop_push(self, k: int, theta: float, dtheta: float, a0: float, M: float) -> tuple[float, float]:
        """(h, Q_stop) of stop side k: h > 0 iff the side is penetrated and pushes (its
        kinks are the zeros of h); Q_stop the generalized force it applies then [N m]
        (see :class:`EndStop`)."""
        st, side = self.sides[k]
        bound = st.upper if side > 0 else st.lower
        r = side * (bound - theta)  # the constraint distance, < 0 when penetrated
        J = -float(side)
        d, dmax, tc, zeta = st.impedance(r), min(max(st.dmax, 1e-4), 0.9999), st.timeconst, st.dampratio
        B, K = 2.0 / (dmax * tc), 1.0 / (dmax * dmax * tc * tc * zeta * zeta)
        aref = -B * J * dtheta - K * d * r
        drive = aref - J * a0
        f = drive / (1.0 / M + (1.0 - d) / d * self.w0)
        return min(-r, drive), J * f

    def stops(self, theta: float, dtheta: float, a0: float, M: float) -> float:
        """The generalized force of every stop that pushes [N m]."""
        total = 0.0
        for k in range(len(self.sides)):
            h, q = self.stop_push(k, theta, dtheta, a0, M)
            if h > 0:
                total += q
        return total

    def stick_force(self, t: float, y) -> tuple[float, float]:
        """(Q_other, capacity) at rest: what the friction has to hold, and what it can."""
        M, Q, cap, _ = self.parts(t, y)
        Q += self.stops(y[0], 0.0, Q / M, M)
        if self.model.load_friction:
            kin = kinematics.evaluate(float(y[0]), self.model.effective_params)
            cap += reactions.stuck_capacity(self.model, float(y[0]), kin, Q)
        return Q, cap

    def rest_mode(self, t: float, y) -> int:
        """The friction mode at θ̇ = 0: ±1 to slide off in that direction, 0 to stick."""
        Q, cap = self.stick_force(t, y)
        return 0 if abs(Q) <= cap * (1 + STICK_TOL) else (1 if Q > 0 else -1)

    def mode_at(self, t: float, y) -> int | None:
        if not self.model.dry:
            return None
        return (1 if y[1] > 0 else -1) if y[1] != 0 else self.rest_mode(t, y)

    def accel(self, t, y, mode) -> tuple[float, float | None]:
        M, Q, cap, du = self.parts(t, y)
        if mode == 0:
            return 0.0, du
        if self.model.load_friction:
            kin = kinematics.evaluate(float(y[0]), self.model.effective_params)
            Q = M * reactions.sliding(self.model, float(y[0]), float(y[1]), kin, M, Q, cap, mode)[0]
        else:
            Q -= cap * (mode or 0)
        return (Q + self.stops(y[0], y[1], Q / M, M)) / M, du

    def rhs(self, t, y, mode=...) -> np.ndarray:
        if mode is ...:
            mode = self.mode_at(t, y)
        dd, du = self.accel(t, y, mode)
        dtheta = 0.0 if mode == 0 else float(y[1])
        return np.array([dtheta, dd] if du is None else [dtheta, dd, du])

    def events(self, mode, with_range: bool) -> list[tuple[tuple, Callable]]:
        """(key, event function) of every event that ends a phase in ``mode``."""
        out = []
        if with_range:
            out.append((("range",), _stop_event))
        if mode in (1, -1):  # sliding ends when θ̇ reaches 0
            ev = lambda tt, yy, *_: yy[1]  # noqa: E731
            ev.terminal, ev.direction = True, -mode
            out.append((("rest",), ev))
        elif mode == 0:  # stuck until the other forces exceed the capacity
            def ev(tt, yy, *_):
                Q, cap = self.stick_force(tt, yy)
                return abs(Q) - cap * (1 + 2 * STICK_TOL)
            ev.terminal, ev.direction = True, 1
            out.append((("breakaway",), ev))
        for k in range(len(self.sides)):
            def ev(tt, yy, *_, k=k):
                M, Q, cap, _ = self.parts(tt, yy)
                return self.stop_push(k, yy[0], 0.0 if mode == 0 else yy[1], (Q - cap * (mode or 0)) / M, M)[0]
            ev.terminal, ev.direction = True, 0
            out.append((("stop", k), ev))
        return out


def energy(y, model: Model) -> np.ndarray:
    """Total mechanical energy ½ M θ̇² + U [J] for states y of shape (2,) or (n, 2).

    U is measured from the configuration θ = 0 (constant offsets drop out of any drift).
    """
    y = np.asarray(y, dtype=float)
    theta, dtheta = y[..., 0], y[..., 1]
    return 0.5 * terms(theta, model).M * dtheta**2 + potential(theta, model)


def potential(theta, model: Model) -> np.ndarray:
    """Potential energy U(θ) [J] of motor body, shaft and payloads (zero-level y = 0)."""
    p = model.effective_params
    theta = np.asarray(theta, dtype=float)
    pts = kinematics.points(theta, p)
    gx, gy = p.g * math.sin(model.base_tilt), p.g * math.cos(model.base_tilt)

    def u(m, xy):
        return m * (gx * xy[..., 0] + gy * xy[..., 1])

    U = u(p.m_m, pts["C"]) + u(p.m_sh, pts["shaft_com"])
    for pl in model.payloads:
        px = pl.x * np.cos(theta) - pl.y * np.sin(theta)
        py = p.a + pl.x * np.sin(theta) + pl.y * np.cos(theta)
        U = U + pl.mass * (gx * px + gy * py)
    return U


def _stop_event(t, y, *args):
    return abs(y[0]) - THETA_STOP


_stop_event.terminal = True


def simulate(
    model: Model,
    theta0: float,
    force: ForceLike = 0.0,
    *,
    t_end: float | None = None,
    t_max: float = 5.0,
    t_eval: np.ndarray | None = None,
    rtol: float = 1e-12,
    atol: float = 1e-14,
) -> Trace:
    """Integrates the analytic model from rest at θ0.

    Args:
        model: which model.
        theta0: initial platform angle [rad].
        force: motor force F [N], a constant or a function of t.
        t_end: end time [s]; if None, the run stops when |θ| reaches 25° (or at t_max).
        t_max: longest run when t_end is None [s].
        t_eval: times at which to report the state [s]; default: the solver's steps.
        rtol, atol: tolerances of DOP853.

    Models with dry friction or stops are integrated phase by phase (see
    :class:`_Dynamics`): each phase ends at an event (θ̇ = 0, break-away, a stop's
    contact or release) and the next starts from its end state, so that DOP853 never
    steps across a kink of the right-hand side.

    Returns:
        The run as a :class:`~platform_sim.trace.Trace` with ``dtheta`` and ``sol``, the
        dense output (rows θ, θ̇ and, with a lag, the actuator state u; piecewise over the
        phases of a non-smooth model).
    """
    kinematics.check_closes(theta0, model.effective_params)
    if not model.is_smooth:
        return _simulate_phased(model, theta0, force, t_end, t_max, t_eval, rtol, atol)
    y0 = [theta0, 0.0] + ([0.0] if model.has_lag else [])
    events = None if t_end is not None else _stop_event
    span = (0.0, t_end if t_end is not None else t_max)
    res = solve_ivp(
        rhs, span, y0, method="DOP853", args=(model, force), rtol=rtol, atol=atol,
        events=events, dense_output=True,
    )
    if res.status < 0:
        raise RuntimeError(f"analytic integration failed: {res.message}")
    if t_eval is None:
        return Trace(res.t, res.y[0], res.y[1], sol=res.sol)
    t_eval = np.asarray(t_eval, dtype=float)
    t_eval = t_eval[t_eval <= res.t[-1]]
    y = res.sol(t_eval) if t_eval.size else np.empty((2, 0))
    return Trace(t_eval, y[0], y[1], sol=res.sol)


MAX_PHASES = 10_000
"""Most phases (stick/slip, stop contact) one run may have before it counts as chattering."""


class _PiecewiseSolution:
    """Dense output over consecutive phases; called like an ``OdeSolution``."""

    def __init__(self, starts: list[float], sols: list):
        self.starts, self.sols = np.asarray(starts), sols

    def __call__(self, t):
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        idx = np.clip(np.searchsorted(self.starts, t_arr, side="right") - 1, 0, len(self.sols) - 1)
        out = np.empty((self.sols[0](self.starts[0]).shape[0], t_arr.size))
        for k in np.unique(idx):
            out[:, idx == k] = self.sols[k](t_arr[idx == k]).reshape(out.shape[0], -1)
        return out[:, 0] if np.ndim(t) == 0 else out


def _simulate_phased(model, theta0, force, t_end, t_max, t_eval, rtol, atol) -> Trace:
    dyn = _Dynamics(model, _force_fn(force))
    t, t_final = 0.0, (t_end if t_end is not None else t_max)
    y = np.array([theta0, 0.0] + ([0.0] if model.has_lag else []))
    mode = dyn.mode_at(t, y)
    masked: set = set()
    starts, sols, ts, ys = [], [], [], []
    for _ in range(MAX_PHASES):
        keyed = [(key, ev) for key, ev in dyn.events(mode, t_end is None) if key not in masked]
        res = solve_ivp(
            dyn.rhs, (t, t_final), y, method="DOP853", args=(mode,), rtol=rtol, atol=atol,
            events=[ev for _, ev in keyed] or None, dense_output=True,
        )
        if res.status < 0:
            raise RuntimeError(f"analytic integration failed: {res.message}")
        starts.append(t)
        sols.append(res.sol)
        first = 0 if not ts else 1  # a phase's first sample repeats the last one's end
        ts.append(res.t[first:])
        ys.append(res.y[:, first:])
        if res.status == 0:
            break
        fired = [keyed[i][0] for i, te in enumerate(res.t_events) if te.size and te[-1] == res.t[-1]]
        key = fired[0]
        if key == ("range",):
            break
        # An event at the phase's very start is the one just handled, seen again: mask it
        # for one phase so the integration moves on.
        masked = {key} if res.t[-1] <= t else set()
        t, y = float(res.t[-1]), res.y[:, -1].copy()
        if key == ("rest",):
            y[1] = 0.0
            mode = dyn.rest_mode(t, y)
        elif key == ("breakaway",):
            Q, cap = dyn.stick_force(t, y)
            mode = 1 if Q > 0 else -1
        # a stop's kink changes nothing but the integration's restart
    else:
        raise RuntimeError(f"analytic integration chattered: more than {MAX_PHASES} stick/slip or stop phases")
    sol = _PiecewiseSolution(starts, sols)
    t_all, y_all = np.concatenate(ts), np.concatenate(ys, axis=1)
    if t_eval is None:
        return Trace(t_all, y_all[0], y_all[1], sol=sol)
    t_eval = np.asarray(t_eval, dtype=float)
    t_eval = t_eval[t_eval <= t_all[-1]]
    y = sol(t_eval) if t_eval.size else np.empty((len(y_all), 0))
    return Trace(t_eval, y[0], y[1], sol=sol)
