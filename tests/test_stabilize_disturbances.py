"""The base disturbances of CONVENTIONS §9: their formulas and their specs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platform_sim.errors import InputError
from platform_sim.stabilize import disturbances as dist

DEG = math.pi / 180


def _fd_consistent(d: dist.Disturbance, t: np.ndarray, rtol: float = 1e-5) -> None:
    """The closed-form rates match central differences of the closed-form values."""
    h = 1e-6
    a, b, c = d.state(t - h), d.state(t), d.state(t + h)
    for val, rate in (("psi", "dpsi"), ("dpsi", "ddpsi"), ("z", "dz"), ("dz", "ddz")):
        fd = (getattr(c, val) - getattr(a, val)) / (2 * h)
        scale = max(np.abs(getattr(b, rate)).max(), 1e-12)
        assert np.abs(fd - getattr(b, rate)).max() <= rtol * scale, (val, rate)


SPECS = {
    "pitch_sine:amp_deg=1,freq_hz=2": lambda t: (1 * DEG * np.sin(2 * np.pi * 2 * t), 0 * t),
    "bounce_sine:amp_mm=2,freq_hz=5": lambda t: (0 * t, 2e-3 * np.sin(2 * np.pi * 5 * t)),
    "pitch_chirp:amp_deg=1.5,f0_hz=1,f1_hz=9": lambda t: (
        1.5 * DEG * np.sin(2 * np.pi * (1 * t + (9 - 1) * t**2 / (2 * 2.0))), 0 * t),
}


@pytest.mark.parametrize("spec", list(SPECS))
def test_formulas_of_section_9(spec):
    d = dist.parse(spec, 2.0)
    t = np.linspace(0, 2.0, 2001)
    psi, z = SPECS[spec](t)
    st = d.state(t)
    np.testing.assert_allclose(st.psi, psi, rtol=0, atol=1e-15)
    np.testing.assert_allclose(st.z, z, rtol=0, atol=1e-15)
    _fd_consistent(d, t[1:-1])


def test_chirp_sweeps_from_f0_to_f1_over_the_run():
    d = dist.parse("pitch_chirp:amp_deg=1,f0_hz=1,f1_hz=9", 2.0)
    # ψ̇ = A ω(t) cos(...): the instantaneous frequency is ω/(2π) = f0 + (f1 − f0) t / T.
    for t, f in ((0.0, 1.0), (1.0, 5.0), (2.0, 9.0)):
        st = d.state(np.array([t]))
        arg = 2 * np.pi * (t + 8 * t**2 / 4)
        assert st.dpsi[0] == pytest.approx(DEG * 2 * np.pi * f * np.cos(arg), rel=1e-12)


def test_gait_profile():
    d = dist.parse("gait", 1.2)
    F, A, Z, I = 2.0, 3 * DEG, 5e-3, 0.5 * DEG
    np.testing.assert_allclose(d.footfalls, [0.25, 0.5, 0.75, 1.0])  # k/(2F) ≤ T
    # Each footfall makes ψ̇ jump by I 2π 25 Hz (the impact's damped sine starts with that slope).
    assert [i.t for i in d.impulses] == [0.25, 0.5, 0.75, 1.0]
    for imp in d.impulses:
        before, after = d.state(np.array([imp.t - 1e-12])), d.state(np.array([imp.t]))
        assert after.dpsi[0] - before.dpsi[0] == pytest.approx(I * 2 * np.pi * 25.0, rel=1e-6)
        assert imp.dpsi == pytest.approx(I * 2 * np.pi * 25.0, rel=1e-12)
    # Before the first footfall only the two sines; z = Z sin(4πFt) throughout.
    t = np.linspace(0, 0.249, 250)
    st = d.state(t)
    np.testing.assert_allclose(st.psi, A * np.sin(2 * np.pi * F * t) + 0.3 * A * np.sin(4 * np.pi * F * t + 0.5), atol=1e-15)
    t = np.linspace(0, 1.2, 1201)
    np.testing.assert_allclose(d.state(t).z, Z * np.sin(4 * np.pi * F * t), atol=1e-15)
    # One impact alone: I e^(−s/0.02) sin(2π 25 s) after its footfall.
    s = 0.013
    one = dist.Gait(F, 0.0, 0.0, 0.5 * DEG, duration=0.3).state(np.array([0.25 + s]))
    assert one.psi[0] == pytest.approx(I * np.exp(-s / 0.02) * np.sin(2 * np.pi * 25 * s), rel=1e-12)
    # Away from the footfalls the rates are the derivatives of the values.
    _fd_consistent(d, np.array([0.1, 0.3, 0.6, 0.8, 1.1]))


def test_disturbances_add_up():
    a, b = "pitch_sine:amp_deg=1,freq_hz=2", "bounce_sine:amp_mm=2,freq_hz=5"
    t = np.linspace(0, 1, 101)
    total = dist.parse_all([a, b, a], 1.0).state(t)
    one_a, one_b = dist.parse(a, 1.0).state(t), dist.parse(b, 1.0).state(t)
    np.testing.assert_allclose(total.psi, 2 * one_a.psi, atol=1e-16)
    np.testing.assert_allclose(total.z, one_b.z, atol=1e-16)


def test_csv_trunk_is_splined(tmp_path):
    t = np.arange(0, 1.0001, 1e-3)
    f = tmp_path / "trunk.csv"
    f.write_text("# a measured trunk\nz,t,pitch,extra\n" + "".join(
        f"{1e-3 * np.sin(2 * np.pi * 3 * x):.17g},{x:.17g},{0.02 * np.sin(2 * np.pi * 2 * x):.17g},7\n" for x in t))
    d = dist.parse(f"csv:{f}", 1.0)
    tt = np.linspace(0.1, 0.9, 97)
    st = d.state(tt)
    np.testing.assert_allclose(st.psi, 0.02 * np.sin(2 * np.pi * 2 * tt), atol=1e-12)
    np.testing.assert_allclose(st.dpsi, 0.02 * 2 * np.pi * 2 * np.cos(2 * np.pi * 2 * tt), rtol=0, atol=1e-8)
    np.testing.assert_allclose(st.z, 1e-3 * np.sin(2 * np.pi * 3 * tt), atol=1e-12)


BAD = {
    "wobble:amp_deg=1": "unknown disturbance 'wobble'",
    "pitch_sine:amp_deg=1,freq=2": "unknown key 'freq'",
    "pitch_sine:amp_deg=1": "missing freq_hz",
    "pitch_sine:amp_deg=nan,freq_hz=2": "amp_deg must be finite",
    "pitch_sine:amp_deg=inf,freq_hz=2": "amp_deg must be finite",
    "pitch_sine:amp_deg=1,freq_hz=-2": "freq_hz must be >= 0",
    "bounce_sine:amp_mm=x,freq_hz=2": "is not a number",
    "bounce_sine:amp_mm=1,amp_mm=2,freq_hz=2": "given twice",
    "pitch_chirp:amp_deg=1,f0_hz=1,f1_hz=": "f1_hz needs a value",
    "gait:freq_hz=0": "freq_hz must be > 0",
    "csv:": "csv needs a file",
    "csv:/nonexistent/trunk.csv": "cannot read",
}


@pytest.mark.parametrize("spec", list(BAD))
def test_bad_specs_raise_one_line(spec):
    with pytest.raises(InputError) as err:
        dist.parse(spec, 1.0)
    assert BAD[spec] in str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("content, message", [
    ("t,z\n0,0\n", "missing column 'pitch'"),
    ("t,pitch\n0,0\n0.1,0\n0.1,0\n0.3,0\n0.4,0\n", ":4: column t: time not strictly increasing"),
    ("t,pitch\n0,0\n0.1,nan\n0.2,0\n0.3,0\n", ":3: column pitch"),
    ("t,pitch\n0,0\n0.1,0\n", "at least 4"),
    ("# only a comment\n", "empty"),
])
def test_bad_csv(tmp_path, content, message):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    with pytest.raises(InputError) as err:
        dist.parse(f"csv:{f}", 1.0)
    assert message in str(err.value)
