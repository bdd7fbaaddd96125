"""What the controller reads: the true state (``ideal``) or a platform IMU and encoder (``default``).

``ideal`` passes the true φ, φ̇ and θ of each sample, with no noise and no delay (the
computation delay of one control period stays; it belongs to the loop).

With a base IMU (``base_imu``) the controller also reads the base's ψ and ψ̇, for
feedforward: the true ones (``ideal``) or a second gyro on the base (``default``).

``default`` is a MEMS rate gyro on the platform (:class:`Gyro`) and the relative encoder
(:class:`Encoder`). The gyro has white rate noise of the given density, a constant bias
and a first-order bandwidth. It is sampled at its own rate, and the controller reads its
latest sample. The camera angle is the sum of the gyro's delta-angles (integrated inside
the IMU at a rate far above the control rate, as IMUs do), from the known start
φ(0) = θ_ref + ψ(0). Each delta-angle is the true increment of φ over the sample period
plus bias · T plus the angle random walk of the rate noise. The angle therefore drifts by
the bias times t. Two optional low-frequency references correct that drift through a
complementary filter: an accelerometer (``accelerometer``), at the price of the base's
accelerations at A leaking into the angle, or the encoder in follow mode (``follow``),
at the price of the camera following the base's pitch below the corner
(docs/stabilize.md). The first-order filter is discretized on the control-rate samples
of the true rate (held between samples). That holds while its bandwidth stays well below
the control rate.

The encoder measures the relative angle θ = φ − ψ, quantized to its resolution and
sampled at its own rate; every :class:`~.controllers.Sample` carries it. The loop hands
the sensors the inertial φ and the base's ψ, so θ is formed here as their difference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..params import PAPER, Params
from ..sensor import quantize
from .controllers import Sample

DPS = math.pi / 180.0


class Noise:
    """Standard normal draws of a given shape, one array per :meth:`next` (a Python float
    for the shape ()), drawn :data:`BLOCK` at a time (the same stream as one draw per call,
    at a fraction of the cost: the loop is hot)."""

    BLOCK = 1024

    def __init__(self, seed: int, shape: tuple[int, ...]):
        self._rng, self._shape, self._i = np.random.default_rng(seed), shape, self.BLOCK

    def next(self):
        if self._i == self.BLOCK:
            block = self._rng.standard_normal((self.BLOCK,) + self._shape)
            self._block, self._i = block.tolist() if not self._shape else block, 0
        self._i += 1
        return self._block[self._i - 1]


def _quantize(x, quantum: float):
    """:func:`platform_sim.sensor.quantize` (the measured θ's rounding, half to even); for
    one plant's Python float, Python's round, which rounds alike at a thirtieth of the cost."""
    return round(x / quantum) * quantum if isinstance(x, float) else quantize(x, quantum)


class Ideal:
    """The true state (of the base too, with ``base_imu``)."""

    name = "ideal"

    def __init__(self, base_imu: bool = False):
        self.base_imu = base_imu

    def params(self) -> dict:
        return {"name": self.name, "base_imu": self.base_imu}

    def start(self, nbatch: int, phi0: np.ndarray, psi0: np.ndarray, rate: float) -> None:
        pass

    def read(self, k: int, phi: np.ndarray, dphi: np.ndarray, psi: np.ndarray, dpsi: np.ndarray,
             dz: np.ndarray) -> Sample:
        psi_b, dpsi_b = (psi, dpsi) if self.base_imu else (None, None)
        return Sample(phi, dphi, psi_b, dpsi_b, theta=phi - psi)


def _every(what: str, rate_hz: float, rate: float) -> int:
    """Control periods per sample of a sensor at rate_hz under the control rate [Hz]."""
    every = rate / rate_hz if rate_hz > 0 else 0.0
    if not (rate_hz > 0 and abs(every - round(every)) < 1e-9 and round(every) >= 1):
        raise InputError(f"{what} rate {rate_hz:g} Hz must be the control rate {rate:g} Hz divided by a whole number")
    return int(round(every))


@dataclass
class Encoder:
    """The relative encoder: θ = φ − ψ rounded to whole counts (the quantization of
    :func:`platform_sim.sensor.quantize`, the measured θ's sensor chain), sampled at its
    own rate. The controller reads its latest sample, so a reading is off the true θ by
    at most half a count plus the motion since the sample.

    Attributes:
        counts_per_rev: counts per revolution (default 4096, a 12-bit absolute magnetic
            encoder: 2π/4096 rad = 0.088° a count).
        rate_hz: sampling rate [Hz]; a whole fraction of the control rate.
    """

    counts_per_rev: int = 4096
    rate_hz: float = 1000.0

    @property
    def resolution(self) -> float:
        """One count [rad]."""
        return 2 * math.pi / self.counts_per_rev

    def params(self) -> dict:
        return {"encoder_counts_per_rev": self.counts_per_rev, "encoder_resolution_deg": math.degrees(self.resolution),
                "encoder_rate_hz": self.rate_hz}

    def start(self, nbatch: int | None, rate: float) -> None:
        self._every = _every("encoder", self.rate_hz, rate)
        self._held = 0.0 if nbatch is None else np.zeros(nbatch)
        self._quantum = self.resolution  # (read once: the loop is hot)

    def read(self, k: int, theta):
        """The reading [rad] at control sample k, shape (nbatch,) (or a scalar), of the true θ [rad]."""
        if k % self._every == 0:
            self._held = _quantize(theta, self._quantum)
        return self._held


G0 = 9.80665
"""Standard gravity [m/s²], the unit g of accelerometer specifications."""


@dataclass
class Accelerometer:
    """A platform accelerometer at the column pivot A, as its tilt φ_acc = atan2(f_x, f_y).

    It outputs the mean specific force over each sample period (delta-velocities, as
    IMUs do), in platform axes: f = R(−φ) ((v_A(t_k) − v_A(t_{k−1}))/T + (0, g)), with
    A's velocity from the base's motion. On a still base, f = g (sin φ, cos φ). The base's
    accelerations at A (a ψ̈ tangential, a ψ̇² centripetal, z̈) bend the estimate. The
    complementary filter keeps them out above its corner.

    Attributes:
        noise_density: white noise per axis [m/s²/√Hz] (default 100 µg/√Hz).
        bias_x: bias along the platform's x axis [m/s²] (default 0.5 mg: a tilt of 0.029°).
        corner_hz: corner of the complementary filter [Hz]: below it the tilt comes
            from the accelerometer, above it from the gyro.
        seed: seed of the noise.
    """

    noise_density: float = 100e-6 * G0
    bias_x: float = 0.5e-3 * G0
    corner_hz: float = 0.05
    seed: int = 1

    def start(self, nbatch: int | None, rate: float, a: float, g: float) -> None:
        self._noise = Noise(self.seed, (2,) if nbatch is None else (2, nbatch))
        self._sigma = self.noise_density * math.sqrt(rate / 2)
        self._T, self._a, self._g = 1.0 / rate, a, g
        self._v = None

    def tilt(self, phi: np.ndarray, psi: np.ndarray, dpsi: np.ndarray, dz: np.ndarray) -> np.ndarray | None:
        """The tilt [rad] from the period that ends now (None at the first sample)."""
        # A = (0, z) + R(ψ)(0, a): v_A = (−a ψ̇ cos ψ, ż − a ψ̇ sin ψ).
        v = (-self._a * dpsi * np.cos(psi), dz - self._a * dpsi * np.sin(psi))
        last, self._v = self._v, v
        if last is None:
            return None
        fx_i, fy_i = (v[0] - last[0]) / self._T, (v[1] - last[1]) / self._T + self._g
        c, sn = np.cos(phi), np.sin(phi)
        nx, ny = self._sigma * self._noise.next()
        fx = c * fx_i + sn * fy_i + self.bias_x + nx
        fy = -sn * fx_i + c * fy_i + ny
        return np.arctan2(fx, fy)


FOLLOW_CORNER_HZ = 0.05
"""Corner of the follow-mode complementary filter [Hz]: below it the camera angle comes
from the encoder's θ (the mechanism stays centred on θ_ref), above it from the gyro."""


class Imu:
    """The ``default`` sensors: a platform :class:`Gyro` and the :class:`Encoder`;
    optionally an :class:`Accelerometer` or, in follow mode, the encoder's θ fused with the
    gyro by a complementary filter into the camera angle; and, with ``base_imu``, a gyro
    on the base (same model, its own noise).

    Follow mode takes θ_enc as the camera angle below the corner, that is θ_enc + ψ with
    the base's slow pitch taken as level. The base gyro's angle is not used there: it drifts
    by its own bias, as the platform's does, so θ_enc + ψ_gyro would drift as much.
    """

    name = "default"

    def __init__(self, seed: int = 0, rate_hz: float = 1000.0, base_imu: bool = False, p: Params = PAPER,
                 accelerometer: bool = False, encoder_rate_hz: float = 1000.0, follow: bool = False):
        if accelerometer and follow:
            raise InputError("--accelerometer and --follow are two low-frequency references of the camera angle; "
                             "choose one")
        self.platform = Gyro(seed=seed, rate_hz=rate_hz)
        self.encoder = Encoder(rate_hz=encoder_rate_hz)
        self.accel = Accelerometer(seed=seed + 104729) if accelerometer else None
        self.follow = follow
        self.base = Gyro(seed=seed + 7919, rate_hz=rate_hz) if base_imu else None
        self._p = p

    def params(self) -> dict:
        out = self.platform.params()
        out.update(self.encoder.params())
        out.update(name=self.name, base_imu=self.base is not None, accelerometer=self.accel is not None,
                   follow=self.follow)
        if self.follow:
            out.update(follow_corner_hz=FOLLOW_CORNER_HZ,
                       angle="complementary filter: gyro delta-angles above the corner, encoder theta below")
        acc = self.accel
        if acc is not None:
            out.update(accel_noise_density_ug_rthz=acc.noise_density / G0 * 1e6, accel_bias_x_mg=acc.bias_x / G0 * 1e3,
                       complementary_corner_hz=acc.corner_hz,
                       angle="complementary filter: gyro delta-angles above the corner, accelerometer tilt below")
        return out

    def start(self, nbatch: int | None, phi0, psi0, rate: float) -> None:
        self.platform.start(nbatch, phi0, rate)
        self.encoder.start(nbatch, rate)
        if self.accel is not None:
            self.accel.start(nbatch, rate, self._p.a, self._p.g)
        corner = self.accel.corner_hz if self.accel is not None else FOLLOW_CORNER_HZ
        self._alpha = 1.0 / (1.0 + 2 * math.pi * corner / rate)
        self._phi = phi0
        self._gyro_angle = phi0
        if self.base is not None:
            self.base.start(nbatch, psi0, rate)

    def read(self, k: int, phi: np.ndarray, dphi: np.ndarray, psi: np.ndarray, dpsi: np.ndarray,
             dz: np.ndarray) -> Sample:
        g = self.platform.read(k, phi, dphi)
        theta = self.encoder.read(k, phi - psi)
        low = theta if self.follow else None if self.accel is None else self.accel.tilt(phi, psi, dpsi, dz)
        step = g.phi - self._gyro_angle
        self._phi = self._phi + step if low is None else self._alpha * (self._phi + step) + (1 - self._alpha) * low
        self._gyro_angle = g.phi
        if self.base is None:
            return Sample(self._phi, g.dphi, None, None, theta)  # (positional: the loop is hot)
        b = self.base.read(k, psi, dpsi)
        return Sample(self._phi, g.dphi, b.phi, b.dphi, theta=theta)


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

    def start(self, nbatch: int | None, phi0, rate: float) -> None:
        """For nbatch plants (None: one, in numpy scalars), starting at the angle phi0 [rad]."""
        self._every, self._Ts = _every("gyro", self.rate_hz, rate), 1.0 / rate
        self._noise = Noise(self.seed, () if nbatch is None else (nbatch,))
        self._sigma = self.noise_density * math.sqrt(rate / 2)  # white noise up to Nyquist
        self._a = math.exp(-2 * math.pi * self.bandwidth_hz / rate)  # filter pole per sample
        self._one_minus_a = 1 - self._a
        self._filt = None
        self._angle = phi0
        self._last = phi0
        self._held = Sample(phi0, 0.0 * phi0)

    def read(self, k: int, phi, dphi) -> Sample:
        noise = self._sigma * self._noise.next()
        raw = dphi + self.bias + noise
        self._filt = raw if self._filt is None else self._a * self._filt + self._one_minus_a * raw
        if k > 0:  # the delta-angle of the period just ended (the noise's own increment)
            self._angle = self._angle + (phi - self._last) + self._Ts * (self.bias + noise)
        self._last = phi
        if k % self._every == 0:
            self._held = Sample(self._angle, self._filt)
        return self._held


SENSORS = ("ideal", "default")


def make(name: str, seed: int = 0, rate_hz: float = 1000.0, base_imu: bool = False, accelerometer: bool = False,
         encoder_rate_hz: float = 1000.0, follow: bool = False):
    """The sensor model by name (:data:`SENSORS`); the gyros sample at ``rate_hz``, the
    encoder at ``encoder_rate_hz`` [Hz]. ``accelerometer`` and ``follow`` apply to
    ``default`` only (``ideal`` reads the true angle)."""
    if name == "ideal":
        return Ideal(base_imu)
    return Imu(seed, rate_hz, base_imu, accelerometer=accelerometer, encoder_rate_hz=encoder_rate_hz, follow=follow)
