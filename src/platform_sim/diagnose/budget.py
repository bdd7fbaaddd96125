"""The time budget of a diagnosis: one clock that every step checks between its fits.

A :class:`Budget` holds a deadline on ``time.perf_counter()``. The selection asks
:meth:`Budget.expired` before each fit and stops where it is when it has run out; later
steps (the verdict's consistency refits, discovery) are given :attr:`Budget.deadline`.
A fit that has started runs to its end, so the work may pass the deadline by one fit.
Whatever is cut short is recorded once (:meth:`Budget.cut`) for the verdict.
"""

from __future__ import annotations

import math
import time

from ..errors import InputError

DEFAULT_TIME_BUDGET = 50.0
"""[s] Default budget of the diagnosis (``diagnose --time-budget``): the 60 s end-to-end
goal less what comes after the deadline (the fit in flight, the report and figures, the
start of Python, together about 10 s). The demo data set (validation/data) needs about
20 s of it on a quiet 2-core development machine, so the budget binds there only when
that machine is several times oversubscribed (validation/benchmarks/bench_diagnose.py
prints the demo's time and how often the budget ran out)."""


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
    """A deadline [s on ``time.perf_counter()``] and what its running out cut short.

    Args:
        seconds: the budget from now [s] (None: unbounded).
    """

    def __init__(self, seconds: float | None = None):
        self.seconds = None if seconds is None else check_time_budget(seconds)
        self.deadline = math.inf if seconds is None else time.perf_counter() + self.seconds
        self.ran_out: str | None = None

    def left(self) -> float:
        """Seconds left (inf when unbounded; ≤ 0 once expired)."""
        return self.deadline - time.perf_counter()

    def expired(self) -> bool:
        return self.left() <= 0.0

    def cut(self, what: str) -> None:
        """Records what the budget cut short (only the first cut is kept: it is where the
        work stopped)."""
        if self.ran_out is None:
            self.ran_out = what
