"""The timesteps of the fits: a ladder from a coarse fit step down to the MJCF's own.

Fits run on a coarser timestep (``FIT_DT_MAX``, 1 ms with RK4), the coarsest of a ladder
whose error keeps BIC within ``DT_BIC_BUDGET``; the screening checks it per candidate
and the selection again on the whole runs for the fits that decide a round.
"""

from __future__ import annotations

import math
from typing import Iterable, NamedTuple, Sequence

import numpy as np

from .candidates import Candidate
from .runs import Series

FIT_DT_MAX = 1e-3
"""Largest timestep of the fits [s] (the sample interval divided by an integer)."""
DT_BIC_BUDGET = 1.0
"""A timestep is accepted for a model when n ε² ≤ this, ε the RMS difference of its θ from
the fine step's in units of σ̂, n the samples: the timestep's own error then moves the
residual sum, and so BIC, by about one unit, a tenth of the margin."""
REL = 1e-9
"""Relative tolerance of timestep comparisons."""


def fit_timestep(series: Sequence[Series], dt_max: float, fine_dt: float) -> float:
    """The median sample interval divided by the smallest integer that brings it ≤ dt_max
    [s] (and not below fine_dt)."""
    step = float(np.median(np.concatenate([np.diff(s.t) for s in series])))
    if step <= fine_dt:
        return fine_dt
    m = max(1, int(math.ceil(step / dt_max - REL)))
    return max(step / m, fine_dt)


def ladder(fit_dt: float, fine_dt: float) -> list[float]:
    """Timesteps to try [s], coarse to fine: the fit timestep, it over 2 and 5 (when they
    stay above the fine step), and the fine step."""
    out = [fit_dt]
    for m in (2, 5):
        if fit_dt / m > fine_dt * (1 + REL):
            out.append(fit_dt / m)
    if fine_dt < fit_dt * (1 - REL):
        out.append(fine_dt)
    return out


def tolerance(n: int) -> float:
    """Largest acceptable timestep error ε [σ̂] for n samples: sqrt(``DT_BIC_BUDGET`` / n)."""
    return math.sqrt(DT_BIC_BUDGET / n)


class Choice(NamedTuple):
    """A timestep chosen for a candidate in the screening, and its error there."""

    dt: float
    """[s]"""
    error: float
    """RMS θ difference from the fine step [σ̂]."""


class Timesteps:
    """The ladder of one diagnosis and what each candidate has been found to need.

    Args:
        series: the measured runs.
        fit_dt_max: largest fit timestep [s].
        fine_dt: the full-accuracy timestep [s].
    """

    def __init__(self, series: Sequence[Series], fit_dt_max: float, fine_dt: float):
        self.fine = fine_dt
        self.fit = fit_timestep(series, fit_dt_max, fine_dt)
        self.ladder = ladder(self.fit, fine_dt)
        self._need: dict[Candidate, float] = {}
        self.screened: dict[tuple[Candidate, float], Choice] = {}

    def is_fine(self, dt: float) -> bool:
        return dt <= self.fine * (1 + REL)

    def need(self, c: Candidate, default: float | None = None) -> float:
        """The largest timestep candidate c is known to allow [s]."""
        return self._need.get(c, self.fit if default is None else default)

    def require(self, c: Candidate, dt: float) -> None:
        """Candidate c needs a timestep ≤ dt [s] from now on."""
        self._need[c] = min(self._need.get(c, self.fit), dt)

    def for_cands(self, cands: Iterable[Candidate]) -> float:
        """The timestep a set of effects needs (the fit timestep unless one needs a finer)."""
        return min([self.fit, *(self.need(c) for c in cands)])

    def finer(self, dt: float) -> float:
        """The next step of the ladder below dt."""
        return next(d for d in self.ladder if d < dt * (1 - REL))
