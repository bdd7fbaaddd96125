"""The platform gyro of the ``default`` sensor model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platform_sim.errors import InputError
from platform_sim.stabilize import sensors

RATE = 1000.0


def _read_all(g, t, phi, dphi, nbatch=1):
    g.start(nbatch, np.full(nbatch, phi[0]), RATE)
    out = [g.read(k, np.full(nbatch, phi[k]), np.full(nbatch, dphi[k])) for k in range(t.size)]
    return np.array([s.phi[0] for s in out]), np.array([s.dphi[0] for s in out])


def test_bias_drifts_the_angle_by_bias_times_t():
    t = np.arange(2000) / RATE
    phi, dphi = 0.01 * np.sin(2 * np.pi * 2 * t), 0.01 * 2 * np.pi * 2 * np.cos(2 * np.pi * 2 * t)
    g = sensors.Gyro(noise_density=0.0, bias=1e-3, bandwidth_hz=1e9)
    ang, rate = _read_all(g, t, phi, dphi)
    np.testing.assert_allclose(ang - phi, 1e-3 * t, atol=1e-15)
    np.testing.assert_allclose(rate - dphi, 1e-3, atol=1e-15)


def test_rate_noise_has_the_given_density():
    """White noise of density ND sampled at fs has σ = ND √(fs/2); the 200 Hz first-order
    filter leaves σ² · (1 − a)/(1 + a), a = exp(−2π 200/fs)."""
    n = 20000
    t = np.arange(n) / RATE
    nd = 0.005 * math.pi / 180
    for bw, factor in ((1e9, 1.0), (200.0, None)):
        g = sensors.Gyro(noise_density=nd, bias=0.0, bandwidth_hz=bw, seed=1)
        _, rate = _read_all(g, t, np.zeros(n), np.zeros(n))
        a = math.exp(-2 * math.pi * bw / RATE)
        expected = nd * math.sqrt(RATE / 2) * math.sqrt((1 - a) / (1 + a))
        assert np.std(rate[100:]) == pytest.approx(expected, rel=0.03)


def test_gyro_at_half_the_control_rate_holds_its_samples():
    t = np.arange(10) / RATE
    g = sensors.Gyro(noise_density=0.0, bias=0.0, bandwidth_hz=1e9, rate_hz=RATE / 2)
    _, rate = _read_all(g, t, t.copy(), np.arange(10.0))
    np.testing.assert_array_equal(rate, [0, 0, 2, 2, 4, 4, 6, 6, 8, 8])
    with pytest.raises(InputError, match="whole number"):
        sensors.Gyro(rate_hz=300.0).start(1, np.zeros(1), RATE)


def test_accelerometer_tilt_on_a_still_base():
    """At rest the specific force is g (sin φ, cos φ) in platform axes: the tilt is φ, plus
    the x bias over g."""
    acc = sensors.Accelerometer(noise_density=0.0)
    acc.start(1, RATE, a=0.05748, g=9.81)
    zero = np.zeros(1)
    assert acc.tilt(np.array([0.1]), zero, zero, zero) is None  # no period has ended yet
    tilt = acc.tilt(np.array([0.1]), zero, zero, zero)
    assert tilt[0] == pytest.approx(math.atan2(9.81 * math.sin(0.1) + acc.bias_x, 9.81 * math.cos(0.1)), rel=1e-12)


def test_complementary_filter_bounds_the_gyro_drift():
    """On a still base over 20 s, the gyro alone lets the angle estimate drift by bias · t
    (0.4°); fused with the accelerometer it settles at bias · τ + (accelerometer bias)/g,
    τ = 1/(2π · 0.05 Hz), about 0.093°."""
    n = 20000
    zero = np.zeros(1)
    out = {}
    for acc in (False, True):
        imu = sensors.make("default", accelerometer=acc)
        imu.platform.noise_density = 0.0
        if acc:
            imu.accel.noise_density = 0.0
        imu.start(1, zero, zero, RATE)
        for k in range(n):
            s = imu.read(k, zero, zero, zero, zero, zero)
        out[acc] = math.degrees(float(s.phi[0]))
    bias = 0.02 * math.pi / 180
    assert out[False] == pytest.approx(math.degrees(bias * (n - 1) / RATE), rel=1e-9)
    tau = 1 / (2 * math.pi * 0.05)
    expected = math.degrees(bias * tau + math.atan(0.5e-3 * 9.80665 / 9.81))
    assert out[True] == pytest.approx(expected, rel=0.05)
