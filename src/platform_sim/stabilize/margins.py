"""Stability margins of the discrete loop, its computation delay included.

The loop is broken between the law's command and the actuator, the one point where the
``lqr`` and ``pid`` laws close a single loop (they feed back two measurements, φ and
φ̇), and the point an actuator's gain error or an extra delay acts on. The plant is the
ZOH-sampled linearization with its one period of delay (the actuator applies the last
command it received) and the integral of :func:`.controllers.loop_matrices`; the law
δF_k = −k (e, φ̇, ∫e, its own last command) keeps that last command in its own memory,
which an error at the actuator does not reach (:func:`loop`). With Φ, Γ, k of that
open loop, the loop gain is

    L(z) = k (z I − Φ)⁻¹ Γ,   S = 1 / (1 + L),   T = L / (1 + L),

on the unit circle z = e^{iωT_s} up to the Nyquist frequency. The LQR's memory term
gives the law a pole at z = −k₃ (k₃ its gain on its own last command). Where k₃ > 1 the
law itself is unstable, L has an unstable pole and the closed loop is stable with one
encirclement of −1; the margins below still measure how far the gain or phase at the
actuator may move. With the
``default`` sensors the gyro's first-order filter sits on φ̇: the state gains the
filter's last output f_{k−1}, and k acts on f_k = a f_{k−1} + (1 − a) φ̇_k (the gyro at
the control rate; the integrated angle passes φ unchanged). The sensors' other parts (the encoder, the
complementary filters, a base IMU) do not enter the linear loop: what they add is
either identity in φ or outside the loop (feedforward).

Margins are read off L(e^{iωT_s}) on a dense logarithmic grid, each crossing refined
with Brent's method:

- gain margin: 1/|L| at the phase crossovers (L real and negative) where |L| < 1, the
  smallest (the factor by which the loop gain may grow); ``gain_margin_low`` the same
  where |L| > 1 (the factor by which it may shrink), if any;
- phase margin: 180° + ∠L at the gain crossovers (|L| = 1), the smallest; the crossover
  frequency is that crossing's;
- delay margin: the smallest phase lag over crossover frequency, PM / ω_c (also in
  control periods), the classic figure; and, from the closed loop's eigenvalues, the
  whole periods of extra delay the loop takes (:func:`extra_periods_tolerated`), which
  for a discrete loop with a large gain at Nyquist is the smaller;
- |S|max and |T|max over the frequencies up to Nyquist, and |L| at Nyquist (a law whose
  gain there is large loses its stability to a period of extra delay).

``tests/test_stabilize_margins.py`` checks these against python-control's
``stability_margins`` and, exactly, against the closed-loop eigenvalues: at the gain
margin's factor the loop has a pole on the unit circle at the phase crossover frequency.
"""

from __future__ import annotations

import cmath
import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ..linearize import StateSpace
from . import controllers

GRID = 1500
"""Points of the logarithmic frequency grid (250 a decade: each crossing it brackets is
then refined by Brent's method)."""
F_MIN_HZ = 1e-3
"""Lowest frequency of the grid [Hz]."""


@dataclass(frozen=True)
class Loop:
    """The loop broken at the plant's input: L(z) = k (zI − Phi)⁻¹ Gam; rate [Hz]."""

    Phi: np.ndarray
    Gam: np.ndarray
    k: np.ndarray
    rate: float

    @functools.cached_property
    def _poles_residues(self):
        """L(z) = Σ r_i / (z − λ_i) (Phi diagonalized), or None where Phi's eigenvectors
        are too ill-conditioned for it (then L is solved for at each z)."""
        lam, V = np.linalg.eig(self.Phi)
        if np.linalg.cond(V) > 1e8:
            return None
        return lam, (self.k @ V) * np.linalg.solve(V, self.Gam[:, 0])

    def gain(self, freqs_hz) -> np.ndarray:
        """L(e^{iωT_s}) at each frequency [Hz] (complex, shaped like freqs_hz)."""
        f = np.atleast_1d(np.asarray(freqs_hz, dtype=float))
        z = np.exp(2j * math.pi * f / self.rate)
        pr = self._poles_residues
        if pr is not None:
            lam, r = pr
            return (r[None, :] / (z[:, None] - lam[None, :])).sum(axis=1).reshape(np.shape(freqs_hz))
        n = self.Phi.shape[0]
        M = z[:, None, None] * np.eye(n) - self.Phi[None]
        x = np.linalg.solve(M, np.broadcast_to(self.Gam[None].astype(complex), (f.size, n, 1)))
        return (self.k @ x[..., 0].T).reshape(np.shape(freqs_hz))

    def gain_at(self, f_hz: float) -> complex:
        """L at one frequency [Hz] (what the root finders call, many times)."""
        pr = self._poles_residues
        if pr is None:
            return complex(self.gain(np.array([f_hz]))[0])
        lam, r = pr
        return complex(np.sum(r / (cmath.exp(2j * math.pi * f_hz / self.rate) - lam)))

    @property
    def closed_loop_poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.Phi - self.Gam @ self.k[None, :])


