"""Exceptions the command line turns into exit codes (docs/conventions.md §8).

Library code that rejects what it was given raises :class:`InputError` or a subclass
(``kinematics.LoopClosureError``, ``simulation.SimulationError``,
``render.RenderUnavailable``); any other exception reaching ``cli.main`` is a bug.
"""

import signal


class PlatformSimError(Exception):
    """Base of the errors the CLI reports in one line (never a traceback)."""


class InputError(PlatformSimError, ValueError):
    """Bad usage or bad input: the CLI prints the message on one line and exits 2."""


class CheckFailed(PlatformSimError, RuntimeError):
    """A check the command makes failed: exit 1."""


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived (see ``outputs.on_signal``): the CLI exits 2.

    A BaseException, like KeyboardInterrupt, so that no ``except Exception`` swallows it
    and every ``finally`` on the way out (the cleanup of staged outputs) runs.
    """

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)
