"""The time budget of a diagnosis: the one clock of ``diagnose``, read only when the user
asked for a limit.

There is no default limit: without ``--time-budget`` (``time_budget=None``) the work is
bounded by its own counts (rounds, fits, optimizer iterations), never by the clock, so
that the same inputs give the same diagnosis on any machine at any load. A
:class:`Budget` is the only object of the package that reads the clock, and an
unbounded one never reads it. The selection asks :meth:`Budget.expired` before each
fit and stops where it is when it has run out; the baseline fit, which every later
stage waits for, and the refits of the final model without each effect found ask it
after each optimizer iteration and stop there; the later steps
(the ambiguity designs, the verdict's consistency refits, discovery) ask it between
their own pieces of work. A candidate's fit that has started runs to its end, so the
work may pass the deadline by one fit.
Everything cut short is recorded (:meth:`Budget.cut`) for the verdict, in order.
"""

from __future__ import annotations

import math
import time
from typing import Callable

from ..errors import InputError


def check_time_budget(value) -> float:
    """A time budget [s] as given by a user: a finite number > 0.

    Raises:
        InputError: one line naming the value (≤ 0, NaN, inf, or not a number).
    """
    try:
        s = float(value)
    except (TypeError, ValueError):
        raise InputError(f"--time-budget must be a number of seconds > 0, got {value!r}") from None
    if not (math.isfinite(s) and s > 0):
        raise InputError(f"--time-budget must be a finite number of seconds > 0, got {value!r}")
    return s


class Budget:
    """A deadline [s on the clock] and what its running out cut short.

    Args:
        seconds: the budget from now [s] (None: unbounded, and the clock is never read).
        clock: the clock [s] (default ``time.perf_counter``, looked up when read so
            that a test can replace it).
    """

    def __init__(self, seconds: float | None = None, clock: Callable[[], float] | None = None):
        self.seconds = None if seconds is None else check_time_budget(seconds)
        self._clock = clock
        self.deadline = math.inf if seconds is None else self.now() + self.seconds
        self.cuts: list[str] = []
        """What the budget cut short, in order (the first is where the selection stopped)."""

    def now(self) -> float:
        return (self._clock or time.perf_counter)()

    @property
    def ran_out(self) -> str | None:
        """The first thing the budget cut short (None: nothing)."""
        return self.cuts[0] if self.cuts else None

    def left(self) -> float:
        """Seconds left (inf when unbounded; ≤ 0 once expired)."""
        if self.deadline == math.inf:
            return math.inf
        return self.deadline - self.now()

    def expired(self) -> bool:
        return self.left() <= 0.0

    def cut(self, what: str) -> None:
        """Records what the budget cut short (each thing once, in order)."""
        if what not in self.cuts:
            self.cuts.append(what)

    def spent(self, what: str) -> bool:
        """The budget has run out (then ``what`` is recorded as cut short)."""
        if not self.expired():
            return False
        self.cut(what)
        return True
