"""The ``platform-sim`` command line (docs/conventions.md §8). Thin: parse, call, print.

Each subcommand lives in its own module, which provides ``add_arguments(parser)`` and
``run(args) -> int``.

How each way a command ends reaches the user (:func:`main`):

- success: exit 0. A closed stdout or stderr (``platform-sim render ... | head``) is
  not an error: the command goes on, its output is dropped, its exit code stands.
- bad usage or bad input, that is any :class:`~platform_sim.errors.InputError` (the
  library raises it, or a subclass, for whatever it rejects) or an ``OSError`` (a file
  that cannot be read or written, a full disk), or a MemoryError: one line
  ``error: ...`` on stderr, exit 2.
- a check that failed (:class:`~platform_sim.errors.CheckFailed`): one line
  ``check failed: ...``, exit 1.
- SIGINT (Ctrl-C) or SIGTERM, at any moment (see :mod:`platform_sim.outputs`): the command
  unwinds, removing its staged outputs, and ends with one line ``error: interrupted by
  SIGTERM``, exit 2. A signal during the imports is raised when they are done; one whose
  exception a library swallowed still ends the command at the next safe point, before
  any output is committed.
- ``MUJOCO_GL`` naming something MuJoCo cannot load: one line, exit 2, for every command
  (``--version`` and ``--help`` load nothing and still work).
- any other exception is a bug in platform-sim, not bad input: one line
  ``internal error: TYPE: message (please report ...)``, exit 1, and no traceback
  unless ``PLATFORM_SIM_TRACEBACK=1`` is set, which re-raises it.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import signal
import sys
import threading

from . import __version__, outputs
from .errors import CheckFailed, InputError, Interrupted

COMMANDS = {
    "validate": ("platform_sim.commands.validate", "cross-validate MuJoCo against the analytic model"),
    "simulate": ("platform_sim.commands.simulate", "run one experiment and write a measurement CSV"),
    "diagnose": ("platform_sim.commands.diagnose", "find and fit the effects that explain measured data"),
    "linearize": ("platform_sim.commands.linearize", "state-space model about an equilibrium"),
    "render": ("platform_sim.commands.render", "render the mechanism to PNG or an animation"),
    "stabilize": ("platform_sim.commands.stabilize", "the platform on a moving base, closed loop, scored as a camera sees it"),
    "effects": ("platform_sim.commands.effects", "list the effect vocabulary: parameters, units, bounds"),
}

_NEGATIVE_NUMBER = re.compile(r"-(\d[\d_]*\.?[\d_]*|\.\d[\d_]*)([eE][-+]?\d+)?|-(inf|infinity|nan)", re.IGNORECASE)
"""What ``float()`` reads as a negative number (and -inf, -nan, for a clear message later)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, no usage block
        raise InputError(f"{self.prog}: {message}")

    def parse_known_args(self, args=None, namespace=None):
        # argparse reads "-1e9" or "-inf" after an option as another option (it knows
        # only -1 and -.5 as numbers): spell such a value as "--force=-1e9", which it
        # always reads as the option's value.
        args = list(sys.argv[1:] if args is None else args)
        joined: list[str] = []
        for arg in args:
            prev = joined[-1] if joined else ""
            if (_NEGATIVE_NUMBER.fullmatch(arg) and prev.startswith("--") and "=" not in prev
                    and "--" not in joined):
                joined[-1] = f"{prev}={arg}"
            else:
                joined.append(arg)
        return super().parse_known_args(joined, namespace)


def _command_module(name: str):
    return importlib.import_module(COMMANDS[name][0])


