"""Force profiles for ``simulate``: time-varying motor commands for identification runs.

A profile is parsed from a spec in the effects' syntax (docs/conventions.md §7)::

    step:level=L,at=T[,offset=F0]               F0 before T, F0 + L from T on
    square:amp=A,freq_hz=F[,offset=F0]          F0 + A from t = 0, F0 − A from 1/(2F), ...
    chirp:amp=A,f0_hz=F0,f1_hz=F1[,t1=T][,offset=F0]
                                                F0 + A sin φ(t), a linear sweep F0 → F1
                                                over [0, T] (default T: the run's t_end),
                                                at F1 after T
    prbs:amp=A,period=P[,seed=S][,offset=F0]    F0 ± A, a maximal-length sequence (15-bit
                                                LFSR, x^15 + x^14 + 1, start state S in
                                                1 .. 32767) held for P seconds per bit
    csv:FILE                                    columns t [s] and force [N] (t from 0,
                                                increasing), zero-order hold

**Sampling.** A real rig updates its command once per control sample and holds it; so do
the profiles. Each profile is a frozen dataclass whose ``__call__(t)`` returns the shape
sampled at the start of the control sample holding t, t_k = ⌊t / hold⌋ · hold, so it is
piecewise constant: a square wave or chirp switches at the first control sample at or
after its ideal switch time, never inside one. ``simulate`` sets ``hold`` to the sensor's
sample period, which must be a whole number of MuJoCo steps: MuJoCo (which samples the
command at the start of each step) and the analytic model (which evaluates it at any t)
then see the identical staircase, and the CSV's force column, the profile at the sample
times, holds exactly the command that was applied (zero-order hold, §6).
"""

from __future__ import annotations

import dataclasses
import math
import re
import numpy as np

from .errors import InputError
from .specs import parse_values, read_columns

HOLD_EPS = 1e-7
"""Fraction of a control sample by which a time before its start still counts as in it
[-]: a step time k·dt computed in floats may fall a rounding error short of it."""
LFSR_BITS = 15
LFSR_LENGTH = 2**LFSR_BITS - 1
"""Period of the maximal-length sequence [bits]."""


@dataclasses.dataclass(frozen=True)
class _Profile:
    """A force profile [N] held per control sample; subclasses define the ``shape``."""

    hold: float
    """Control sample [s]: the command is the shape at ⌊t / hold⌋ · hold."""

    def __call__(self, t):
        """The command [N] at times t [s] (scalar or array), held per control sample."""
        t_arr = np.asarray(t, dtype=float)
        tk = np.floor(t_arr / self.hold + HOLD_EPS) * self.hold
        f = np.asarray(self.shape(tk), dtype=float)
        return float(f) if f.ndim == 0 else f

    def shape(self, t: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class Step(_Profile):
    """``offset`` [N] before ``at`` [s], ``offset + level`` [N] from then on."""

    level: float = 0.0
    at: float = 0.0
    offset: float = 0.0

    def shape(self, t):
        return self.offset + self.level * (t + HOLD_EPS * self.hold >= self.at)


@dataclasses.dataclass(frozen=True)
class Square(_Profile):
    """``offset ± amp`` [N] at ``freq_hz`` [Hz], +amp on the first half period."""

    amp: float = 0.0
    freq_hz: float = 1.0
    offset: float = 0.0

    def shape(self, t):
        # The half period index, with the same rounding margin as the hold: a switch at a
        # control sample's start belongs to that sample.
        half = np.floor(2.0 * self.freq_hz * t + HOLD_EPS)
        return self.offset + self.amp * (1.0 - 2.0 * (half % 2))


@dataclasses.dataclass(frozen=True)
class Chirp(_Profile):
    """``offset + amp sin φ(t)`` [N], a linear sweep from ``f0_hz`` to ``f1_hz`` over ``t1`` [s]."""

    amp: float = 0.0
    f0_hz: float = 1.0
    f1_hz: float = 1.0
    t1: float = 1.0
    offset: float = 0.0

    def phase(self, t):
        """φ(t) [rad]: φ' = 2π (f0 + (f1 − f0) t / t1) up to t1, then 2π f1."""
        tc = np.minimum(t, self.t1)
        sweep = self.f0_hz * tc + 0.5 * (self.f1_hz - self.f0_hz) / self.t1 * tc**2
        return 2.0 * np.pi * (sweep + self.f1_hz * (t - tc))

    def shape(self, t):
        return self.offset + self.amp * np.sin(self.phase(t))


def lfsr_bits(seed: int) -> np.ndarray:
    """One period of the maximal-length sequence of x^15 + x^14 + 1 from state ``seed``.

    Returns:
        bits in {0, 1}, shape (LFSR_LENGTH,): b[n] = b[n − 14] xor b[n − 15].
    """
    state, out = seed, np.empty(LFSR_LENGTH, dtype=np.int8)
    for n in range(LFSR_LENGTH):
        out[n] = state & 1
        fb = (state ^ (state >> 1)) & 1
        state = (state >> 1) | (fb << (LFSR_BITS - 1))
    return out


@dataclasses.dataclass(frozen=True)
class Prbs(_Profile):
    """``offset ± amp`` [N], the bits of :func:`lfsr_bits` from ``seed``, one per ``period`` [s]."""

    amp: float = 0.0
    period: float = 0.01
    seed: int = 1
    offset: float = 0.0
    bits: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "bits", lfsr_bits(int(self.seed)))

    def shape(self, t):
        n = np.floor(t / self.period + HOLD_EPS).astype(np.int64) % LFSR_LENGTH
        return self.offset + self.amp * (2.0 * self.bits[n] - 1.0)


