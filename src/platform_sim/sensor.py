"""The angle sensor: sample rate, Gaussian noise and quantization of θ, with a seed.

A simulated run is sampled on its own grid (MuJoCo: every 0.1 ms step). The sensor
reads it at its rate, t_k = k / rate, and turns the true angle into the measured one:

    θ_meas(t_k) = Q(θ_true(t_k) + sensor effects + n_k),   n_k ~ N(0, noise²),

where Q rounds to a multiple of the quantum (the encoder or ADC step, the last stage)
and the sensor effects are those of the catalogue (``sensor_bias``, ``sensor_scale``,
``sensor_delay``). The noise comes from ``numpy.random.default_rng(seed)``: the same seed
gives the same samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from . import effects as fx
from .errors import InputError

MAX_RATE = 1e4
"""Highest sample rate [Hz]: the MuJoCo step (0.1 ms); faster would invent samples."""


def sample_times(t_last: float, rate: float) -> np.ndarray:
    """t_k = k / rate for every k with t_k ≤ t_last [s], shape (n,).

    A time within 1e-9 s past t_last still counts, so that a run ending on a sample
    (e.g. t_end = 0.3 s at 1 kHz) keeps that sample despite float rounding.
    """
    check_rate(rate)
    n = int(math.floor(t_last * rate + 1e-9 * rate)) + 1
    k = np.arange(max(n, 0))
    t = k / rate
    return t[t <= t_last + 1e-9]


def check_rate(rate: float) -> float:
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and 0 < rate <= MAX_RATE):
        raise InputError(f"sample rate must be > 0 and <= {MAX_RATE:g} Hz, got {rate!r}")
    return float(rate)


def resample(t: np.ndarray, x: np.ndarray, t_new: np.ndarray) -> np.ndarray:
    """x at the times t_new, linearly interpolated on the grid t.

    On a grid that contains t_new (1 kHz from a 0.1 ms grid) this is exact up to the
    grid's float rounding of t; between grid points the error is ~ẍ dt²/8.

    Args:
        t: the run's times [s], shape (m,), increasing.
        x: the series on t, shape (m,).
        t_new: sample times [s], shape (n,), within [t[0], t[-1] + 1e-9].
    """
    t, x, t_new = (np.asarray(a, dtype=float) for a in (t, x, t_new))
    if t_new.size and (t_new[0] < t[0] - 1e-9 or t_new[-1] > t[-1] + 1e-9):
        raise ValueError(f"resample: samples [{t_new[0]:g}, {t_new[-1]:g}] s outside the run [{t[0]:g}, {t[-1]:g}] s")
    return np.interp(t_new, t, x)


def add_noise(theta: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """θ + N(0, σ²) per sample [rad]; σ = 0 returns θ unchanged (and draws nothing)."""
    theta = np.asarray(theta, dtype=float)
    if sigma == 0:
        return theta.copy()
    return theta + rng.normal(0.0, sigma, theta.shape)


def quantize(theta: np.ndarray, quantum: float) -> np.ndarray:
    """θ rounded to the nearest multiple of the quantum [rad]; quantum = 0 is none."""
    theta = np.asarray(theta, dtype=float)
    if quantum == 0:
        return theta.copy()
    return np.round(theta / quantum) * quantum


@dataclass(frozen=True)
class Sensor:
    """An angle sensor.

    Attributes:
        rate: sample rate [Hz].
        noise: standard deviation of the Gaussian noise [rad].
        quantum: quantization step [rad] (0: none).
        seed: seed of the noise generator (None: fresh entropy, not reproducible).
    """

    rate: float = 1000.0
    noise: float = 0.0
    quantum: float = 0.0
    seed: int | None = 0

    def __post_init__(self) -> None:
        check_rate(self.rate)
        for name in ("noise", "quantum"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(f"sensor {name} must be a finite number >= 0, got {v!r}")
        if self.seed is not None and (not isinstance(self.seed, (int, np.integer)) or self.seed < 0):
            raise InputError(f"sensor seed must be an integer >= 0, got {self.seed!r}")

    @classmethod
    def from_degrees(cls, rate: float = 1000.0, noise_deg: float = 0.0, quantum_deg: float = 0.0,
                     seed: int | None = 0) -> "Sensor":
        """The sensor with noise and quantum given in degrees."""
        for name, v in (("noise", noise_deg), ("quantum", quantum_deg)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(f"sensor {name} must be a finite number >= 0 deg, got {v!r}")
        return cls(rate, math.radians(noise_deg), math.radians(quantum_deg), seed)

    def times(self, t_last: float) -> np.ndarray:
        """The sample times of a run that ends at t_last [s]."""
        return sample_times(t_last, self.rate)

    def read(self, theta_true: np.ndarray, effects: Iterable = (), t: np.ndarray | None = None) -> np.ndarray:
        """The measured θ [rad] from the true θ at the sample times t [s] (default: this
        sensor's t_k = k / rate; see module doc)."""
        rng = np.random.default_rng(self.seed)
        theta_true = np.asarray(theta_true, dtype=float)
        t = np.arange(theta_true.shape[-1]) / self.rate if t is None else t
        return quantize(add_noise(fx.measure(theta_true, effects, t), self.noise, rng), self.quantum)
