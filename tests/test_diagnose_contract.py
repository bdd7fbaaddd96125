"""The command-line contract of ``diagnose`` (docs/conventions.md §8) on the inputs that once
broke it: each ends with exit 0 or 2, at most one line on stderr, no traceback and
nothing half-written."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from platform_sim import data
from platform_sim.diagnose import MAX_SAMPLES
from platform_sim.diagnose.design import MAX_DESIGNED

RNG = np.random.default_rng(0)
N = 300


def csv(path, theta, force=0.0, column="theta", n=None):
    n = len(theta) if n is None else n
    theta = np.broadcast_to(theta, (n,))
    force = np.broadcast_to(force, (n,))
    rows = "".join(f"{i / 1000!r},{th!r},{f!r}\n" for i, (th, f) in enumerate(zip(theta.tolist(), force.tolist())))
    path.write_text(f"t,{column},force\n" + rows)
    return path


def noisy(n=N, start=-0.2269):
    return start + 3e-4 * RNG.normal(size=n)


def leftovers(folder, inputs):
    return sorted(p.name for p in folder.iterdir() if p.name not in inputs)


@pytest.mark.parametrize("make, message", [
    (lambda p: csv(p, np.full(N, 6.0)), "is no pose of the mechanism"),
    (lambda p: csv(p, np.full(N, 1000.0), column="theta_deg"), "in.csv:2: column 'theta_deg' (2): |theta_deg| = 1000"),
    (lambda p: csv(p, np.full(N, -0.2269)), "no measurement noise"),
    (lambda p: csv(p, noisy(), force=1e9), "diverges under the measured force (|force| up to 1e+09 N)"),
    (lambda p: csv(p, noisy(MAX_SAMPLES + 1)), f"in.csv:{MAX_SAMPLES + 2}: column 't' (1): too many samples"),
], ids=["theta 6 rad", "theta_deg 1000", "constant noise-free", "1e9 N", "too many samples"])
def test_bad_data_is_one_line_exit_2_and_leaves_nothing(cli, tmp_path, make, message):
    make(tmp_path / "in.csv")
    code, _, err = cli("diagnose", tmp_path / "in.csv", "--out", tmp_path / "out", "--no-render", "--quiet")
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert message in err
    assert leftovers(tmp_path, {"in.csv"}) == []


def _spread(path, n=20, span=95000.0):
    rows = "".join(f"{t!r},{-0.2269 + 3e-4 * RNG.normal()!r},0.0\n" for t in np.linspace(0.0, span, n).tolist())
    path.write_text("t,theta,force\n" + rows)


@pytest.mark.parametrize("make, message", [
    (lambda d: _spread(d / "in.csv"), "the runs span 95000 s, more than the 60 s of simulated time"),
    (lambda d: [csv(d / f"r{k:04d}.csv", noisy(10)) for k in range(1000)], "1000 runs, more than the 50"),
    (lambda d: (d / "in.csv").write_text(f"# name: {'x' * 5000}\n" + csv(d / "tmp.csv", noisy()).read_text()),
     "is 5000 characters long (at most 100 printable characters"),
    (lambda d: (d / "in.csv").write_text("# payload: mass=0.05,x=0\n" + csv(d / "tmp.csv", noisy()).read_text()),
     "in.csv:1: metadata 'payload': load 1 'mass=0.05,x=0': missing parameter(s) y"),
], ids=["20 samples over 95000 s", "1000 runs", "a 5000-character name", "a payload without y"])
def test_work_is_bounded_before_it_starts(cli, tmp_path, make, message):
    """Issue 18, findings 4, 5 and 19: what would run for hours (1e9 steps a rollout; a
    thousand θ0 in every fit) or fail late (a name too long for a file name) is refused at
    once: one line, exit 2, nothing written."""
    data_dir = tmp_path / "data"
    data_dir.mkdir()
    make(data_dir)
    (data_dir / "tmp.csv").unlink(missing_ok=True)
    code, _, err = cli("diagnose", data_dir, "--out", tmp_path / "out", "--no-render", "--quiet")
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert message in err
    assert leftovers(tmp_path, {"data"}) == []


@pytest.mark.parametrize("setup, out, message", [
    (lambda p: (p / "file").write_text("x"), "file", "is a file, not a folder"),
    (lambda p: (p / "file").write_text("x"), "file/sub", "file' is not a folder"),
    (lambda p: None, "/dev/null", "is a character device, not a folder"),
    (lambda p: None, "/dev/full", "is a character device, not a folder"),
    (lambda p: None, "/dev/platform-sim-test", "is under /dev, not a place for results"),
    (lambda p: None, "/proc/platform-sim-test", "is under /proc, not a place for results"),
], ids=["a file", "under a file", "/dev/null", "/dev/full", "a new folder under /dev", "under /proc"])
def test_out_is_checked_before_the_work(cli, tmp_path, setup, out, message):
    setup(tmp_path)
    csv(tmp_path / "in.csv", noisy())
    target = out if out.startswith("/") else tmp_path / out
    code, _, err = cli("diagnose", tmp_path / "in.csv", "--out", target, "--quiet")
    assert code == 2 and err.count("\n") == 1 and message in err
    assert leftovers(tmp_path, {"in.csv", "file"}) == []


def test_a_file_too_large_is_refused_before_it_is_read(cli, tmp_path, monkeypatch):
    csv(tmp_path / "in.csv", noisy())
    monkeypatch.setattr(data, "MAX_FILE_BYTES", 1000)
    code, _, err = cli("diagnose", tmp_path / "in.csv", "--out", tmp_path / "out")
    assert code == 2 and err.count("\n") == 1 and "a measurement file may have" in err


def test_memory_error_while_reading_is_one_line(cli, tmp_path, monkeypatch):
    csv(tmp_path / "in.csv", noisy())

    def boom(*args):
        raise MemoryError

    monkeypatch.setattr(data, "_parse", boom)
    code, _, err = cli("diagnose", tmp_path / "in.csv", "--out", tmp_path / "out")
    assert code == 2 and err.count("\n") == 1 and "too large to read into memory" in err
    assert leftovers(tmp_path, {"in.csv"}) == []


def test_max_effects_0_says_none_was_tried(cli, tmp_path):
    t = np.arange(N) / 1000
    csv(tmp_path / "in.csv", -0.2269 + 0.5 * t**2 + 3e-4 * RNG.normal(size=N))  # not the model's fall
    code, out, err = cli("diagnose", tmp_path / "in.csv", "--out", tmp_path / "out", "--max-effects", "0",
                         "--no-render", "--quiet")
    assert code == 0 and err == ""
    j = json.loads((tmp_path / "out" / "diagnosis.json").read_text())
    assert j["effects"] == [] and j["candidates"] == [] and j["explained"] is False
    assert j["verdict"].startswith("No candidate was tried") and "No candidate was tried" in out


@pytest.mark.slow  # 14 s: the ambiguity designs' cap (9 samples are refused in the default suite, test_data.py)
def test_exactly_ten_samples_are_diagnosed(cli, tmp_path):
    """Ten samples determine little: many candidates come out ambiguous, and runs to tell
    them apart are proposed for the closest MAX_DESIGNED only (the report says so)."""
    csv(tmp_path / "in.csv", -0.2269 + 3e-4 * np.random.default_rng(0).normal(size=10))
    code, _, err = cli("diagnose", tmp_path / "in.csv", "--out", tmp_path / "out", "--max-effects", "1",
                       "--no-render", "--quiet")
    assert code == 0 and err == ""
    j = json.loads((tmp_path / "out" / "diagnosis.json").read_text())
    assert len(j["experiments"][0]["before"]["phases"]) > 0 and math.isfinite(j["rmse_before_deg"])
    assert not j["explained"]
    amb = j["effects"][0]["ambiguous_with"]
    assert len(amb) > MAX_DESIGNED
    assert all(a["tell_apart"] is not None for a in amb[:MAX_DESIGNED])
    assert all(a["tell_apart"] is None for a in amb[MAX_DESIGNED:])
    report = (tmp_path / "out" / "report.md").read_text()
    assert report.count(f"only the {MAX_DESIGNED} closest alternatives get one") == len(amb) - MAX_DESIGNED
