"""The control laws of the bench: ``hold``, ``lqr`` and ``pid`` (CONVENTIONS §9).

Every law runs in discrete time at the control rate. The command computed from the
sample at t_k is applied from t_{k+1} to t_{k+2} (one period of computation delay). All
laws work on the camera's inertial angle φ = θ + ψ and its rate φ̇. They regulate φ to
φ_ref = θ_ref, the angle the camera has on a level, still base. The laws are vectorized
over a batch of plants: every array has shape (nbatch,).

- ``hold``: the constant holding force F* of the linearization about θ_ref
  (:func:`platform_sim.linearize.linearize`). It has no feedback.
- ``lqr``: the linearization about θ_ref, written in the inertial state. On a still base
  φ = θ, so the plant is the same (A, B). It is discretized with a zero-order hold at the
  control rate and augmented with the integral of the angle error and the delayed
  command. The gain comes from ``scipy.linalg.solve_discrete_are``, with a weight on the
  command's change from one period to the next (:func:`design_lqr`). The command is
  F* + δF with δF = −K (φ − φ_ref, φ̇[, â], ∫(φ − φ_ref), δF_prev), â the law's estimate
  of an actuator lag's state where the design model has one (:mod:`.design_model`).
- ``pid``: δF = −(k_p e + k_i ∫e + k_d φ̇), e = φ − φ_ref, with the derivative on the
  measured rate. The default gains place a 20 Hz, ζ = 0.7 PD on the plant's input gain
  S'/M, with the integral corner at a fifth of that.

Both feedback laws stop integrating while the command saturates (anti-windup). With a
base IMU, both can add the base-rate feedforward of :func:`feedforward_gains`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.linalg import solve_discrete_are

from .. import analytic
from ..errors import InputError
from ..linearize import StateSpace, linearize


class Sample(NamedTuple):
    """What the controller reads at a sample (arrays of shape (nbatch,)): φ [rad], φ̇
    [rad/s], with a base IMU the base's ψ [rad] and ψ̇ [rad/s] (else None), and the
    relative encoder's θ [rad] (None from a sensor that has none)."""

    phi: np.ndarray
    dphi: np.ndarray
    psi: np.ndarray | None = None
    dpsi: np.ndarray | None = None
    theta: np.ndarray | None = None


