"""Force profiles (``simulate --force-profile``): closed forms, the two models on the same
staircase, the CSV's force column, and bad specs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platform_sim import experiments, force_profiles as fp, validation
from platform_sim.data import read_csv
from platform_sim.errors import InputError

HOLD = 1e-3


def _chirp(t, amp, f0, f1, t1, offset=0.0):
    tk = math.floor(t / HOLD + 1e-9) * HOLD
    return offset + amp * math.sin(2 * math.pi * (f0 * tk + (f1 - f0) * tk**2 / (2 * t1)))


@pytest.mark.parametrize("spec, t, expected", [
    # step: the offset before `at`, offset + level from the control sample at `at` on
    ("step:level=0.2,at=0.05,offset=0.1", 0.0495, 0.1),
    ("step:level=0.2,at=0.05,offset=0.1", 0.05, 0.3),
    ("step:level=0.2,at=0.05,offset=0.1", 0.0509, 0.3),
    # a step inside a control sample starts at the next one
    ("step:level=0.2,at=0.0505", 0.0509, 0.0),
    ("step:level=0.2,at=0.0505", 0.051, 0.2),
    # square: +amp on the first half period, then -amp
    ("square:amp=0.2,freq_hz=5", 0.0, 0.2),
    ("square:amp=0.2,freq_hz=5", 0.0999, 0.2),
    ("square:amp=0.2,freq_hz=5", 0.1, -0.2),
    ("square:amp=0.2,freq_hz=5,offset=0.2", 0.25, 0.4),
    # 3 Hz switches at 1/6 s = 0.1667 s, inside a control sample: the command switches at 0.167
    ("square:amp=0.2,freq_hz=3", 0.1669, 0.2),
    ("square:amp=0.2,freq_hz=3", 0.1670, -0.2),
    # chirp: the sine of the linear sweep's phase at the control sample's start
    ("chirp:amp=0.2,f0_hz=1,f1_hz=20,t1=0.5", 0.2345, _chirp(0.2345, 0.2, 1, 20, 0.5)),
    ("chirp:amp=0.2,f0_hz=1,f1_hz=20,t1=0.5,offset=0.1", 0.4999, _chirp(0.4999, 0.2, 1, 20, 0.5, 0.1)),
    # after t1 it stays at f1 with a continuous phase: φ(t1) = 2π (f0 + f1) t1 / 2
    ("chirp:amp=0.2,f0_hz=1,f1_hz=20,t1=0.5", 0.6,
     0.2 * math.sin(2 * math.pi * ((1 + 20) * 0.5 / 2 + 20 * 0.1))),
    # prbs: the first 15 bits are the start state, least significant bit first (5 = 101b)
    ("prbs:amp=0.1,period=0.01,seed=5", 0.005, 0.1),
    ("prbs:amp=0.1,period=0.01,seed=5", 0.015, -0.1),
    ("prbs:amp=0.1,period=0.01,seed=5,offset=0.2", 0.025, 0.3),
    ("prbs:amp=0.1,period=0.01,seed=5", 0.145, -0.1),
])
def test_profile_values_match_their_closed_form(spec, t, expected):
    assert fp.parse(spec, hold=HOLD)(t) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("seed", [1, 5, 12345, fp.LFSR_LENGTH])
def test_prbs_is_a_maximal_length_sequence(seed):
    b = fp.lfsr_bits(seed).astype(int)
    assert np.array_equal(b[15:], b[1:-14] ^ b[:-15])  # b[n] = b[n-14] xor b[n-15]
    assert b.sum() == 2**14  # a maximal-length sequence has one more 1 than 0s
    # every nonzero 15-bit window occurs once per period: the period is 2^15 - 1
    windows = {int("".join(map(str, np.roll(b, -k)[:15])), 2) for k in range(0, fp.LFSR_LENGTH, 97)}
    assert len(windows) == len(range(0, fp.LFSR_LENGTH, 97))


@pytest.mark.parametrize("spec", ["square:amp=0.2,freq_hz=7", "chirp:amp=0.3,f0_hz=2,f1_hz=40,t1=0.2",
                                  "prbs:amp=0.1,period=0.0023", "step:level=1,at=0.0123"])
def test_profiles_are_constant_over_each_control_sample(spec):
    f = fp.parse(spec, hold=HOLD)
    tk = np.arange(200) * HOLD
    inside = tk[:, None] + HOLD * np.array([0.0, 0.3, 0.999999])
    assert np.array_equal(f(inside), np.repeat(f(tk)[:, None], 3, axis=1))


def test_csv_profile_is_a_zero_order_hold(tmp_path):
    path = tmp_path / "f.csv"
    path.write_text("# a comment\nforce,t\n0.1,0\n-0.2,0.0105\n0.3,0.02\n")
    f = fp.parse(f"csv:{path}", hold=HOLD)
    # the switch at 0.0105 s lies inside a control sample: it applies from 0.011 s
    assert [f(t) for t in (0.0, 0.0104, 0.0109, 0.011, 0.0199, 0.02, 5.0)] == [0.1, 0.1, 0.1, -0.2, -0.2, 0.3, 0.3]


@pytest.mark.parametrize("spec, t_end, gravity", [
    # push-like (from -13 deg, friction on) but without gravity and with a zero-mean force,
    # so that the platform swings back and forth through the switches instead of leaving
    ("square:amp=0.2,freq_hz=5", 0.5, False),
    ("chirp:amp=0.2,f0_hz=1,f1_hz=30", 0.2, False),
    # the push itself, until 25 deg: MuJoCo's run spans two rollout chunks
    ("square:amp=0.2,freq_hz=20,offset=0.2", None, True),
])
def test_mujoco_matches_analytic_under_a_profile(spec, t_end, gravity):
    force = fp.parse(spec, hold=HOLD, t_end=t_end)
    push = experiments.standard("push_gravity_friction")
    exp = experiments.Experiment("push_profile", push.theta0, force, gravity=gravity, t_end=t_end)
    mj = experiments.run_mujoco(exp)
    an = experiments.run_analytic(exp, mj.t)
    assert len(an.t) == len(mj.t) > 1000
    if t_end is not None:
        assert len(mj.t) == round(t_end / 1e-4) + 1
    # MuJoCo applied the profile's staircase, the one the analytic model integrates
    assert np.array_equal(mj.extra["force"], force(mj.t))
    assert np.count_nonzero(np.diff(mj.extra["force"])) >= 4
    assert np.max(np.abs(np.degrees(mj.theta - an.theta))) < validation.DYNAMIC_TOL_DEG


@pytest.mark.parametrize("model", ["mujoco", "analytic"])
@pytest.mark.parametrize("spec", ["square:amp=0.2,freq_hz=20,offset=0.1", "prbs:amp=0.3,period=0.004,seed=7"])
@pytest.mark.parametrize("t_end", [["--t-end", 0.2], []])  # without: MuJoCo runs in chunks until 25 deg
def test_the_csv_carries_the_profile(cli, tmp_path, model, spec, t_end):
    out = tmp_path / "run.csv"
    code, _, err = cli("simulate", "--model", model, "--theta0-deg", -13, *t_end, "--force-profile", spec,
                       "--out", out)
    assert code == 0, err
    m = read_csv(out)
    f = fp.parse(spec, hold=HOLD)
    assert np.array_equal(m.force, f(m.t))
    # its zero-order hold is the command at every MuJoCo step (dt = 1e-4 s)
    steps = np.arange(round(m.t[-1] / 1e-4) + 1) * 1e-4
    assert len(steps) > 1000
    assert np.array_equal(m.force_at(steps), f(steps))
    assert len(set(m.force)) == 2


@pytest.mark.parametrize("argv, message", [
    (["--force-profile", "sine:amp=1"], "unknown profile 'sine'"),
    (["--force-profile", "square:amp=0.2,freq=5"], "unknown key 'freq'"),
    (["--force-profile", "square:amp=0.2"], "missing freq_hz"),
    (["--force-profile", "square:amp=inf,freq_hz=5"], "amp must be finite"),
    (["--force-profile", "square:amp=0.2,freq_hz=-5"], "freq_hz must be > 0"),
    (["--force-profile", "chirp:amp=0.2,f0_hz=-1,f1_hz=20,t1=1"], "f0_hz must be >= 0"),
    (["--force-profile", "prbs:amp=0.2,period=-0.01"], "period must be > 0"),
    (["--force-profile", "prbs:amp=0.2,period=0.01,seed=1.5"], "seed must be a whole number"),
    (["--force-profile", "step:level=x,at=0"], "value of level is not a number"),
    (["--force-profile", "step"], "expected name:key=value"),
    (["--force-profile", "csv:{tmp}/missing.csv"], "cannot read"),
    (["--force-profile", "csv:{tmp}/bad.csv"], "bad.csv:3: column force: 'oops' is not a number"),
    (["--force-profile", "csv:{tmp}/late.csv"], "late.csv:2: column t: time must start at 0"),
    (["--force-profile", "csv:{tmp}/nocol.csv"], "missing column 'force'"),
    (["--force", 0.1, "--force-profile", "step:level=0.2,at=0"], "exclude each other"),
    (["--rate", 3000, "--force-profile", "step:level=0.2,at=0"], "not a whole number of MuJoCo steps"),
])
def test_bad_profiles_exit_2_with_one_line(cli, tmp_path, argv, message):
    (tmp_path / "bad.csv").write_text("t,force\n0,0.1\n0.01,oops\n")
    (tmp_path / "late.csv").write_text("t,force\n0.01,0.1\n")
    (tmp_path / "nocol.csv").write_text("t,f\n0,0.1\n")
    out = tmp_path / "run.csv"
    argv = [str(a).replace("{tmp}", str(tmp_path)) for a in argv]
    code, _, err = cli("simulate", "--theta0-deg", -13, "--t-end", 0.05, *argv, "--out", out)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert not out.exists()


def test_parse_errors_name_the_spec():
    with pytest.raises(InputError, match=r"^force profile 'square:amp=1': missing freq_hz$"):
        fp.parse("square:amp=1", hold=HOLD)