def loop(ctrl: controllers.Controller, ss: StateSpace, gyro_bandwidth_hz: float | None = None) -> Loop:
    """The loop of a feedback law on the linear plant ``ss`` (its design model, or another
    plant), broken between the law's command and the actuator, with the gyro's
    first-order filter of that bandwidth [Hz] on φ̇ (None: the true rate, as with the
    ``ideal`` sensor).

    The state is (φ − φ_ref, φ̇[, δa], ∫e, d, p[, â][, f]): δa the plant's actuator lag
    (where it has one), d the command the actuator applies in the current period (the
    last one it received: the plant's delay), p the law's own memory of its last command
    (the LQR feeds it back; the actuator's gain does not act on it), â the law's estimate
    of a lag's state, which it propagates from p (where its design model has a lag), f
    the gyro filter's last output. Closed (the actuator receiving the law's command) on
    its design plant, this is the loop of :func:`.controllers.loop_matrices`.
    """
    Phi, Gam = controllers.loop_matrices(ss, ctrl.rate)  # (x, ∫e, d), the command into d
    m = Phi.shape[0]
    ke, kw, ka, ki, kp = ctrl.law()
    ip = m  # p
    ia = m + 1 if ctrl.lag is not None else None  # â
    size = m + 1 + (ia is not None) + (gyro_bandwidth_hz is not None)
    P = np.zeros((size, size))
    P[:m, :m] = Phi
    k = np.zeros(size)
    k[0], k[1], k[m - 2], k[ip] = ke, kw, ki, kp
    if ia is not None:
        k[ia] = ka
        P[ia, ia], P[ia, ip] = ctrl.lag  # â_{k+1} = α â_k + β p_k
    if gyro_bandwidth_hz is not None:
        a = math.exp(-2 * math.pi * gyro_bandwidth_hz / ctrl.rate)
        P[-1, 1], P[-1, -1] = 1 - a, a  # f_k = a f_{k−1} + (1 − a) φ̇_k
        k[1], k[-1] = kw * (1 - a), kw * a
    P[ip] = -k  # p_{k+1} = u_k = −k·state: the law's own memory
    G = np.zeros((size, 1))
    G[:m] = Gam
    return Loop(P, G, k, ctrl.rate)


class Margins(NamedTuple):
    """Stability margins (see the module's docstring); None where a crossing is absent."""

    stable: bool
    gain_margin: float | None
    gain_margin_db: float | None
    phase_crossover_hz: float | None
    gain_margin_low: float | None
    phase_margin_deg: float | None
    crossover_hz: float | None
    delay_margin_s: float | None
    delay_margin_periods: float | None
    extra_periods_tolerated: int
    s_max: float
    s_max_hz: float
    t_max: float
    t_max_hz: float
    nyquist_gain: float

    def to_json(self) -> dict:
        return {k: (None if v is None else (bool(v) if isinstance(v, (bool, np.bool_)) else
                                            int(v) if isinstance(v, int) else float(v)))
                for k, v in self._asdict().items()}


MAX_EXTRA_PERIODS = 20


def with_delay(lp: Loop, extra: int) -> np.ndarray:
    """The closed loop's poles with ``extra`` more whole periods of delay at the actuator."""
    n = lp.Phi.shape[0]
    N = n + extra
    A = np.zeros((N, N))
    A[:n, :n] = lp.Phi
    B = np.zeros((N, 1))
    if extra:
        A[:n, N - 1:N] = lp.Gam  # the oldest delayed command reaches the actuator
        A[n + 1:, n:N - 1] = np.eye(extra - 1)
        B[n, 0] = 1.0
    else:
        B[:n] = lp.Gam
    K = np.zeros(N)
    K[:n] = lp.k
    return np.linalg.eigvals(A - B @ K[None, :])


