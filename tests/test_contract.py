"""The command-line contract (docs/conventions.md §8) on every path of validate, simulate, render
and linearize: bad input, a closed stdout, devices and links as ``--out``, ``MUJOCO_GL``,
bugs (signals: test_signals.py).

Each case ends with exit 0 or 2 (1 for a bug: see ``platform_sim.cli``), at most one line
on stderr, no traceback, and nothing left behind: no output, no hidden ``.stage`` folder
or ``.tmp`` file.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

import platform_sim
from platform_sim import cli, experiments, outputs, render
from platform_sim.errors import InputError

SRC = Path(platform_sim.__file__).resolve().parents[1]
GL_OK, GL_REASON = render.available()
needs_gl = pytest.mark.skipif(not GL_OK, reason=f"no offscreen OpenGL here: {GL_REASON}")


def _listing(folder: Path) -> list[str]:
    """Every path under ``folder``, hidden ones included."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _popen(*argv, env_extra=None, **kwargs) -> subprocess.Popen:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]),
               **(env_extra or {}))
    return subprocess.Popen([sys.executable, "-m", "platform_sim", *map(str, argv)], env=env, text=True,
                            stderr=subprocess.PIPE, **kwargs)


def _one_error_line(err: str) -> str:
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err.strip()


# ---------------------------------------------------------------------------------------
# a closed stdout, bugs, memory


@needs_gl
def test_closed_stdout_after_the_picture_is_written_exits_0_silently(tmp_path):
    """``platform-sim render ... | true``: the picture is complete, exit 0, nothing on stderr
    (not even Python's "Exception ignored" at exit)."""
    from PIL import Image

    out = tmp_path / "x.png"
    proc = _popen("render", "--theta-deg", 3, "--width", 64, "--height", 48, "--out", out, stdout=subprocess.PIPE)
    proc.stdout.close()  # the reader leaves at once, as `true` does
    _, err = proc.communicate(timeout=120)
    assert (proc.returncode, err) == (0, "")
    with Image.open(out) as im:
        im.load()
        assert im.size == (64, 48)


def test_closed_stdout_keeps_the_exit_code_of_a_failed_check(tmp_path):
    """``validate | head`` on a validation that fails still exits 1, with its one line: a
    command that prints a long table to a reader who has gone, then fails its check."""
    code = ("import sys; from platform_sim import cli; from platform_sim.errors import CheckFailed\n"
            "import platform_sim.commands.linearize as command\n"
            "def run(args):\n"
            "    print('| a row of the table |\\n' * 100000)\n"
            "    raise CheckFailed('2 of 11 agreements are out of tolerance')\n"
            "command.run = run\n"
            "sys.exit(cli.main(['linearize', '--theta-deg', '0']))")
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, text=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()
    _, err = proc.communicate(timeout=300)
    assert (proc.returncode, err) == (1, "check failed: 2 of 11 agreements are out of tolerance\n")


@pytest.mark.parametrize("exc,code,line", [
    (ZeroDivisionError("float division by zero"), 1,
     "internal error: ZeroDivisionError: float division by zero (please report this bug, with the command; "
     "PLATFORM_SIM_TRACEBACK=1 shows the traceback)"),
    (KeyError("theta"), 1, "internal error: KeyError: 'theta' (please report"),
    (MemoryError(), 2, "error: out of memory: the input is too large for this machine"),
    (BrokenPipeError(32, "Broken pipe"), 2, "error: [Errno 32] Broken pipe"),  # not stdout's pipe
    (OSError(28, "No space left on device"), 2, "error: [Errno 28] No space left on device"),
    (InputError("two\nlines"), 2, "error: two"),
])
def test_how_an_exception_ends_the_command(cli, monkeypatch, tmp_path, exc, code, line):
    def fail(args):
        raise exc

    monkeypatch.setattr("platform_sim.commands.linearize.run", fail)
    got, out, err = cli("linearize", "--theta-deg", "0")
    assert got == code and out == ""
    assert _one_error_line(err).startswith(line)


