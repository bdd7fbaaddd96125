"""Measured data (docs/conventions.md §6): reading, checking, writing; and the sensor model."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from platform_sim import data, effects, sensor
from platform_sim.errors import InputError

GOOD = "\n".join(
    ["# platform-sim measurement v1", "# name: fall_m13", "# gravity: 9.81", "# notes: first line",
     "# notes: second line", "t,theta,force"]
    + [f"{k / 1000!r},{-0.226893 + 1e-5 * k!r},0.0" for k in range(12)]
) + "\n"


def _write(tmp_path: Path, text: str, name: str = "m.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _rows(n: int = 12, header: str = "t,theta,force", row=lambda k: f"{k / 1000},{0.01 * k},0.2") -> str:
    return header + "\n" + "".join(row(k) + "\n" for k in range(n))


def test_reads_the_example_of_the_conventions(tmp_path):
    m = data.read_csv(_write(tmp_path, GOOD))
    assert m.name == "fall_m13" and m.gravity == 9.81 and m.metadata["notes"] == "first line\nsecond line"
    assert m.n == 12 and m.t[1] == 0.001 and m.theta[0] == -0.226893 and np.all(m.force == 0.0) and m.S is None
    assert m.rate == pytest.approx(1000.0, rel=1e-9)


@pytest.mark.parametrize("with_S", [False, True])
def test_write_then_read_gives_the_same_numbers(tmp_path, with_S):
    rng = np.random.default_rng(3)
    t = np.arange(500) / 1000.0
    m = data.Measurement(t, rng.normal(0, 0.2, 500), rng.normal(0, 0.2, 500),
                         S=rng.uniform(0.05, 0.06, 500) if with_S else None,
                         metadata={"name": "x", "gravity": "9.81", "notes": "a\nb", "rig": "bench 2"})
    back = data.read_csv(data.write_csv(tmp_path / "x.csv", m))
    for col in ("t", "theta", "force") + (("S",) if with_S else ()):
        np.testing.assert_array_equal(getattr(back, col), getattr(m, col))
    assert back.metadata == m.metadata


def test_columns_in_any_order_unknown_ignored_force_defaults_to_zero(tmp_path):
    text = _rows(header="temp,theta_deg,t,S", row=lambda k: f"hot,{k * 0.5},{k / 100},0.058")
    m = data.read_csv(_write(tmp_path, text))
    np.testing.assert_allclose(m.theta, np.radians(0.5 * np.arange(12)), rtol=1e-15)
    assert np.all(m.force == 0.0) and np.all(m.S == 0.058) and m.t[-1] == 0.11
    assert m.name == "m"  # no name metadata: the file's stem


def test_force_at_holds_each_sample():
    m = data.Measurement(np.arange(10) / 10, np.zeros(10), np.arange(10.0))
    np.testing.assert_array_equal(m.force_at([0.0, 0.05, 0.1, 0.99, 5.0]), [0, 0, 1, 9, 9])
    assert m.constant_force is None and data.Measurement(m.t, m.theta, 0.2).constant_force == 0.2


# Every bad input of §6, with the exact one-line message (file:line: column 'name' (index): ...).
BAD = [
    ("", "{p}:1: empty file"),
    ("# platform-sim measurement v1\n# only comments\n", "{p}:2: no header line (expected e.g. 't,theta,force')"),
    (_rows(header="time,theta,force"), "{p}:1: column 't': missing column (the header has: time,theta,force)"),
    (_rows(header="t,angle,force"),
     "{p}:1: column 'theta': missing column, or 'theta_deg' (the header has: t,angle,force)"),
    (_rows(header="t,theta,theta_deg,force", row=lambda k: f"{k / 1000},0,0,0"),
     "{p}:1: column 'theta_deg' (3): both 'theta' [rad] and 'theta_deg' [deg] given; keep one"),
    (_rows(header="t,theta,t", row=lambda k: f"{k},0,0"),
     "{p}:1: column 't' (3): the column appears twice (also column 1)"),
    (_rows().replace("0.005,0.05,0.2", "0.005,abc,0.2"), "{p}:7: column 'theta' (2): 'abc' is not a number"),
    (_rows().replace("0.005,0.05,0.2", "0.005,,0.2"), "{p}:7: column 'theta' (2): '(empty)' is not a number"),
    (_rows().replace("0.005,0.05,0.2", "0.005,nan,0.2"), "{p}:7: column 'theta' (2): 'nan' is not a finite number"),
    (_rows().replace("0.005,0.05,0.2", "0.005,0.05,inf"), "{p}:7: column 'force' (3): 'inf' is not a finite number"),
    (_rows().replace("0.005,0.05", "0.004,0.05"), "{p}:7: column 't' (1): time not increasing: 0.004 s after 0.004 s"),
    (_rows().replace("0.005,0.05", "0.003,0.05"), "{p}:7: column 't' (1): time not increasing: 0.003 s after 0.004 s"),
    (_rows(n=9), "{p}:10: column 't' (1): only 9 samples, need at least 10"),
    (_rows(n=0), "{p}:1: column 't' (1): only 0 samples, need at least 10"),
    (_rows(row=lambda k: f"{k / 1000},{-13 + k},0"),
     "{p}:2: column 'theta' (2): |theta| = 13 > 2 pi: theta is in radians (use 'theta_deg' for degrees)"),
    (_rows().replace("0.005,0.05,0.2", "0.005,0.05"), "{p}:7: column 'force' (3): 2 fields, but the header has 3"),
    (_rows().replace("0.005,0.05,0.2", "0.005,0.05,0.2,7"), "{p}:7: column '(extra)' (4): 4 fields, but the header has 3"),
    ("# gravity: strong\n" + _rows(), "{p}:1: metadata 'gravity': 'strong' is not a number [m/s^2]"),
]


@pytest.mark.parametrize("text,message", BAD)
def test_bad_input_names_file_line_and_column(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(InputError) as info:
        data.read_csv(path)
    assert str(info.value) == message.format(p=path) and "\n" not in str(info.value)


@pytest.mark.parametrize("t0", [5.0, -2.5, 1e-3])
def test_a_log_that_does_not_start_at_0_is_read_from_its_first_sample(tmp_path, t0):
    """CONVENTIONS §6: a run cut from a longer recording is read with its first sample as
    t = 0, and the shift is kept and said."""
    path = _write(tmp_path, _rows(row=lambda k: f"{t0 + k / 1000!r},{k / 100},{k / 10}"))
    m = data.read_csv(path)
    assert m.t[0] == 0 and m.t_offset == t0
    np.testing.assert_allclose(m.t, np.arange(m.n) / 1000, rtol=0, atol=1e-12)  # the spacing is kept
    np.testing.assert_array_equal(m.theta, np.arange(m.n) / 100)
    assert m.time_note == f"{path}: its time starts at {t0:g} s; read with that first sample as t = 0"
    data.check(m)  # what diagnose checks it with
    assert data.read_csv(_write(tmp_path, _rows(), "zero.csv")).time_note is None


def test_binary_file_is_bad_input(tmp_path):
    path = tmp_path / "m.csv"
    path.write_bytes(b"\xff\xfe\x00\x81" * 10)
    with pytest.raises(InputError, match=r"m\.csv: not a text file"):
        data.read_csv(path)


def test_a_folder_loads_as_a_data_set(tmp_path):
    for name in ("b_push", "a_fall"):
        _write(tmp_path, _rows(), f"{name}.csv")
    _write(tmp_path, "not data", "readme.txt")
    ds = data.read_dataset(tmp_path)
    assert data.names(ds) == ["a_fall", "b_push"]
    assert data.names(data.read_dataset([tmp_path / "b_push.csv", tmp_path / "a_fall.csv"])) == ["b_push", "a_fall"]


@pytest.mark.parametrize("setup,message", [
    (lambda d: d / "missing.csv", "{d}/missing.csv: no such file or folder"),
    (lambda d: (d / "empty").mkdir() or d / "empty", "{d}/empty: folder has no .csv files"),
])
def test_bad_data_set_paths(tmp_path, setup, message):
    with pytest.raises(InputError) as info:
        data.read_dataset(setup(tmp_path))
    assert str(info.value) == message.format(d=tmp_path)


def test_two_experiments_with_one_name_are_bad_input(tmp_path):
    a = _write(tmp_path, "# name: fall\n" + _rows(), "a.csv")
    b = _write(tmp_path, "# name: fall\n" + _rows(), "b.csv")
    with pytest.raises(InputError) as info:
        data.read_dataset([a, b])
    assert str(info.value) == f"{b}: experiment name 'fall' is already used by {a}"


def test_writing_bad_data_leaves_nothing(tmp_path):
    m = data.Measurement(np.arange(5) / 1000, np.zeros(5), 0.0)
    with pytest.raises(InputError, match="only 5 samples"):
        data.write_csv(tmp_path / "out" / "m.csv", m)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


# ---------------------------------------------------------------------------------------
# the sensor


@pytest.mark.parametrize("t_last,rate,n", [(0.3, 1000.0, 301), (0.2625, 1000.0, 263), (0.1, 333.0, 34), (1.0, 10.0, 11)])
def test_sample_times(t_last, rate, n):
    t = sensor.sample_times(t_last, rate)
    assert t.size == n and t[0] == 0.0 and t[-1] <= t_last + 1e-9
    np.testing.assert_allclose(np.diff(t), 1 / rate, rtol=1e-9)


def test_resampling_a_fine_grid_is_exact_on_its_points():
    t = np.arange(3001) * 1e-4
    x = np.sin(7 * t)
    ts = sensor.sample_times(t[-1], 1000.0)
    np.testing.assert_allclose(sensor.resample(t, x, ts), np.sin(7 * ts), rtol=0, atol=1e-15)


def test_noise_statistics_and_seed():
    s = sensor.Sensor(rate=1000, noise=math.radians(0.02), seed=7)
    theta = np.full(20000, 0.1)
    a, b = s.read(theta), s.read(theta)
    np.testing.assert_array_equal(a, b)  # the seed fixes the samples
    assert np.std(a - theta) == pytest.approx(math.radians(0.02), rel=0.02)
    assert abs(np.mean(a - theta)) < 4 * math.radians(0.02) / math.sqrt(theta.size)
    assert not np.array_equal(sensor.Sensor(rate=1000, noise=math.radians(0.02), seed=8).read(theta), a)


def test_quantization_is_to_multiples_of_the_quantum():
    q = math.radians(0.005)
    out = sensor.quantize(np.linspace(-0.3, 0.3, 1001), q)
    np.testing.assert_allclose(out / q, np.round(out / q), rtol=0, atol=1e-9)
    assert np.max(np.abs(out - np.linspace(-0.3, 0.3, 1001))) <= q / 2 + 1e-15


def test_sensor_effects_come_before_noise():
    bias = effects.parse_effect("sensor_bias:offset=0.01")
    out = sensor.Sensor.from_degrees(1000, 0.0, 0.0).read(np.array([0.1, 0.2]), [bias])
    np.testing.assert_allclose(out, [0.11, 0.21], rtol=0, atol=1e-16)


@pytest.mark.parametrize("kwargs,message", [
    ({"rate": 0}, "sample rate must be > 0 and <= 10000 Hz, got 0"),
    ({"rate": 2e4}, "sample rate must be > 0 and <= 10000 Hz, got 20000.0"),
    ({"noise": -1e-4}, "sensor noise must be a finite number >= 0, got -0.0001"),
    ({"quantum": float("nan")}, "sensor quantum must be a finite number >= 0, got nan"),
    ({"seed": -1}, "sensor seed must be an integer >= 0, got -1"),
])
def test_bad_sensor(kwargs, message):
    with pytest.raises(InputError) as info:
        sensor.Sensor(**kwargs)
    assert str(info.value) == message