def extra_periods_tolerated(lp: Loop) -> int:
    """The most whole periods of extra delay the closed loop stays stable with (−1 if it
    is unstable as it is; MAX_EXTRA_PERIODS at most). For a discrete loop this, not PM/ω_c,
    is the delay it takes: a loop with a large gain at Nyquist (an LQR designed without a
    weight on its command's change, whose law has a pole near z = −1) loses its
    stability to one period that PM/ω_c would allow."""
    for d in range(MAX_EXTRA_PERIODS + 1):
        if not np.all(np.abs(with_delay(lp, d)) < 1):
            return d - 1
    return MAX_EXTRA_PERIODS


def grid(rate: float) -> np.ndarray:
    """The frequency grid [Hz], F_MIN_HZ to Nyquist."""
    return np.geomspace(F_MIN_HZ, rate / 2, GRID)


def _crossings(f, y, fn):
    """Refined roots of fn between grid points where y changes sign."""
    out = []
    for i in np.flatnonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0):
        a, b = fn(f[i]), fn(f[i + 1])
        if a * b < 0:  # (a sign that is round-off, e.g. Im L at Nyquist, is no crossing)
            out.append(brentq(fn, f[i], f[i + 1], xtol=1e-11 * f[i + 1], rtol=1e-11))
    return out


def _peak(lp: Loop, f, L, mag_fn):
    v = mag_fn(L)
    i = int(np.argmax(v))
    lo, hi = f[max(i - 1, 0)], f[min(i + 1, f.size - 1)]
    if hi > lo:
        res = minimize_scalar(lambda x: -float(mag_fn(lp.gain_at(x))), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-7 * hi})
        if -res.fun > v[i]:
            return float(-res.fun), float(res.x)
    return float(v[i]), float(f[i])


def margins(lp: Loop) -> Margins:  # noqa: C901
    """The margins of a loop (see the module's docstring)."""
    f = grid(lp.rate)
    L = lp.gain(f)
    stable = bool(np.all(np.abs(lp.closed_loop_poles) < 1))
    nyq = lp.rate / 2
    # Phase crossovers: L real and negative (Im L changes sign where Re L < 0), and
    # Nyquist itself, where L is real.
    phase_x = [x for x in _crossings(f, L.imag, lambda x: lp.gain_at(x).imag) if lp.gain_at(x).real < 0]
    if lp.gain_at(nyq).real < 0:
        phase_x.append(nyq)
    ratios = [(1.0 / abs(lp.gain_at(x)), x) for x in phase_x]
    upper = min((r for r in ratios if r[0] > 1), default=None)
    lower = max((r for r in ratios if r[0] < 1), default=None)
    gain_x = _crossings(f, np.abs(L) - 1, lambda x: abs(lp.gain_at(x)) - 1)
    # The phase lag that would put L on −1 at each gain crossover, in [0°, 360°).
    pms = [(math.degrees((cmath.phase(lp.gain_at(x)) + math.pi) % (2 * math.pi)), x) for x in gain_x]
    pm = min(pms, default=None)
    dm = min((p * math.pi / 180 / (2 * math.pi * x) for p, x in pms), default=None)
    s_max, s_hz = _peak(lp, f, L, lambda g: np.abs(1 / (1 + g)))
    t_max, t_hz = _peak(lp, f, L, lambda g: np.abs(g / (1 + g)))
    return Margins(
        stable=stable,
        gain_margin=upper[0] if upper else None,
        gain_margin_db=20 * math.log10(upper[0]) if upper else None,
        phase_crossover_hz=upper[1] if upper else None,
        gain_margin_low=lower[0] if lower else None,
        phase_margin_deg=pm[0] if pm else None,
        crossover_hz=pm[1] if pm else None,
        delay_margin_s=dm,
        delay_margin_periods=dm * lp.rate if dm is not None else None,
        extra_periods_tolerated=extra_periods_tolerated(lp),
        s_max=s_max, s_max_hz=s_hz, t_max=t_max, t_max_hz=t_hz, nyquist_gain=abs(lp.gain_at(nyq)),
    )