def test_a_bug_shows_its_traceback_on_request(cli, monkeypatch):
    monkeypatch.setenv("PLATFORM_SIM_TRACEBACK", "1")
    monkeypatch.setattr("platform_sim.commands.linearize.run", lambda args: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        cli("linearize", "--theta-deg", "0")


# ---------------------------------------------------------------------------------------
# devices, FIFOs and places where no file can be made


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "fifo"
    os.mkfifo(path)
    return path


def _still_devices(fifo: Path) -> None:
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


@pytest.mark.parametrize("argv,out,kind", [
    (["simulate", "--theta0-deg", "0", "--t-end", "0.02"], "FIFO", "a FIFO, not a regular file; it is never replaced"),
    (["simulate", "--theta0-deg", "0", "--t-end", "0.02"], "/dev/null",
     "a character device, not a regular file; it is never replaced"),
    (["render", "--theta-deg", "0"], "FIFO", "a FIFO, not a regular file; it is never replaced"),
    (["render", "--experiment", "fall"], "/dev/null", "a character device, not a regular file; it is never replaced"),
    (["validate"], "FIFO", "a FIFO, not a folder"),
    (["validate"], "/dev/null", "a character device, not a folder"),
])
def test_a_device_or_fifo_as_out_is_refused(cli, tmp_path, fifo, argv, out, kind):
    out = fifo if out == "FIFO" else out
    before = _listing(tmp_path)
    code, _, err = cli(*argv, "--out", out)
    assert code == 2 and _one_error_line(err) == f"error: --out {str(out)!r} is {kind}"
    assert _listing(tmp_path) == before
    _still_devices(fifo)


def test_writers_never_replace_a_device(tmp_path, fifo):
    for writer in (outputs.atomic_file, outputs.atomic_path):
        with pytest.raises(InputError, match="is a FIFO, not a regular file"):
            with writer(fifo):
                pass
    with pytest.raises(InputError, match="is a character device"):
        with outputs.atomic_file("/dev/null"):
            pass
    # A staged output whose name is a FIFO in the target folder: nothing moves.
    folder = tmp_path / "out"
    folder.mkdir()
    os.mkfifo(folder / "b.txt")
    with pytest.raises(InputError, match="b.txt' is a FIFO"):
        with outputs.staged_dir(folder) as stage:
            (stage / "a.txt").write_text("a")
            (stage / "b.txt").write_text("b")
    assert _listing(tmp_path) == ["fifo", "out", "out/b.txt"]
    _still_devices(fifo)


def test_out_dev_stdout_redirected_to_a_file_is_refused(tmp_path):
    """Finding 8: ``simulate --out /dev/stdout > f.csv`` as root replaced the /dev/stdout
    link by a regular file. /dev/stdout then resolves to f.csv, a regular file; the path
    as written is in /dev: refused, the link and f.csv as they were."""
    assert os.path.islink("/dev/stdout")
    with open(tmp_path / "f.csv", "w") as f:
        proc = _popen("simulate", "--model", "analytic", "--theta0-deg", "-13", "--out", "/dev/stdout", stdout=f)
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2
    assert _one_error_line(err) == "error: --out '/dev/stdout': is under /dev, not a place for results"
    assert os.path.islink("/dev/stdout") and (tmp_path / "f.csv").read_text() == ""


def test_a_symbolic_link_is_never_replaced(cli, tmp_path):
    """An output that is a link would replace the link, not write where it points: it is
    refused, as a name of a staged folder's output that is a link (nothing moves)."""
    target = tmp_path / "elsewhere.csv"
    target.write_text("theirs")
    (tmp_path / "link.csv").symlink_to(target)
    code, _, err = cli("simulate", "--model", "analytic", "--theta0-deg", "-13", "--out", tmp_path / "link.csv")
    assert code == 2 and _one_error_line(err) == (
        f"error: --out {str(tmp_path / 'link.csv')!r} is a symbolic link (to {str(target)!r}); it is never "
        "replaced: give the file it points to")
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "b.txt").symlink_to(target)
    with pytest.raises(InputError, match="b.txt' is a symbolic link"):
        with outputs.staged_dir(folder) as stage:
            (stage / "a.txt").write_text("a")
            (stage / "b.txt").write_text("b")
    assert _listing(tmp_path) == ["elsewhere.csv", "link.csv", "out", "out/b.txt"]
    assert (folder / "b.txt").is_symlink() and target.read_text() == "theirs"


# ---------------------------------------------------------------------------------------
# MUJOCO_GL


def test_mujoco_gl_that_mujoco_cannot_load_is_one_line_and_version_needs_none(tmp_path):
    """Findings 12 and 13: ``MUJOCO_GL=bogus`` gave an 18-line traceback for any command,
    ``--version`` included; a GL backend whose library is missing printed Python's
    'Exception ignored' traceback at exit."""
    env = {"MUJOCO_GL": "bogus"}
    for argv in (["--version"], ["--help"]):
        proc = _popen(*argv, stdout=subprocess.PIPE, env_extra=env)
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0 and err == "" and out.startswith(("platform-sim ", "usage: platform-sim")), err
    proc = _popen("linearize", "--theta-deg", "0", stdout=subprocess.PIPE, env_extra=env)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and _one_error_line(err).startswith(
        "error: cannot load MuJoCo with MUJOCO_GL='bogus' (RuntimeError: invalid value for environment variable "
        "MUJOCO_GL: bogus): unset MUJOCO_GL or set it to")
    proc = _popen("render", "--theta-deg", "3", "--out", tmp_path / "x.png", stdout=subprocess.PIPE,
                  env_extra={"MUJOCO_GL": "osmesa"})
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("OSMesa is installed here")
    assert proc.returncode == 2 and _one_error_line(err).startswith(
        "error: offscreen rendering is unavailable with MUJOCO_GL=osmesa (")