@dataclasses.dataclass(frozen=True)
class Table(_Profile):
    """The zero-order hold of ``force`` [N] at times ``t`` [s], shape (n,) each, read from ``path``."""

    path: str = ""
    t: np.ndarray = dataclasses.field(default=None, repr=False, compare=False)
    force: np.ndarray = dataclasses.field(default=None, repr=False, compare=False)

    def shape(self, t):
        i = np.clip(np.searchsorted(self.t, t + HOLD_EPS * self.hold, side="right") - 1, 0, len(self.t) - 1)
        return self.force[i]


# name → (class, required keys, optional keys with defaults)
_KINDS = {
    "step": (Step, ("level", "at"), {"offset": 0.0}),
    "square": (Square, ("amp", "freq_hz"), {"offset": 0.0}),
    "chirp": (Chirp, ("amp", "f0_hz", "f1_hz"), {"offset": 0.0, "t1": None}),
    "prbs": (Prbs, ("amp", "period"), {"offset": 0.0, "seed": 1}),
}
_POSITIVE = {"freq_hz", "period", "t1"}
_NONNEGATIVE = {"f0_hz", "f1_hz", "at"}
_SPEC_RE = re.compile(r"^\s*([A-Za-z_]\w*)\s*:(.*)$", re.S)


def parse(spec: str, *, hold: float, t_end: float | None = None) -> _Profile:
    """Parses a force-profile spec (see the module doc) into a profile.

    Args:
        spec: e.g. ``square:amp=0.2,freq_hz=5``.
        hold: control sample [s] (``simulate``: the sensor's sample period).
        t_end: the run's end time [s], the chirp's default t1 (None: the run stops at 25°).

    Raises:
        InputError: one line naming the spec and what is wrong: syntax, unknown profile or
            key, a missing, repeated, non-numeric or non-finite value, a negative
            frequency, period or time, an unreadable CSV (with file and line).
    """
    try:
        if not (math.isfinite(hold) and hold > 0):
            raise InputError(f"the control sample must be > 0 s, got {hold!r}")
        m = _SPEC_RE.match(spec or "")
        if m is None:
            raise InputError(f"expected name:key=value,... or csv:FILE (profiles: {', '.join([*_KINDS, 'csv'])})")
        name, body = m.group(1), m.group(2).strip()
        if name == "csv":
            return read_table(body, hold)
        if name not in _KINDS:
            raise InputError(f"unknown profile {name!r} (known: {', '.join([*_KINDS, 'csv'])})")
        cls, required, optional = _KINDS[name]
        values = parse_values(body, [*required, *optional])
        for key, value in values.items():
            if key in _POSITIVE and not value > 0:
                raise InputError(f"{key} must be > 0, got {value:g}")
            if key in _NONNEGATIVE and value < 0:
                raise InputError(f"{key} must be >= 0, got {value:g}")
        missing = [k for k in required if k not in values]
        if missing:
            raise InputError(f"missing {', '.join(missing)}")
        kwargs = {**optional, **values}
        if name == "chirp" and kwargs["t1"] is None:
            if t_end is None:
                raise InputError("give t1 (the sweep's length) or --t-end")
            kwargs["t1"] = float(t_end)
        if name == "prbs":
            seed = kwargs["seed"]
            if not (seed == int(seed) and 1 <= seed <= LFSR_LENGTH):
                raise InputError(f"seed must be a whole number in 1 .. {LFSR_LENGTH}, got {seed:g}")
            kwargs["seed"] = int(seed)
        return cls(hold=hold, **kwargs)
    except InputError as exc:
        raise InputError(f"force profile {spec!r}: {exc}") from None


def read_table(path: str, hold: float) -> Table:
    """A ``csv:FILE`` profile: columns ``t`` [s] and ``force`` [N] (:func:`specs.read_columns`).

    Raises:
        InputError: the file cannot be read, lacks a column, has a bad value (file:line),
            or its t does not start at 0 and increase.
    """
    if not path:
        raise InputError("csv: needs a file name")
    cols = read_columns(path, ("t", "force"), what="force profile", t_from_zero=True)
    return Table(hold=hold, path=path, t=cols["t"], force=cols["force"])
