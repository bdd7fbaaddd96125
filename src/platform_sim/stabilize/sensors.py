"""What the controller reads: the true state (``ideal``) or a platform gyro (``default``).

``ideal`` passes the true φ and φ̇ of each sample, with no noise and no delay (the
computation delay of one control period stays; it belongs to the loop).

With a base IMU (``base_imu``) the controller also reads the base's ψ and ψ̇, for
feedforward: the true ones (``ideal``) or a second gyro on the base (``default``).

``default`` is a MEMS rate gyro on the platform (:class:`Gyro`). It has white rate noise
of the given density, a constant bias and a first-order bandwidth. It is sampled at its
own rate, and the controller reads its latest sample. The camera angle is the sum of the
gyro's delta-angles (integrated inside the IMU at a rate far above the control rate, as
IMUs do), from the known start φ(0) = θ_ref + ψ(0). Each delta-angle is the true
increment of φ over the sample period plus bias · T plus the angle random walk of the
rate noise. The angle therefore drifts by the bias times t. There is no accelerometer to
correct that drift, and no relative encoder: these parts of the issue are not built. The first-order filter is
discretized on the control-rate samples of the true rate (held between samples). That
holds while its bandwidth stays well below the control rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .controllers import Sample

DPS = math.pi / 180.0


class Ideal:
    """The true state (of the base too, with ``base_imu``)."""

    name = "ideal"

    def __init__(self, base_imu: bool = False):
        self.base_imu = base_imu

    def params(self) -> dict:
        return {"name": self.name, "base_imu": self.base_imu}

    def start(self, nbatch: int, phi0: np.ndarray, psi0: np.ndarray, rate: float) -> None:
        pass

    def read(self, k: int, phi: np.ndarray, dphi: np.ndarray, psi: np.ndarray, dpsi: np.ndarray) -> Sample:
        return Sample(phi, dphi, *((psi, dpsi) if self.base_imu else ()))


class Imu:
    """The ``default`` sensors: a :class:`Gyro` on the platform and, with ``base_imu``,
    another on the base (same model, its own noise)."""

    name = "default"

    def __init__(self, seed: int = 0, rate_hz: float = 1000.0, base_imu: bool = False):
        self.platform = Gyro(seed=seed, rate_hz=rate_hz)
        self.base = Gyro(seed=seed + 7919, rate_hz=rate_hz) if base_imu else None

    def params(self) -> dict:
        out = self.platform.params()
        out.update(name=self.name, base_imu=self.base is not None)
        return out

    def start(self, nbatch: int, phi0: np.ndarray, psi0: np.ndarray, rate: float) -> None:
        self.platform.start(nbatch, phi0, rate)
        if self.base is not None:
            self.base.start(nbatch, psi0, rate)

    def read(self, k: int, phi: np.ndarray, dphi: np.ndarray, psi: np.ndarray, dpsi: np.ndarray) -> Sample:
        p = self.platform.read(k, phi, dphi)
        if self.base is None:
            return p
        b = self.base.read(k, psi, dpsi)
        return Sample(p.phi, p.dphi, b.phi, b.dphi)


@dataclass
class Gyro:
    """A platform rate gyro; its rate integrated gives the camera angle.

    Attributes:
        noise_density: white rate noise [rad/s/√Hz] (default 0.005 °/s/√Hz, a good MEMS gyro).
        bias: constant rate bias [rad/s] (default 0.02 °/s, after calibration at start).
        bandwidth_hz: first-order low-pass corner [Hz].
        rate_hz: sampling rate [Hz]; a whole fraction of the control rate.
        seed: seed of the noise.
    """

    noise_density: float = 0.005 * DPS
    bias: float = 0.02 * DPS
    bandwidth_hz: float = 200.0
    rate_hz: float = 1000.0
    seed: int = 0
    name: str = "default"

    def params(self) -> dict:
        return {"name": self.name, "gyro_noise_density_dps_rthz": self.noise_density / DPS,
                "gyro_bias_dps": self.bias / DPS, "gyro_bandwidth_hz": self.bandwidth_hz,
                "gyro_rate_hz": self.rate_hz, "seed": self.seed, "angle": "integrated gyro rate"}

    def start(self, nbatch: int, phi0: np.ndarray, rate: float) -> None:
        every = rate / self.rate_hz
        if not (self.rate_hz > 0 and abs(every - round(every)) < 1e-9 and round(every) >= 1):
            raise ValueError(f"gyro rate {self.rate_hz:g} Hz must be the control rate {rate:g} Hz divided by a whole number")
        self._every, self._Ts = int(round(every)), 1.0 / rate
        self._rng = np.random.default_rng(self.seed)
        self._sigma = self.noise_density * math.sqrt(rate / 2)  # white noise up to Nyquist
        self._a = math.exp(-2 * math.pi * self.bandwidth_hz / rate)  # filter pole per sample
        self._filt = None
        self._angle = np.array(phi0, dtype=float)
        self._last = self._angle.copy()
        self._held = (np.zeros(nbatch), self._angle.copy())

    def read(self, k: int, phi: np.ndarray, dphi: np.ndarray) -> Sample:
        noise = self._sigma * self._rng.standard_normal(np.shape(dphi))
        raw = dphi + self.bias + noise
        self._filt = raw if self._filt is None else self._a * self._filt + (1 - self._a) * raw
        if k > 0:  # the delta-angle of the period just ended (the noise's own increment)
            self._angle = self._angle + (phi - self._last) + self._Ts * (self.bias + noise)
        self._last = np.array(phi, dtype=float)
        if k % self._every == 0:
            self._held = (self._filt.copy(), self._angle.copy())
        return Sample(*self._held[::-1])


SENSORS = ("ideal", "default")


def make(name: str, seed: int = 0, rate_hz: float = 1000.0, base_imu: bool = False):
    """The sensor model by name (:data:`SENSORS`); the gyros sample at ``rate_hz``."""
    return Ideal(base_imu) if name == "ideal" else Imu(seed, rate_hz, base_imu)