# ---------------------------------------------------------------------------------------
# --out is checked before any work


def _never(*args, **kwargs):
    raise AssertionError("the computation ran before --out was checked")


@pytest.mark.parametrize("argv,patch", [
    (["validate"], "platform_sim.validation.run"),
    (["simulate", "--theta0-deg", "0"], "platform_sim.commands.simulate.make_measurement"),
    (["render", "--theta-deg", "0"], "platform_sim.render.render_configuration"),
    (["render", "--experiment", "fall"], "platform_sim.commands.render._run_of"),
])
@pytest.mark.parametrize("where,message", [
    ("afile/out", "'{tmp}/afile' is not a folder"),
    ("afile/deeper/out", "'{tmp}/afile' is not a folder"),
    ("", "empty path"),
    ("/proc/out", "is under /proc, not a place for results"),
])
def test_out_is_checked_before_any_work(cli, tmp_path, monkeypatch, argv, patch, where, message):
    monkeypatch.setattr(patch, _never)
    (tmp_path / "afile").write_text("x")
    out = str(tmp_path / where) if where and not where.startswith("/") else where
    if out and argv[0] == "render":
        out += ".gif" if "--experiment" in argv else ".png"
    code, _, err = cli(*argv, "--out", out)
    assert code == 2 and message.format(tmp=tmp_path) in _one_error_line(err)
    assert _listing(tmp_path) == ["afile"]


def test_validate_out_must_not_be_a_file(cli, tmp_path):
    (tmp_path / "v").write_text("x")
    code, _, err = cli("validate", "--out", tmp_path / "v")
    assert code == 2 and _one_error_line(err) == f"error: --out {str(tmp_path / 'v')!r} is a file, not a folder"


# ---------------------------------------------------------------------------------------
# parsing


def _reads_numbers(action, text: str = "-10") -> bool:
    try:
        return action.type is not None and action.type(text) == -10
    except (TypeError, ValueError, argparse.ArgumentTypeError):
        return False


def _numeric_options():
    """(command, option, the arguments the command requires) for every numeric option."""
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        required = [a for a in p._actions if a.required]
        required += [g._group_actions[0] for g in p._mutually_exclusive_groups if g.required]
        # A value each required option accepts: its first choice, else a number.
        base = [s for a in required for s in (*a.option_strings[:1], str(a.choices[0]) if a.choices else "0")]
        for action in p._actions:
            if action.option_strings and _reads_numbers(action):
                yield name, action.option_strings[-1], base


NUMERIC = list(_numeric_options())


def test_every_command_has_numeric_options():
    assert {c for c, _, _ in NUMERIC} >= {"simulate", "render", "diagnose", "linearize"}


@pytest.mark.parametrize("command,option,base", NUMERIC, ids=[f"{c} {o}" for c, o, _ in NUMERIC])
@pytest.mark.parametrize("text", ["-1e1", "-.1e2", "-10", "-10.0", "-1E+1"])
def test_negative_numbers_are_values(command, option, base, text):
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    action = next(a for a in sub.choices[command]._actions if option in a.option_strings)
    if not _reads_numbers(action, text):
        text = "-10"  # an int option reads only integer notation
    args = parser.parse_args([command, *base, option, text])
    assert getattr(args, action.dest) == -10


@pytest.mark.parametrize("argv,field,value", [
    (["simulate", "--force", "-1e9", "--theta0-deg", "-1e1", "--out", "x.csv"], "force", -1e9),
    (["simulate", "--force", "-1e9", "--theta0-deg", "-1e1", "--out", "x.csv"], "theta0_deg", -10.0),
    (["linearize", "--theta-deg", "-.5"], "theta_deg", -0.5),
    (["render", "--theta-deg", "-2e0", "--out", "x.png"], "theta_deg", -2.0),
])
def test_the_issue_s_negative_numbers(argv, field, value):
    assert getattr(cli.build_parser().parse_args(argv), field) == value


def test_negative_infinity_reaches_the_finite_check(cli, tmp_path):
    code, _, err = cli("simulate", "--theta0-deg", "0", "--force", "-inf", "--out", tmp_path / "x.csv")
    assert code == 2 and _one_error_line(err) == "error: --force must be a finite number [N], got -inf"


def test_a_negative_number_after_a_flag_is_still_an_error(cli, tmp_path):
    code, _, err = cli("simulate", "--theta0-deg", "0", "--no-gravity", "-1e9", "--out", tmp_path / "x.csv")
    assert code == 2 and "--no-gravity: ignored explicit argument '-1e9'" in _one_error_line(err)


