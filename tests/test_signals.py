"""SIGINT and SIGTERM at any moment (docs/conventions.md §8, issue 18 finding 1): the
command ends with one line ``error: interrupted by SIG...``, exit 2, and nothing
half-written, also when the signal arrives during the imports or inside a library that
swallows the exception it raises.

Every signal comes from inside the command, at a moment fixed by the test (a patched
function sends it), never raced for from outside: a signal sent after the command had
ended once gave exit 0 on a loaded machine.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_diagnose_contract import csv, noisy

import platform_sim
from platform_sim import outputs, render
from platform_sim.errors import Interrupted

SRC = Path(platform_sim.__file__).resolve().parents[1]
GL_OK, GL_REASON = render.available()
needs_gl = pytest.mark.skipif(not GL_OK, reason=f"no offscreen OpenGL here: {GL_REASON}")
SIGNALS = [signal.SIGTERM, signal.SIGINT]

SWALLOWER = '''
import os, signal

class _SignalOnSetName:
    """A class attribute whose __set_name__ sends the signal: Python 3.11 turns the
    exception the handler raises there into a RuntimeError, and a library that catches
    Exception (as matplotlib's import does) swallows it."""

    def __init__(self, signum):
        self.signum = signum

    def __set_name__(self, owner, name):
        os.kill(os.getpid(), self.signum)
        for _ in range(1000):  # the handler runs here, at a bytecode boundary
            pass


def swallow_a_signal(signum):
    try:
        type("C", (), {"x": _SignalOnSetName(signum)})
    except Exception:
        pass
'''


def _listing(folder: Path) -> list[str]:
    """Every path under ``folder``, hidden ones included."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _python_c(code: str, **kwargs) -> subprocess.CompletedProcess:
    """``python -c code`` with this checkout's package and headless figures."""
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-c", code], env=env, text=True, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, timeout=300, **kwargs)


def _interrupted(err: str, signum: int) -> bool:
    """The command's stderr ends with the one line of an interrupted command, no traceback
    (progress lines may come before)."""
    return err.splitlines()[-1:] == [f"error: interrupted by {signal.Signals(signum).name}"] and "Traceback" not in err


@pytest.fixture
def handlers():
    """cli.main's SIGINT/SIGTERM handlers, installed for an in-process test."""
    outputs.reset_signals()
    old = {s: signal.signal(s, outputs.on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for s, h in old.items():
        signal.signal(s, h)
    outputs.reset_signals()


@pytest.fixture
def swallow():
    """``swallow(signum)`` sends the signal inside a library that swallows what it raises."""
    namespace: dict = {}
    exec(SWALLOWER, namespace)
    return namespace["swallow_a_signal"]


# ---------------------------------------------------------------------------------------
# the moments of finding 1: the imports, a library that swallows the exception


@pytest.mark.parametrize("signum", SIGNALS)
def test_a_signal_swallowed_during_the_imports_ends_the_command(tmp_path, signum):
    """Finding 1: SIGTERM about 2 s after the start, inside matplotlib's import, was
    swallowed there; the command went on and wrote its output, exit 0, and every later
    signal was ignored. Here the signal comes during the import of MuJoCo (which every
    command loads), from inside a swallowing library as in that import."""
    out = tmp_path / "a.csv"
    code = (SWALLOWER + "import importlib.abc, sys\n"
            "class Hook(importlib.abc.MetaPathFinder):\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'mujoco':\n"
            "            sys.meta_path.remove(self)\n"
            f"            swallow_a_signal({int(signum)})\n"
            "        return None  # the import goes on as usual\n"
            "sys.meta_path.insert(0, Hook())\n"
            "from platform_sim import cli\n"
            "assert 'mujoco' not in sys.modules\n"
            f"sys.exit(cli.main(['simulate', '--model', 'analytic', '--theta0-deg', '-13', '--out', {str(out)!r}]))")
    proc = _python_c(code)
    assert proc.returncode == 2 and _interrupted(proc.stderr, signum), proc.stderr
    assert _listing(tmp_path) == []


@pytest.mark.parametrize("signum", SIGNALS)
def test_a_signal_swallowed_during_the_work_ends_the_command_before_it_writes(cli, tmp_path, monkeypatch,
                                                                             swallow, signum):
    """The same swallow in the middle of the work (not during an import): the signal is
    remembered, the command stops at its next safe point, and nothing is committed."""
    import platform_sim.commands.simulate as simulate

    measure = simulate.make_measurement

    def swallowing(*args, **kwargs):
        swallow(signum)
        return measure(*args, **kwargs)

    monkeypatch.setattr(simulate, "make_measurement", swallowing)
    code, out, err = cli("simulate", "--model", "analytic", "--theta0-deg", "-13", "--out", tmp_path / "a.csv")
    assert code == 2 and _interrupted(err, signum) and out == ""
    assert _listing(tmp_path) == []
    with outputs.atomic_file(tmp_path / "next.txt") as fh:  # the command's signal ended with it
        fh.write("written")
    assert (tmp_path / "next.txt").read_text() == "written"


def test_after_a_swallowed_signal_the_next_one_raises(handlers, swallow):
    swallow(signal.SIGTERM)  # gone as far as the library knows
    with pytest.raises(Interrupted) as exc:
        outputs.checkpoint()  # a safe point: a progress line, a commit, the command's end
    assert exc.value.signum == signal.SIGTERM
    with pytest.raises(Interrupted):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1)  # the handler raises before this ends
    outputs.reset_signals()
    outputs.checkpoint()  # a new command starts clean


def test_a_second_signal_while_the_first_unwinds_is_only_recorded(handlers):
    """The cleanup that the first signal set off (``finally`` and ``except`` blocks) runs
    to its end whatever arrives meanwhile."""
    cleaned = []
    with pytest.raises(Interrupted) as exc:
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1)
        finally:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.1)
            cleaned.append(True)
    assert cleaned == [True] and exc.value.signum == signal.SIGTERM


def test_signal_in_an_uninterrupted_step_waits_for_its_end(handlers):
    """A signal inside the steps that must not be cut in two (creating a temporary and
    remembering it; moving the staged files; the imports) arrives when they end; a second
    is only recorded."""
    done = []
    with pytest.raises(Interrupted) as exc:
        with outputs.holding_signals():
            os.kill(os.getpid(), signal.SIGTERM)
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.1)
            done.append(True)
    assert done == [True] and exc.value.signum == signal.SIGTERM


# ---------------------------------------------------------------------------------------
# signals while outputs are written


@pytest.mark.parametrize("signum", SIGNALS)
def test_signal_while_validate_stages_leaves_nothing(cli, tmp_path, monkeypatch, validation_as_run, signum):
    """The signal comes from inside validate's first figure write, into its staging folder
    (validation's result is the session's: what is tested is the write)."""
    import matplotlib.figure

    save = matplotlib.figure.Figure.savefig

    def save_then_signal(fig, path, *args, **kwargs):
        save(fig, path, *args, **kwargs)
        assert Path(path).parent.name.startswith(".v.stage.") and Path(path).exists(), path
        os.kill(os.getpid(), signum)
        time.sleep(5)  # the handler raises before this ends

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", save_then_signal)
    code, _, err = cli("validate", "--out", tmp_path / "v")
    assert code == 2 and _interrupted(err, signum)
    assert all(ln.startswith("validate: ") for ln in err.splitlines()[:-1])
    assert _listing(tmp_path) == []


@needs_gl
def test_sigterm_while_render_writes_the_gif_leaves_nothing(tmp_path):
    """The signal comes from inside Pillow's GIF writer, with the temporary file half
    written: polling for that file from here and signalling then is a race the command
    can win (the write takes about a second), and it did once on a loaded machine."""
    code = ("import os, signal, sys, time; from PIL import GifImagePlugin; from platform_sim import cli\n"
            "save = GifImagePlugin._save_all\n"
            "def save_then_signal(im, fp, filename):\n"
            "    save(im, fp, filename); fp.flush(); os.kill(os.getpid(), signal.SIGTERM); time.sleep(60)\n"
            "GifImagePlugin.Image.register_save_all('GIF', save_then_signal)\n"
            f"sys.exit(cli.main(['render', '--experiment', 'fall', '--fps', '2', '--quiet', '--out', "
            f"{str(tmp_path / 'x.gif')!r}]))")
    proc = _python_c(code)
    assert proc.returncode == 2 and _interrupted(proc.stderr, signal.SIGTERM)
    assert _listing(tmp_path) == []


@pytest.mark.parametrize("signum", SIGNALS)
@pytest.mark.parametrize("writer", ["atomic_file", "atomic_path", "staged_dir"])
def test_signal_inside_an_output_writer_removes_its_temporary(tmp_path, handlers, writer, signum):
    # The folders it had to make go too.
    target = tmp_path / "new" / "deeper" / ("out" if writer == "staged_dir" else "out.txt")
    with pytest.raises(Interrupted):
        with getattr(outputs, writer)(target) as handle:
            if writer == "staged_dir":
                (handle / "a.txt").write_text("half")
            elif writer == "atomic_file":
                handle.write("half")
            os.kill(os.getpid(), signum)
            time.sleep(1)  # the handler raises before this ends
    assert _listing(tmp_path) == []


@pytest.mark.parametrize("writer", ["atomic_file", "staged_dir"])
def test_a_writer_commits_nothing_after_a_swallowed_signal(tmp_path, handlers, swallow, writer):
    target = tmp_path / ("out" if writer == "staged_dir" else "out.txt")
    with pytest.raises(Interrupted):
        with getattr(outputs, writer)(target) as handle:
            if writer == "staged_dir":
                (handle / "a.txt").write_text("whole")
            else:
                handle.write("whole")
            swallow(signal.SIGTERM)  # the write goes on to its end
    assert _listing(tmp_path) == []


@pytest.mark.parametrize("argv", [
    lambda p: ["diagnose", str(csv(p / "in.csv", noisy())), "--max-effects", "0", "--no-render", "--quiet"],
    lambda p: ["stabilize", "--disturbance", "pitch_sine:amp_deg=1,freq_hz=2", "--controller", "hold",
               "--sensor", "ideal", "--t-end", "0.5"],
], ids=["diagnose", "stabilize"])
def test_signal_while_a_report_is_written_keeps_the_earlier_folder(cli, tmp_path, monkeypatch, argv):
    """SIGTERM from inside the first figure's write (so in the middle of the staged report,
    at a moment fixed here rather than raced for): exit 2, one line, and the folder as it
    was, the user's file in it untouched."""
    import matplotlib.figure

    save = matplotlib.figure.Figure.savefig

    def save_then_signal(fig, *args, **kwargs):
        save(fig, *args, **kwargs)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises before this ends

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", save_then_signal)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "notes.txt").write_text("mine")
    code, _, err = cli(*argv(tmp_path), "--out", tmp_path / "out")
    assert code == 2 and _interrupted(err, signal.SIGTERM)
    assert _listing(tmp_path / "out") == ["notes.txt"] and (tmp_path / "out" / "notes.txt").read_text() == "mine"
    assert [p for p in _listing(tmp_path) if p.startswith(".")] == []
