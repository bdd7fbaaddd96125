"""One module per ``platform-sim`` subcommand: ``add_arguments(parser)`` and ``run(args)``."""

from __future__ import annotations

import sys
from typing import Callable

from .. import outputs


def progress(command: str, quiet: bool = False) -> Callable[[str], None]:
    """The progress lines of a command: ``COMMAND: LINE`` on stderr, none with ``--quiet``.

    Each call is also a safe point for a signal (:func:`platform_sim.outputs.checkpoint`),
    printed or not.
    """

    def say(line: str) -> None:
        outputs.checkpoint()
        if not quiet:
            print(f"{command}: {line}", file=sys.stderr, flush=True)

    return say
