"""θ(t) of one run, whichever model or instrument produced it."""

from __future__ import annotations

from types import MappingProxyType
from typing import Callable, Mapping, NamedTuple

import numpy as np


class Trace(NamedTuple):
    """The platform angle of one run, sample by sample.

    Attributes:
        t: times [s], shape (n,).
        theta: platform angle θ [rad], shape (n,).
        dtheta: θ̇ [rad/s], shape (n,), or None where it is not known (a measurement).
        extra: further series of the same length, keyed by name (for MuJoCo: ``alpha``
            [rad], ``S`` [m], ``loop_gap`` [m], ``energy`` [J], ``force`` [N]).
        sol: dense output of the state, ``sol(t) -> array (k, m)`` for times of shape
            (m,) (analytic runs; the rows are θ, θ̇[, actuator state]), or None.
    """

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray | None = None
    extra: Mapping[str, np.ndarray] = MappingProxyType({})
    sol: Callable | None = None

    def deviation(self, other: "Trace") -> np.ndarray:
        """θ_self − θ_other over their common samples [rad]; the grids must agree."""
        n = min(len(self.t), len(other.t))
        if n and not np.allclose(self.t[:n], other.t[:n], rtol=0, atol=1e-12):
            raise ValueError("traces are not on the same time grid")
        return self.theta[:n] - other.theta[:n]