@dataclass
class Controller:
    """A discrete-time control law.

    Attributes:
        name: ``hold``, ``lqr`` or ``pid``.
        theta_ref: the reference angle θ_ref = φ_ref [rad].
        rate: control rate [Hz].
        F_star: the holding force at θ_ref [N].
        gains: the law's gains and weights, by name (written to metrics.json).
        feedforward: base-rate feedforward gains {"psi" [N/rad], "dpsi" [N s/rad],
            "ddpsi" [N s²/rad]}, used when the sample carries the base's ψ, ψ̇; or None.
        friction: the dry-friction feedforward {"force" [N], "source"}: ± force, the
            motor force that balances the friction the linear design left out
            (:mod:`.design_model`), switched by the sign of the relative rate θ̇, which
            the friction opposes: φ̇ − ψ̇ from the gyros (``source`` "base_imu"), or the
            direction of the encoder's last count change ("encoder"); or None.
        lag: with a design model that has an actuator lag (:mod:`.design_model`), the
            lag's state per period, (α, β): a_{k+1} = α a_k + β d_k, d_k the command
            applied during period k; the law propagates its own estimate of it from its
            commands (nothing measures it). None: no lag.
    """

    name: str
    theta_ref: float
    rate: float
    F_star: float
    gains: dict = field(default_factory=dict)
    feedforward: dict | None = None
    friction: dict | None = None
    lag: tuple[float, float] | None = None

    def start(self, nbatch: int | None) -> None:
        """Resets the law's memory for a batch of nbatch plants (None: one plant, whose
        samples are numpy scalars: see :mod:`.loop`)."""
        zero = 0.0 if nbatch is None else np.zeros(nbatch)
        self._integral = zero  # ∫(φ − φ_ref) dt up to the last sample [rad s]
        self._prev = zero  # δF applied after the last sample [N]
        self._lag_state = zero  # the law's estimate of the lag's state δa [N] (with a lag)
        self._pending = (zero, zero)
        self._last_dpsi = None
        self._last_enc, self._dir = None, zero
        self._step, self._interval, self._since = zero, zero, zero  # encoder counts: see _rate_sign

    def command(self, s: Sample) -> np.ndarray:
        """The unsaturated command [N] for the next period, shape (nbatch,) (or a scalar).
        The loop saturates it and reports what it applied with :meth:`command_applied`."""
        e = s.phi - self.theta_ref
        F = self.F_star + self._delta(e, s)
        if self.feedforward is not None:
            F = F + self._feedforward(s)
        if self.friction is not None:
            F = F + self.friction["force"] * self._rate_sign(s)
        self._pending = (e, F)
        return F

    def _rate_sign(self, s: Sample):
        """The sign of the relative rate θ̇, faded where θ̇ is small: smoothed over
        ±FRICTION_RATE_BAND with the gyros; from the encoder, the direction of its last
        count change times min(1, r̂ / ENCODER_RATE_BAND), r̂ = (that change) / (the
        samples since the change before it, or since it if that is longer) · rate, a
        rate estimate that falls as the counts slow towards a reversal."""
        if self.friction["source"] == "base_imu":
            return np.tanh((s.dphi - s.dpsi) / FRICTION_RATE_BAND)
        if self._last_enc is None:
            self._last_enc = s.theta
            return self._dir
        d = s.theta - self._last_enc
        self._last_enc = s.theta
        moved = d != 0  # (arithmetic, not np.where: a single plant's values are Python floats)
        self._dir = self._dir * (1 - moved) + 1.0 * (d > 0) - 1.0 * (d < 0)
        self._step = self._step * (1 - moved) + abs(d) * moved
        self._interval = self._interval * (1 - moved) + (self._since + 1) * moved  # samples between the last two
        self._since = (self._since + 1) * (1 - moved)  # samples since the last change
        periods = self._interval + (self._since - self._interval) * (self._since > self._interval)
        fade = self._step * self.rate / (ENCODER_RATE_BAND * (periods + (periods == 0)))
        return self._dir * (fade - (fade - 1) * (fade > 1))

    def _feedforward(self, s: Sample) -> np.ndarray | float:
        """−(k_ψ ψ + k_ψ̇ ψ̇ + k_ψ̈ ψ̈): the force that cancels the base's disturbance of φ
        in the linear model (:mod:`.rejection`); ψ̈ is the difference of the last two ψ̇.
        Called only with a feedforward (:meth:`command` checks)."""
        if s.dpsi is None:
            return 0.0
        dd = 0.0 * s.dpsi if self._last_dpsi is None else (s.dpsi - self._last_dpsi) * self.rate
        self._last_dpsi = s.dpsi
        g = self.feedforward
        return -(g["psi"] * s.psi + g["dpsi"] * s.dpsi + g["ddpsi"] * dd)

    def command_applied(self, F) -> None:
        """Records the command actually applied (saturated); the integral advances only
        where it was not clipped (anti-windup)."""
        e, raw = self._pending
        self._integral = self._integral + (F == raw) * (e / self.rate)
        if self.lag is not None:
            self._lag_state = self.lag[0] * self._lag_state + self.lag[1] * self._prev
        self._prev = F - self.F_star

    def _delta(self, e, s: Sample):
        return 0.0 * e

    def law(self) -> tuple[float, float, float, float, float]:
        """The feedback law as δF = −(k_e e + k_φ̇ φ̇ + k_a â + k_i ∫e + k_p δF_prev), â the
        law's estimate of the lag's state: (k_e, k_φ̇, k_a, k_i, k_p) (zeros for hold)."""
        return (0.0,) * 5


class Hold(Controller):
    """F = F*: no feedback."""


class LQR(Controller):
    def _delta(self, e, s):
        k0, k1, ka, k2, k3 = self._k
        return -(k0 * e + k1 * s.dphi + ka * self._lag_state + k2 * self._integral + k3 * self._prev)

    def start(self, nbatch):
        super().start(nbatch)
        self._k = self.law()  # Python floats: the loop is hot

    def law(self):
        K = [float(x) for x in self.gains["K"]]  # on ξ of loop_matrices: (e, φ̇[, δa], ∫e, δF_prev)
        return (K[0], K[1], K[2] if len(K) == 5 else 0.0, K[-2], K[-1])


