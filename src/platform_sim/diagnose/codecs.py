"""Parameter codecs: one effect's values in the optimizer's scaled coordinates and back.

Each kind declares its codec (``EffectKind.codec``, a :class:`Codec`: value / scale unless
the kind's fit needs other coordinates, as a payload's (m, m·x, m·y)); this builds it for a
candidate with the candidate's fit bounds.
"""

from __future__ import annotations

from typing import Sequence

from ..effects.declare import Codec
from .candidates import Candidate, candidate_bounds
from .runs import Series

__all__ = ["Codec", "codec"]


def codec(c: Candidate, series: Sequence[Series], dt: float) -> Codec:
    """The codec of candidate c, its values clipped into :func:`candidate_bounds` (series:
    the measured runs; dt: the fit's timestep [s])."""
    return c.kind.codec(c.params, candidate_bounds(c, series, dt), str(c))
