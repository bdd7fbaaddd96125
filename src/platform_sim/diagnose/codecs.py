"""Parameter codecs: one effect's values in the optimizer's scaled coordinates and back."""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from .candidates import Candidate, candidate_bounds
from .runs import Series


class Codec:
    """Maps one effect's values to the optimizer's scaled coordinates and back.

    z = value / scale, with the registry's ``ParamInfo.scale``, so that every coordinate
    is of order one where the effect is of its typical size. Values are clipped into the
    candidate's fit bounds (:func:`candidate_bounds`) both ways.

    Args:
        c: the candidate.
        series: the measured runs (end-stop bounds depend on their initial angles).
        dt: the fit's timestep [s] (a lag's lower bound depends on it).
    """

    def __init__(self, c: Candidate, series: Sequence[Series], dt: float):
        self.c = c
        self.names = [pi.name for pi in c.params]
        self.scales = np.array([pi.scale for pi in c.params], dtype=float)
        self.bounds = candidate_bounds(c, series, dt)
        self.labels = [f"{c}.{n}" for n in self.names]

    @property
    def size(self) -> int:
        return len(self.names)

    def z_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds in scaled coordinates, each of shape (size,)."""
        lo = np.array([b.lo for b in self.bounds]) / self.scales
        hi = np.array([b.hi for b in self.bounds]) / self.scales
        return lo, hi

    def clip(self, values: Mapping[str, float]) -> dict[str, float]:
        return {n: float(min(max(values[n], b.lo), b.hi)) for n, b in zip(self.names, self.bounds)}

    def encode(self, values: Mapping[str, float]) -> np.ndarray:
        """Values [registry units] → z, shape (size,)."""
        v = self.clip(values)
        return np.array([v[n] for n in self.names]) / self.scales

    def decode(self, z: np.ndarray) -> dict[str, float]:
        """z, shape (size,) → values [registry units]."""
        return self.clip({n: float(x) * s for n, x, s in zip(self.names, z, self.scales)})


class PayloadCodec(Codec):
    """A payload as (m, m·x, m·y): its gravity torque is linear in the last two and its
    inertia m (x² + y²) follows; in (m, x, y) the fit crawls along the valley m·x = const.
    The mass is kept ≥ 1e-4 of its scale so that x and y stay defined."""

    def __init__(self, c: Candidate, series: Sequence[Series], dt: float):
        super().__init__(c, series, dt)
        (m_lo, m_hi), (x_lo, x_hi), (y_lo, y_hi) = self.bounds
        sm, sx, sy = self.scales
        self.m_min = max(m_lo, 1e-4 * sm)
        self._zb = (
            np.array([self.m_min / sm, m_hi * x_lo / (sm * sx), m_hi * y_lo / (sm * sy)]),
            np.array([m_hi / sm, m_hi * x_hi / (sm * sx), m_hi * y_hi / (sm * sy)]),
        )
        self.labels = [f"{c}.mass", f"{c}.mass*x", f"{c}.mass*y"]

    def z_bounds(self):
        return self._zb

    def encode(self, values):
        v = self.clip(values)
        m = max(v["mass"], self.m_min)
        sm, sx, sy = self.scales
        return np.clip(np.array([m / sm, m * v["x"] / (sm * sx), m * v["y"] / (sm * sy)]), *self._zb)

    def decode(self, z):
        sm, sx, sy = self.scales
        m = max(float(z[0]) * sm, self.m_min)
        return self.clip({"mass": m, "x": float(z[1]) * sm * sx / m, "y": float(z[2]) * sm * sy / m})


class SpringCodec(Codec):
    """A joint_stiffness as (k, k·(rest − rest₀)), rest₀ its neutral rest: the spring's
    generalized force −k (q − rest₀) J + k (rest − rest₀) J is linear in both, where in
    (k, rest) the fit crawls along k·rest = const. k is kept ≥ 1e-4 of its scale so that
    rest stays defined."""

    def __init__(self, c: Candidate, series: Sequence[Series], dt: float):
        super().__init__(c, series, dt)
        (k_lo, k_hi), (r_lo, r_hi) = self.bounds
        sk, sr = self.scales
        self.r0 = c.params[1].neutral
        self.k_min = max(k_lo, 1e-4 * sk)
        self._zb = (np.array([self.k_min / sk, k_hi * (r_lo - self.r0) / (sk * sr)]),
                    np.array([k_hi / sk, k_hi * (r_hi - self.r0) / (sk * sr)]))
        self.labels = [f"{c}.stiffness", f"{c}.stiffness*(rest-rest0)"]

    def z_bounds(self):
        return self._zb

    def encode(self, values):
        v = self.clip(values)
        k = max(v["stiffness"], self.k_min)
        sk, sr = self.scales
        return np.clip(np.array([k / sk, k * (v["rest"] - self.r0) / (sk * sr)]), *self._zb)

    def decode(self, z):
        sk, sr = self.scales
        k = max(float(z[0]) * sk, self.k_min)
        return self.clip({"stiffness": k, "rest": self.r0 + float(z[1]) * sk * sr / k})


class StribeckCodec(Codec):
    """A stribeck_friction as (kinetic, static − kinetic, ln(speed/scale)): every point of
    the box is a valid effect (kinetic ≤ static; static clipped to its bound), and the
    speed, known only to a factor, gets a coordinate of order one across its range."""

    def __init__(self, c: Candidate, series: Sequence[Series], dt: float):
        super().__init__(c, series, dt)
        (s_lo, s_hi), (k_lo, k_hi), (v_lo, v_hi) = self.bounds
        ss, sk, sv = self.scales
        self._zb = (np.array([k_lo / sk, 0.0, np.log(v_lo / sv)]),
                    np.array([k_hi / sk, (s_hi - k_lo) / ss, np.log(v_hi / sv)]))
        self.labels = [f"{c}.kinetic", f"{c}.static-kinetic", f"{c}.ln(speed/{sv:g})"]

    def z_bounds(self):
        return self._zb

    def encode(self, values):
        v = self.clip(values)
        ss, sk, sv = self.scales
        z = [v["kinetic"] / sk, max(v["static"] - v["kinetic"], 0.0) / ss, np.log(v["speed"] / sv)]
        return np.clip(np.array(z), *self._zb)

    def decode(self, z):
        ss, sk, sv = self.scales
        kinetic = float(z[0]) * sk
        return self.clip({"static": kinetic + max(float(z[1]), 0.0) * ss, "kinetic": kinetic,
                          "speed": sv * float(np.exp(z[2]))})


CODECS = {"payload": PayloadCodec, "joint_stiffness": SpringCodec, "stribeck_friction": StribeckCodec}
"""The effects whose optimizer coordinates are not value / scale."""


def codec(c: Candidate, series: Sequence[Series], dt: float) -> Codec:
    """The codec of candidate c (see :class:`Codec`)."""
    return CODECS.get(c.name, Codec)(c, series, dt)