class PID(Controller):
    def _delta(self, e, s):
        return -(self._kp * e + self._ki * self._integral + self._kd * s.dphi)

    def start(self, nbatch):
        super().start(nbatch)
        self._kp, self._ki, self._kd = (float(self.gains[k]) for k in ("kp", "ki", "kd"))

    def law(self):
        g = self.gains
        return (float(g["kp"]), float(g["kd"]), 0.0, float(g["ki"]), 0.0)


LQR_WEIGHTS = {"q_angle": 1.0 / math.radians(0.01) ** 2, "q_rate": 1.0 / math.radians(0.05) ** 2,
               "q_integral": 1.0 / (math.radians(0.01) * 0.006) ** 2, "r": 1.0 / 0.1**2, "r_delta": 1.0 / 0.002**2}
"""Default LQR weights: 1/(0.01°)² on the angle error [1/rad²], 1/(0.05 °/s)² on the rate
[s²/rad²], 1/(0.01° · 6 ms)² on the integral [1/(rad s)²], 1/(0.1 N)² on the force [1/N²]
and 1/(2 mN)² on the force's change from one period to the next [1/N²].

The rate weight dominates: blur is the rate, and a heavy rate weight makes the loop kill
a gait impact's rate jump as fast as the force limit allows (docs/stabilize.md §4). The
change weight keeps the law from answering each sample by undoing its last command
(see :func:`design_lqr`): at 1 kHz it moves the crossover from 81 to 61 Hz and buys two
extra periods of delay, GM 8.3 dB, PM 47° and |S|max 1.87 (with the gyro's filter;
without the change weight: no extra period, 7.7 dB, 46°, 1.93). The gait blur rises by
a tenth; the integral weight, three times the earlier 1/(0.01° · 10 ms)², pays the 2 Hz
attenuation back (docs/stabilize.md §3, "Stability margins")."""
FRICTION_RATE_BAND = math.radians(0.3)
"""Width of the smoothed sign of the relative rate in the friction feedforward [rad/s]:
about three times the gyros' rate noise at 1 kHz (0.11 °/s RMS), so that the noise near
a reversal does not switch the feedforward at random."""
ENCODER_RATE_BAND = math.radians(6.0)
"""Rate estimate [rad/s] from the encoder's count times above which the friction
feedforward is full, and below which it fades in proportion (:meth:`Controller._rate_sign`):
near a reversal the count's direction is that of the last change, wrong until the next
count (up to ~30 ms under the 1° 2 Hz pitch, 0.088° a count). On the demo chain (1° 2 Hz
pitch, 8 s) the camera's jitter / rate attenuation are 0.0104° / 0.0314 uncompensated,
0.0079° / 0.0361 with the unfaded sign, 0.0072° / 0.0291 faded at 6 °/s (0.0075° / 0.0305
at 4 °/s, 0.0073° / 0.0305 at 10 °/s, 0.0088° / 0.0311 at 25 °/s)."""
FRICTION_SOURCES = ("base_imu", "encoder")
PID_BANDWIDTH_HZ = 20.0
"""Natural frequency of the default PID's PD part [Hz]."""


