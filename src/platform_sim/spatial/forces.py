"""The motor forces of a spatial run, in every form the runners accept.

A force argument is one of: one number for every leg; three numbers; three per-leg items,
each a number or a profile (a function of the times t [s], shape (n,), returning shape
(n,), as :mod:`platform_sim.force_profiles` makes them); a function of t returning shape
(n, 3). :func:`controls` turns any of them into the forces at given times.
"""

from __future__ import annotations

from typing import Callable, Sequence, Union

import numpy as np

N_LEGS = 3

LegForce = Union[float, Callable[[np.ndarray], np.ndarray]]
Forces = Union[float, Sequence[LegForce], np.ndarray, Callable[[np.ndarray], np.ndarray]]


def controls(force: Forces, t) -> np.ndarray:
    """The three motor forces at the times t [s], shape (n,) → (n, 3) [N] (a scalar t
    gives shape (3,))."""
    t_arr = np.atleast_1d(np.asarray(t, dtype=float))
    if callable(force):
        u = np.asarray(force(t_arr), dtype=float)
    elif isinstance(force, (list, tuple)) and any(callable(f) for f in force):
        if len(force) != N_LEGS:
            raise ValueError(f"need one force per leg ({N_LEGS}), got {len(force)}")
        u = np.stack([np.broadcast_to(np.asarray(f(t_arr) if callable(f) else f, dtype=float), t_arr.shape)
                      for f in force], -1)
    else:
        u = np.asarray(force, dtype=float)
    out = np.broadcast_to(u, t_arr.shape + (N_LEGS,)).astype(float)
    return out[0] if np.ndim(t) == 0 else out


def is_constant(force: Forces) -> bool:
    """True when the forces do not change with time."""
    return not callable(force) and not (isinstance(force, (list, tuple)) and any(callable(f) for f in force))
