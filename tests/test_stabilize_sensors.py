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


@pytest.mark.parametrize("counts", [4096, 1000])
def test_encoder_rounds_to_whole_counts_and_holds_at_its_rate(counts):
    """A 500 Hz encoder under the 1 kHz loop repeats each reading twice; every reading is
    a whole number of counts, within half a count of θ at its sample."""
    n = 400
    theta = 0.3 * np.sin(2 * np.pi * 3 * np.arange(n) / RATE) + 0.01
    enc = sensors.Encoder(counts_per_rev=counts, rate_hz=RATE / 2)
    enc.start(1, RATE)
    out = np.array([enc.read(k, theta[k : k + 1])[0] for k in range(n)])
    q = 2 * math.pi / counts
    assert enc.resolution == q
    np.testing.assert_array_equal(out[1::2], out[0::2])
    np.testing.assert_allclose(out / q, np.round(out / q), atol=1e-9)
    err = out[0::2] - theta[0::2]
    assert np.max(np.abs(err)) <= q / 2 * (1 + 1e-12)
    assert np.max(np.abs(err)) > 0.4 * q  # the error spans the count (not a finer grid)
    with pytest.raises(InputError, match="encoder rate 300 Hz"):
        sensors.Encoder(rate_hz=300.0).start(1, RATE)


@pytest.mark.parametrize("name", sensors.SENSORS)
def test_every_sensor_reads_the_relative_angle(name):
    """``ideal`` gives the true θ = φ − ψ; ``default`` its encoder reading (4096 counts)."""
    phi, psi = np.array([0.0123, -0.2]), np.array([0.05, 0.1])
    sensor = sensors.make(name, base_imu=True)
    sensor.start(2, phi, psi, RATE)
    s = sensor.read(0, phi, np.zeros(2), psi, np.zeros(2), np.zeros(2))
    tol = 0.0 if name == "ideal" else math.pi / 4096
    np.testing.assert_allclose(s.theta, phi - psi, atol=tol + 1e-15)
    if name == "default":
        assert sensor.params()["encoder_counts_per_rev"] == 4096 and sensor.params()["encoder_rate_hz"] == RATE


def _still_base_angle(follow: bool, n: int, psi=None) -> np.ndarray:
    """The default camera-angle estimate minus the true φ, the camera held at φ = 0 while
    the base pitches by psi (default still), noise off: shape (n,)."""
    imu = sensors.make("default", follow=follow)
    imu.platform.noise_density = 0.0
    psi = np.zeros(n) if psi is None else psi
    zero = np.zeros(1)
    imu.start(1, zero, psi[:1], RATE)
    dpsi = np.gradient(psi, 1 / RATE)
    return np.array([imu.read(k, zero, zero, psi[k : k + 1], dpsi[k : k + 1], zero)[0][0] for k in range(n)])


def test_follow_mode_bounds_the_gyro_drift():
    """On a still base over 20 s, the gyro alone drifts by bias · t (0.4°); in follow mode
    the encoder's θ (exact here: θ = 0 is a whole count) holds the estimate at the
    steady error of the first-order blend, bias · τ, τ = 1/(2π · 0.05 Hz): 0.064°."""
    n = 20000
    bias = 0.02 * math.pi / 180
    alone, follow = (math.degrees(_still_base_angle(f, n)[-1]) for f in (False, True))
    assert alone == pytest.approx(math.degrees(bias * (n - 1) / RATE), rel=1e-9)
    assert follow == pytest.approx(math.degrees(bias / (2 * math.pi * sensors.FOLLOW_CORNER_HZ)), rel=0.005)


def test_follow_mode_follows_the_base_below_the_corner():
    """The price: with the camera still and the base pitching, θ = −ψ, so the estimate
    carries −ψ through the blend's low-pass (1 − α)/(1 − α z⁻¹); at 2 Hz that is 2.5 % of
    the pitch (1° → 0.025°)."""
    n, f = 6000, 2.0
    t = np.arange(n) / RATE
    psi = math.radians(1.0) * np.sin(2 * np.pi * f * t)
    err = _still_base_angle(True, n, psi) - _still_base_angle(False, n, psi)  # the gyro's drift is the same in both
    last = t >= 2.0  # whole periods, after the blend's transient (τ = 3.2 s: a small leftover)
    a = 1 / (1 + 2 * math.pi * sensors.FOLLOW_CORNER_HZ / RATE)
    gain = abs((1 - a) / (1 - a * np.exp(-2j * np.pi * f / RATE)))
    amp = math.sqrt(2) * np.std(err[last] - np.polyval(np.polyfit(t[last], err[last], 1), t[last]))
    assert amp == pytest.approx(gain * math.radians(1.0), rel=0.03)
    assert gain == pytest.approx(0.025, rel=0.01)


def test_follow_and_accelerometer_are_exclusive():
    with pytest.raises(InputError, match="choose one"):
        sensors.make("default", accelerometer=True, follow=True)


def test_follow_mode_keeps_the_mechanism_centred_in_the_closed_loop():
    """lqr on a base pitching 1° at 2 Hz for 10 s, gyro noise off: the loop holds the
    gyro's angle, so without follow mode the camera, and with it θ, drifts by −bias · t
    (−0.19° at 9.5 s); in follow mode θ settles at −bias · τ (1 − e^(−t/τ)), 0.06°."""
    from platform_sim import PAPER
    from platform_sim.stabilize import base_model, controllers, loop
    from platform_sim.stabilize.disturbances import parse_all

    bias, tau, t_end = math.radians(0.02), 1 / (2 * math.pi * sensors.FOLLOW_CORNER_HZ), 10.0
    plant, motion = base_model.build_model(PAPER), parse_all(["pitch_sine:amp_deg=1,freq_hz=2"], t_end)
    mean = {}
    for follow in (False, True):
        imu = sensors.make("default", follow=follow)
        imu.platform.noise_density = 0.0
        r = loop.run_mujoco(plant, motion, controllers.make("lqr", 0.0, RATE), t_end=t_end, force_limit=2.0, sensor=imu)
        mean[follow] = float(np.mean(r.theta[0][r.t >= 9.0]))  # whole periods of the pitch
    t = np.arange(9.0, 10.0, 1 / RATE)
    assert mean[False] == pytest.approx(-bias * np.mean(t), rel=0.02)
    assert mean[True] == pytest.approx(-bias * tau * np.mean(1 - np.exp(-t / tau)), rel=0.02)


def test_one_plants_encoder_rounds_as_the_sensor_chain():
    """A single plant's encoder reading (a Python float, rounded with Python's round) is
    platform_sim.sensor.quantize's, halves to even included."""
    from platform_sim.sensor import quantize

    q = sensors.Encoder().resolution
    values = np.array([0.0, 0.5 * q, 1.5 * q, -2.5 * q, 0.123, -0.0456, 3.7 * q])
    expected = quantize(values, q)
    for v, e in zip(values, expected):
        assert sensors._quantize(float(v), q) == e