def expm_small(M: np.ndarray) -> np.ndarray:
    """The matrix exponential of a small square matrix (real or complex): Taylor to order
    20 after scaling to a norm ≤ 1/2, then squared back (a truncation below 1e-25).

    ``scipy.linalg.expm`` gives the same to round-off, but its compiled Padé step hands
    3×3 products to a multithreaded BLAS, which on a busy machine took 18 ms a call (60 µs
    with one thread); the Monte Carlo discretizes each plant's loop, and here numpy's own
    small products take microseconds."""
    s = max(0, int(np.ceil(np.log2(max(np.abs(M).sum(axis=1).max(), 1e-300) / 0.5))))
    A = M / 2.0**s
    E = term = np.eye(M.shape[0], dtype=M.dtype)
    for k in range(1, 21):
        term = term @ A / k
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def discrete_plant(ss: StateSpace, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd): the ZOH discretization of (A, B) at the control rate (n states: 2, or 3
    with an actuator lag)."""
    n = ss.A.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n:] = ss.A, ss.B
    E = expm_small(aug / rate)
    return E[:n, :n], E[:n, n:]


def loop_matrices(ss: StateSpace, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """(Φ, Γ) of the sampled plant with the integrator and the one-period delay.

    State ξ_k = (φ_k − φ_ref, φ̇_k[, δa_k], ∫e at k, δF_{k−1}) (δa: an actuator lag's
    state, where the plant has one); input δF_k, applied from t_{k+1}.
    """
    Ad, Bd = discrete_plant(ss, rate)
    n = Ad.shape[0]
    Phi = np.zeros((n + 2, n + 2))
    Phi[:n, :n], Phi[:n, n + 1] = Ad, Bd[:, 0]
    Phi[n, 0], Phi[n, n] = 1.0 / rate, 1.0
    Gam = np.zeros((n + 2, 1))
    Gam[n + 1, 0] = 1.0
    return Phi, Gam


def design_lqr(ss: StateSpace, rate: float, weights: dict) -> np.ndarray:
    """The LQR gain K, shape (n + 2,), on ξ of :func:`loop_matrices`.

    The cost is Σ_k ξ_kᵀ Q ξ_k + r δF_k² + r_delta (δF_k − δF_{k−1})², the last term on
    the command's change over a period (ξ's last entry is δF_{k−1}: a cross term of the
    Riccati equation). Without it, the cheapest law for a plant with one period of delay
    answers each sample by nearly undoing its last command (K's last entry ~1: the law
    has a pole near z = −1), which makes its loop gain ~18 at Nyquist, and one more
    period of delay destabilizes it. The weight acts per period, not per second: it is
    the period-to-period alternation it damps, whatever the rate.

    Raises:
        InputError: weights for which the Riccati equation has no stabilizing solution
            in double precision (for example q_angle = 1e300: the gain depends on the
            weights' ratios only, and these span more than a double holds).
    """
    Phi, Gam = loop_matrices(ss, rate)
    n = Phi.shape[0] - 2  # the plant's states (a lag's state has no weight of its own)
    q = np.zeros(n + 2)
    q[0], q[1], q[n] = weights["q_angle"], weights["q_rate"], weights["q_integral"]
    rd = weights["r_delta"]  # on (δF_k − δF_{k−1})² [1/N²]
    scale = max(q.max(), weights["r"], rd)  # the gain depends on the ratios only
    Q = np.diag(q / scale)
    Q[-1, -1] += rd / scale
    R = np.array([[(weights["r"] + rd) / scale]])
    N = np.zeros((n + 2, 1))
    N[-1, 0] = -rd / scale  # the cross term 2 ξᵀ N δF
    try:
        with np.errstate(all="ignore"):
            P = solve_discrete_are(Phi, Gam, Q, R, s=N)
            K = np.linalg.solve(R + Gam.T @ P @ Gam, Gam.T @ P @ Phi + N.T)[0]
        ok = bool(np.all(np.isfinite(K))) and bool(np.all(np.abs(np.linalg.eigvals(Phi - Gam @ K[None, :])) < 1))
    except (np.linalg.LinAlgError, ValueError):
        ok = False
    if not ok:
        w = np.array([*q, weights["r"], rd])
        spread = w[w > 0].max() / w[w > 0].min()
        raise InputError(f"controller lqr: no stabilizing gain for these weights (their ratios span {spread:.3g}; "
                         "keep them within about 1e12 of each other)")
    return K


CONTROLLERS = ("hold", "lqr", "pid")


def feedforward_gains(theta_ref: float, model: analytic.Model = analytic.Model()) -> dict:
    """The base-rate feedforward gains about θ_ref: the force −(w M / S') that cancels
    w = ((k − g Σ m x')/M) ψ + (c/M) ψ̇ + (1 − N/M) ψ̈ (see :mod:`.rejection`)."""
    from .moving_base import base_terms

    ss = linearize(theta_ref, model)
    bt = base_terms(theta_ref, model)
    S1 = ss.Q_per_F * model.actuator_gain
    return {"psi": (ss.stiffness - model.effective_params.g * float(bt.mx)) / S1, "dpsi": ss.c_eff / S1,
            "ddpsi": (ss.M - float(bt.N)) / S1}


def make(name: str, theta_ref: float, rate: float, model: analytic.Model = analytic.Model(),
         ss: StateSpace | None = None, feedforward: bool = False, friction: dict | None = None,
         **overrides: float) -> Controller:
    """A controller designed on the analytic ``model`` linearized about θ_ref.

    Args:
        name: one of :data:`CONTROLLERS`.
        theta_ref: reference angle [rad].
        rate: control rate [Hz].
        model: the design model (it may differ from the plant).
        ss: a linearization about θ_ref to design on instead of ``model``'s (for
            example :func:`.design_model.linearize_model` of an MJCF file).
        feedforward: add base-rate feedforward (``lqr``, ``pid``; needs a base IMU in
            the samples), with gains from ``model`` (with ``ss``, the analytic model of
            the same plant: :func:`.design_model.analytic_model`).
        friction: the dry-friction feedforward (see :class:`Controller`), or None.
        overrides: LQR weights (``q_angle``, ``q_rate``, ``q_integral``, ``r``, ``r_delta``) or PID
            gains (``kp`` [N/rad], ``ki`` [N/(rad s)], ``kd`` [N s/rad]).

    Raises:
        InputError: unknown name or override, a non-finite or non-positive rate or weight.
    """
    if name not in CONTROLLERS:
        raise InputError(f"unknown controller {name!r} (one of {', '.join(CONTROLLERS)})")
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"control rate must be a positive number of Hz, got {rate!r}")
    if feedforward and name == "hold":
        raise InputError("controller hold has no feedforward (it uses no sensor)")
    ss = linearize(theta_ref, model) if ss is None else ss
    if friction is not None and (name == "hold" or friction.get("source") not in FRICTION_SOURCES):
        raise InputError("friction feedforward needs a feedback law and a rate source "
                         f"({', '.join(FRICTION_SOURCES)})")
    lag = None
    if ss.A.shape[0] == 3:  # an actuator lag: its state per period, from the discretization
        Ad, Bd = discrete_plant(ss, rate)
        lag = (float(Ad[2, 2]), float(Bd[2, 0]))
    base = dict(name=name, theta_ref=theta_ref, rate=rate, F_star=float(ss.F_star),
                feedforward=feedforward_gains(theta_ref, model) if feedforward else None, friction=friction, lag=lag)
    known = {"lqr": LQR_WEIGHTS, "pid": ("kp", "ki", "kd"), "hold": ()}[name]
    for k, v in overrides.items():
        if k not in known:
            raise InputError(f"controller {name}: unknown parameter {k!r}" + (f" (one of {', '.join(known)})" if known else ""))
        if not (math.isfinite(v) and v >= 0):
            raise InputError(f"controller {name}: {k} must be a finite number >= 0, got {v!r}")
    if name == "hold":
        return Hold(**base)
    if name == "lqr":
        w = {**LQR_WEIGHTS, **overrides}
        if w["r"] <= 0:
            raise InputError("controller lqr: r must be > 0")
        K = design_lqr(ss, rate, w)
        return LQR(**base, gains={**w, "K": K})
    b = float(ss.B[1, 0] if lag is None else ss.A[1, 2])  # δφ̈ per δF (or per δa) [rad/(N s²)]
    wn = 2 * math.pi * PID_BANDWIDTH_HZ
    g = {"kp": wn**2 / b, "kd": 2 * 0.7 * wn / b, "ki": wn**3 / (5 * b)}
    g.update(overrides)
    return PID(**base, gains=g)


def closed_loop_poles(ctrl: Controller, ss: StateSpace) -> np.ndarray:
    """The discrete closed-loop poles of the linear loop (LQR and PID) on its design
    plant ``ss`` (the law's estimate of a lag's state is then exact), |z| < 1 if stable."""
    Phi, Gam = loop_matrices(ss, ctrl.rate)
    return np.linalg.eigvals(Phi - Gam @ feedback_row(ctrl, ss.A.shape[0])[None, :])


def feedback_row(ctrl: Controller, n: int = 2) -> np.ndarray:
    """The law as δF_k = −k ξ_k on ξ of :func:`loop_matrices` of an n-state plant."""
    ke, kw, ka, ki, kp = ctrl.law()
    return np.array([ke, kw, *([ka] if n == 3 else []), ki, kp])
