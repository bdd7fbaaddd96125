"""The ``platform-sim`` command line (CONVENTIONS §8). Thin: parse, call, print.

Each subcommand lives in its own module, which provides ``add_arguments(parser)`` and
``run(args) -> int``. Exit codes: 0 success, 1 a check failed, 2 bad usage or input.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from .errors import CheckFailed, InputError

COMMANDS = {
    "validate": ("platform_sim.commands.validate", "cross-validate MuJoCo against the analytic model"),
    "simulate": ("platform_sim.commands.simulate", "run one experiment and write a measurement CSV"),
    "diagnose": ("platform_sim.commands.diagnose", "find and fit the effects that explain measured data"),
    "linearize": ("platform_sim.commands.linearize", "state-space model about an equilibrium"),
    "render": ("platform_sim.commands.render", "render the mechanism to PNG or an animation"),
    "stabilize": ("platform_sim.commands.stabilize", "the platform on a moving base, closed loop, scored as a camera sees it"),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, no usage block
        raise InputError(f"{self.prog}: {message}")


def _command_module(name: str):
    return importlib.import_module(COMMANDS[name][0])


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="platform-sim", description="Simulate, validate and diagnose the linear-motor stabilized platform.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, (module, help_text) in COMMANDS.items():
        _command_module(name).add_arguments(sub.add_parser(name, help=help_text, description=help_text))
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (and exits with it when run as a script)."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    try:
        try:
            parser = build_parser()
        except (ImportError, AttributeError) as exc:
            # `import mujoco` fails like this when MUJOCO_GL names a missing GL backend.
            raise InputError(
                f"cannot load MuJoCo (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}): {exc}"
            ) from None
        args = parser.parse_args(argv)
        code = _command_module(args.command).run(args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    except CheckFailed as exc:
        print(f"check failed: {exc}", file=sys.stderr)
        code = 1
    except (ValueError, RuntimeError, OSError) as exc:
        # Library errors raised by bad input (a loop that cannot close, a diverged
        # run, an unreadable file) end the same way: one line, exit 2.
        print(f"error: {exc}".splitlines()[0], file=sys.stderr)
        code = 2
    if argv is None:
        sys.exit(code)
    return code