def test_version(cli):
    code, out, err = cli("--version")
    assert (code, out, err) == (0, f"platform-sim {platform_sim.__version__}\n", "")
    try:
        installed = importlib.metadata.version("platform-sim")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("platform-sim is not installed: no package metadata to compare")
    assert installed == platform_sim.__version__  # the metadata reads __init__ (pyproject: dynamic)


def test_unknown_experiment_lists_the_standard_ones(cli, tmp_path, capsys):
    names = [e.name for e in experiments.standard_experiments()]
    code, _, err = cli("render", "--experiment", "push", "--out", tmp_path / "x.gif")
    assert code == 2 and _one_error_line(err) == (
        f"error: unknown experiment 'push' (one of {', '.join(names)}; or a measurement .csv file)")
    code, out, _ = cli("render", "--help")
    assert code == 0 and all(name in " ".join(out.split()) for name in names)


# ---------------------------------------------------------------------------------------
# hostile input: one line, exit 2, nothing written


HOSTILE = [
    (["linearize", "--theta-deg", "0", "--param", "e=1e300"],
     "error: --param e=1e+300: the linearization overflows (OverflowError); give values of the size of Table 1"),
    (["linearize", "--theta-deg", "0", "--param", "g=1e308"], "the linearization overflows (FloatingPointError)"),
    (["linearize", "--theta-deg", "0", "--param", "m_sh=-1"], "error: parameter m_sh must be >= 0, got -1.0"),
    (["linearize", "--theta-deg", "0", "--param", "nope=1"], "error: unknown parameter(s): nope"),
    (["linearize", "--theta-deg", "inf"], "expected a finite number of degrees, got 'inf'"),
    (["linearize", "--theta-deg", ""], "expected a number of degrees, got ''"),
    (["simulate", "--theta0-deg", "0", "--force", "-1e9", "--out", "x.csv"],
     "error: MuJoCo warned: Nan, Inf or huge value in QACC"),
    (["simulate", "--theta0-deg", "0", "--force", "1e11", "--out", "x.csv"],
     "error: MuJoCo warned: Nan, Inf or huge value in CTRL"),
    (["simulate", "--model", "analytic", "--theta0-deg", "0", "--force", "1e12", "--out", "x.csv"],
     "error: the analytic model cannot integrate this run (OverflowError"),
    (["simulate", "--theta0-deg", "nan", "--out", "x.csv"], "error: --theta0-deg must be a finite angle, got nan"),
    (["simulate", "--theta0-deg", "0", "--t-end", "1e300", "--out", "x.csv"],
     "error: --t-end must be > 0 and <= 60 s, got 1e+300"),
    (["simulate", "--theta0-deg", "0", "--t-end", "inf", "--out", "x.csv"], "error: --t-end must be > 0 and <= 60 s"),
    (["simulate", "--theta0-deg", "0", "--rate", "nan", "--out", "x.csv"], "error: sample rate must be > 0"),
    (["simulate", "--theta0-deg", "0", "--noise-deg", "inf", "--out", "x.csv"], "error: sensor noise must be"),
    (["simulate", "--theta0-deg", "", "--out", "x.csv"], "invalid float value: ''"),
    (["simulate", "--theta0-deg", "0", "--effect", "", "--out", "x.csv"], "error: bad effect '': empty effect spec"),
    (["simulate", "--theta0-deg", "0", "--out", ""], "error: --out: empty path"),
    (["render", "--theta-deg", "nan", "--out", "x.png"], "error: --theta-deg must be a finite angle"),
    (["render", "--experiment", "fall", "--slowdown", "1e300", "--out", "x.gif"],
     "error: the animation would have 6.562e+300 frames (> 2000): lower --fps or --slowdown"),
    (["render", "--experiment", "fall", "--fps", "inf", "--out", "x.gif"], "error: --fps must be in (0, 100]"),
    (["render", "--experiment", "", "--out", "x.gif"], "error: unknown experiment '' (one of fall, "),
    (["render", "--experiment", "FIFO", "--out", "x.gif"], "error: --experiment '{tmp}/fifo': not a regular file"),
    (["render", "--theta-deg", "0", "--out", ""], "error: --out: empty path"),
    (["validate", "--out", ""], "error: --out: empty path"),
]


@pytest.mark.parametrize("argv,message", HOSTILE, ids=[" ".join(a)[:60] for a, _ in HOSTILE])
def test_hostile_input(cli, tmp_path, fifo, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    argv = [str(fifo) if a == "FIFO" else a for a in argv]
    code, _, err = cli(*argv)
    assert code == 2 and message.format(tmp=tmp_path) in _one_error_line(err)
    assert _listing(tmp_path) == ["fifo"]
