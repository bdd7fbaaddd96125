"""Only regular files are read, each within a size bound (issue 18, findings 6 and 7):
every reader of a user's file (a measurement CSV, a data set folder, a ``csv:`` force
profile or disturbance, a ``--model`` MJCF, a spatial run CSV) refuses a device, a FIFO, a folder or a
socket at once, with one line naming the file, and reads a regular file line by line
with its memory bounded by a few bytes per value."""

from __future__ import annotations

import os
import signal
import socket
import tracemalloc

import numpy as np
import pytest

from platform_sim import data, force_profiles, inputs
from platform_sim.errors import InputError
from platform_sim.spatial import runfiles
from platform_sim.stabilize import design_model, disturbances

READERS = {
    "measurement": data.read_csv,
    "data set": lambda p: data.read_dataset([p.parent]),  # the folder that holds it
    "force profile": lambda p: force_profiles.parse(f"csv:{p}", hold=1e-3),
    "disturbance": disturbances.read_csv,
    "model": design_model.load,
    "spatial run": runfiles.read_csv,
}
KINDS = {
    "/dev/zero": ("a link to /dev/zero", "a character device"),
    "fifo": ("a FIFO with no writer", "a FIFO"),
    "folder": ("a folder", "a folder"),
    "socket": ("a socket", "a socket"),
}


@pytest.fixture
def watchdog():
    """Fails a test that would hang (a FIFO opened for reading waits for a writer) instead
    of hanging the suite; a safety net only: nothing here is timed."""

    def expired(signum, frame):
        raise AssertionError("the reader blocked")

    old = signal.signal(signal.SIGALRM, expired)
    signal.alarm(60)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


def _make(kind: str, path) -> list:
    """Puts a ``kind`` at ``path``; returns what must stay open meanwhile."""
    if kind == "/dev/zero":
        os.symlink("/dev/zero", path)
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "folder":
        path.mkdir()
    else:
        sock = socket.socket(socket.AF_UNIX)
        try:
            sock.bind(str(path))
        except OSError as exc:  # a temporary folder's path too long for a socket (macOS)
            sock.close()
            pytest.skip(f"no socket here: {exc}")
        return [sock]
    return []


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("reader", READERS)
def test_only_regular_files_are_read(tmp_path, watchdog, reader, kind):
    path = tmp_path / "in.csv"
    keep = _make(kind, path)
    with pytest.raises(InputError) as err:
        READERS[reader](path)
    message = str(err.value)
    assert f"{path}: is {KINDS[kind][1]}, not a " in message and "\n" not in message
    assert "only regular files are read" in message
    for k in keep:
        k.close()


@pytest.mark.parametrize("argv", [
    ["simulate", "--theta0-deg", "-13", "--t-end", "0.2", "--force-profile", "csv:/dev/zero", "--out", "{tmp}/a.csv"],
    ["diagnose", "/dev/zero", "--out", "{tmp}/o"],
    ["diagnose", "{tmp}/fifo.csv", "--out", "{tmp}/o"],
], ids=["simulate csv:/dev/zero", "diagnose /dev/zero", "diagnose fifo.csv"])
def test_the_issue_s_devices_exit_2_at_once(cli, tmp_path, watchdog, argv):
    """The reproducing commands of findings 6 and 7 (23 GB, 8.6 GB, a hang before)."""
    os.mkfifo(tmp_path / "fifo.csv")
    code, _, err = cli(*[a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert code == 2 and err.count("\n") == 1 and "only regular files are read" in err
    assert "is a character device" in err or "is a FIFO" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo.csv"]


@pytest.mark.parametrize("reader", ["measurement", "force profile"])
def test_a_file_over_the_size_bound_is_refused_before_it_is_read(tmp_path, monkeypatch, reader):
    path = tmp_path / "in.csv"
    path.write_text("t,theta,force\n" + "".join(f"{k / 1000},0,0\n" for k in range(200)))
    monkeypatch.setattr(data, "MAX_FILE_BYTES", 1000)
    size = path.stat().st_size
    with pytest.raises(InputError, match=rf"in\.csv: {size} bytes, larger than the 1000 bytes a (measurement|force "
                                         "profile) file may have"):
        READERS[reader](path)


@pytest.mark.parametrize("reader", ["measurement", "force profile"])
def test_a_line_too_long_is_refused_at_that_line(tmp_path, reader):
    """A file without line breaks would be one line in memory, however long."""
    path = tmp_path / "in.csv"
    path.write_text("t,theta,force\n0,0,0\n" + "0," * (inputs.MAX_LINE // 2 + 1) + "\n")
    with pytest.raises(InputError, match=rf"in\.csv:3: a line longer than {inputs.MAX_LINE} characters"):
        READERS[reader](path)


def test_a_profile_costs_a_few_bytes_per_value(tmp_path):
    """Finding 7: a 96 MB profile took 1.5 GB (16 bytes of memory per byte of file). Read
    line by line into packed doubles, the peak is below the file's size (2 columns of
    8 bytes per row of about 20 characters)."""
    rng = np.random.default_rng(0)
    rows = 100_000
    path = tmp_path / "profile.csv"
    force = rng.normal(size=rows)
    path.write_text("t,force\n" + "".join(f"{k / 1000!r},{f!r}\n" for k, f in enumerate(force.tolist())))
    size = path.stat().st_size
    tracemalloc.start()
    try:
        profile = force_profiles.parse(f"csv:{path}", hold=1e-3)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    np.testing.assert_array_equal(profile.force, force)
    assert len(profile.t) == rows and peak < size, (peak, size)