def build_parser(commands=None) -> argparse.ArgumentParser:
    """The parser of ``platform-sim``.

    Args:
        commands: the subcommands whose options are added (None: all of them). The
            others are listed (for ``--help`` and the choice of a command) without
            importing their modules.
    """
    parser = _Parser(prog="platform-sim", description="Simulate, validate and diagnose the linear-motor stabilized platform.",
                     epilog="Reference (geometry, units, CSV format, effects, exit codes): docs/conventions.md and docs/effects.md in the repository; 'platform-sim effects' lists the effect vocabulary.")
    parser.add_argument("--version", action="version", version=f"platform-sim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, (module, help_text) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
        if commands is None or name in commands:
            _command_module(name).add_arguments(sp)
    return parser


def _command_of(argv: list[str]) -> str | None:
    """The subcommand ``argv`` runs, or None where the top level answers first (``--help``,
    ``--version``, or an error): then no command's module is loaded."""
    for arg in argv:
        if arg.startswith("-"):
            return None  # the top level has only --help and --version
        return arg if arg in COMMANDS else None
    return None


def _load_mujoco() -> None:
    """Imports MuJoCo, which fails at import when ``MUJOCO_GL`` names no backend it knows:
    that is the user's setting, so one line (exit 2), not an internal error."""
    try:
        import mujoco  # noqa: F401
    except Exception as exc:
        gl = os.environ.get("MUJOCO_GL")
        setting = f" with MUJOCO_GL={gl!r}" if gl is not None else ""
        hint = ": unset MUJOCO_GL or set it to egl, osmesa or glfw" if gl is not None else ""
        raise InputError(f"cannot load MuJoCo{setting} ({type(exc).__name__}: {_one_line(str(exc))}){hint}") from None


def _run(argv: list[str] | None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    name = _command_of(argv)
    # The imports take seconds and run code of other libraries, which may swallow an
    # exception raised inside them (see outputs): a signal during them is held and raised
    # when they are done.
    with outputs.holding_signals():
        if name is not None:
            _load_mujoco()
        parser = build_parser(() if name is None else (name,))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help and --version print, then exit
        code = exc.code if isinstance(exc.code, int) else 0
    else:
        code = _command_module(args.command).run(args)
    outputs.checkpoint()  # a signal whose exception was swallowed is not a success
    return code


class _ReaderMayLeave:
    """Wraps sys.stdout or sys.stderr: once its reader has gone (EPIPE), output is dropped.

    ``platform-sim render ... | head`` is not an error: the command goes on and exits
    with its own code. The stream's descriptor is pointed at /dev/null, so that what is
    still buffered does not fail again at exit (as the Python docs advise:
    https://docs.python.org/3/library/signal.html#note-on-sigpipe).
    """

    def __init__(self, stream):
        self._stream = stream

    def _left(self) -> None:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, self._stream.fileno())
        os.close(devnull)

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._left()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._left()

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _guarded(stream):
    """``stream`` wrapped in _ReaderMayLeave if it is a real file (not a test's capture)."""
    try:
        stream.fileno()
    except (AttributeError, OSError, ValueError):
        return stream
    return _ReaderMayLeave(stream)


def _one_line(text: str) -> str:
    return text.splitlines()[0] if text.strip() else text


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (and exits with it when run as a script)."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    streams = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = map(_guarded, streams)
    handlers = {}
    if threading.current_thread() is threading.main_thread():
        outputs.reset_signals()
        handlers = {s: signal.signal(s, outputs.on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        code = _run(argv)
    except InputError as exc:
        print(f"error: {_one_line(str(exc))}", file=sys.stderr)
        code = 2
    except CheckFailed as exc:
        print(f"check failed: {_one_line(str(exc))}", file=sys.stderr)
        code = 1
    except (Interrupted, KeyboardInterrupt) as exc:
        name = str(exc) if isinstance(exc, Interrupted) else "SIGINT"
        print(f"error: interrupted by {name}", file=sys.stderr)
        code = 2
    except OSError as exc:  # a BrokenPipeError here is not stdout's: see _ReaderMayLeave
        print(f"error: {_one_line(str(exc))}", file=sys.stderr)
        code = 2
    except MemoryError:
        print("error: out of memory: the input is too large for this machine", file=sys.stderr)
        code = 2
    except Exception as exc:
        if os.environ.get("PLATFORM_SIM_TRACEBACK") == "1":
            raise
        print(f"internal error: {type(exc).__name__}: {_one_line(str(exc))} (please report this bug, "
              "with the command; PLATFORM_SIM_TRACEBACK=1 shows the traceback)", file=sys.stderr)
        code = 1
    finally:
        sys.stdout.flush()  # here, where a closed stdout is dropped, and not at exit
        sys.stdout, sys.stderr = streams
        for s, h in handlers.items():
            if h is not None:  # None: a handler not set from Python, which cannot be put back
                signal.signal(s, h)
        if handlers:
            outputs.reset_signals()  # this command's signal is not the next caller's (in-process use)
    if argv is None:
        sys.exit(code)
    return code
