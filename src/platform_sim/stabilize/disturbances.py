"""The prescribed motion of the base (the robot's trunk), CONVENTIONS §9.

A disturbance gives the base's pitch ψ(t) [rad] (counter-clockwise, about O) and the
vertical displacement z(t) [m] of O, with their first two time derivatives in closed
form, so that both models see the same exact accelerations. Disturbances add up
(:class:`Sum`). The ``gait`` profile's footfall impacts start with a jump of ψ̇ (the
damped sine starts at zero with a non-zero slope); such velocity jumps are listed in
``impulses`` and applied as impulses by both models.

Specs are written ``name:key=value,...`` (``csv:FILE`` for a measured trunk) and parsed by
:func:`parse`; a bad spec raises :class:`~platform_sim.errors.InputError` with one line.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, NamedTuple, Sequence

import numpy as np

from ..errors import InputError
from ..specs import parse_values, read_columns

DEG = math.pi / 180.0


class BaseState(NamedTuple):
    """The base's motion at times t (arrays shaped like t).

    Attributes:
        psi, dpsi, ddpsi: pitch [rad], its rate [rad/s] and acceleration [rad/s²].
        z, dz, ddz: vertical displacement of O [m], its rate [m/s] and acceleration [m/s²].
    """

    psi: np.ndarray
    dpsi: np.ndarray
    ddpsi: np.ndarray
    z: np.ndarray
    dz: np.ndarray
    ddz: np.ndarray


class Impulse(NamedTuple):
    """A jump of the base's rates at time t: ψ̇ += dpsi [rad/s], ż += dz [m/s]."""

    t: float
    dpsi: float
    dz: float = 0.0


def _zeros(t) -> np.ndarray:
    return np.zeros_like(np.asarray(t, dtype=float))


class Disturbance:
    """A base motion. Subclasses implement :meth:`state`; ``impulses`` lists rate jumps;
    ``period`` is the motion's period [s] if it is periodic (None otherwise, or still)."""

    impulses: tuple[Impulse, ...] = ()
    period: float | None = None

    def state(self, t) -> BaseState:  # pragma: no cover - abstract
        raise NotImplementedError

    def __add__(self, other: "Disturbance") -> "Sum":
        return Sum((self, other))


@dataclass(frozen=True)
class Sum(Disturbance):
    """The sum of several disturbances (their ψ and z add)."""

    parts: tuple[Disturbance, ...]

    def state(self, t) -> BaseState:
        states = [p.state(t) for p in self.parts]
        if not states:
            z = _zeros(t)
            return BaseState(z, z, z, z, z, z)
        return BaseState(*(sum(s[i] for s in states) for i in range(6)))

    @property
    def impulses(self) -> tuple[Impulse, ...]:  # type: ignore[override]
        return tuple(sorted((i for p in self.parts for i in p.impulses), key=lambda i: i.t))

    @property
    def period(self) -> float | None:  # type: ignore[override]
        """The common period of the parts: the shortest whole multiple (up to 100) of the
        longest that each part's period divides; None if a part is not periodic, or if
        there is no such multiple. Still parts (no period and no motion) are skipped."""
        periods = [p.period for p in self.parts if not _still(p)]
        if not periods or any(x is None for x in periods):
            return None
        longest = max(periods)
        for n in range(1, 101):
            if all(abs(n * longest / x - round(n * longest / x)) < 1e-9 * n * longest / x for x in periods):
                return n * longest
        return None


def _still(d: Disturbance) -> bool:
    return getattr(d, "amp", None) == 0


def _sine(t, amp: float, omega: float, phase: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A sin(ωt + phase) and its first two derivatives."""
    t = np.asarray(t, dtype=float)
    s, c = np.sin(omega * t + phase), np.cos(omega * t + phase)
    return amp * s, amp * omega * c, -amp * omega**2 * s


@dataclass(frozen=True)
class PitchSine(Disturbance):
    """ψ = amp sin(2π freq t). amp [rad], freq [Hz]."""

    amp: float
    freq: float

    @property
    def period(self) -> float | None:  # type: ignore[override]
        return 1.0 / self.freq if self.freq > 0 else None

    def state(self, t) -> BaseState:
        z = _zeros(t)
        return BaseState(*_sine(t, self.amp, 2 * math.pi * self.freq), z, z, z)


@dataclass(frozen=True)
class BounceSine(Disturbance):
    """z = amp sin(2π freq t). amp [m], freq [Hz]."""

    amp: float
    freq: float

    @property
    def period(self) -> float | None:  # type: ignore[override]
        return 1.0 / self.freq if self.freq > 0 else None

    def state(self, t) -> BaseState:
        z = _zeros(t)
        return BaseState(z, z, z, *_sine(t, self.amp, 2 * math.pi * self.freq))


@dataclass(frozen=True)
class PitchChirp(Disturbance):
    """ψ = amp sin(2π (f0 t + (f1 − f0) t² / (2T))). amp [rad], f0, f1 [Hz], T the run's length [s]."""

    amp: float
    f0: float
    f1: float
    duration: float

    def state(self, t) -> BaseState:
        t = np.asarray(t, dtype=float)
        k = (self.f1 - self.f0) / self.duration
        arg = 2 * math.pi * (self.f0 * t + 0.5 * k * t**2)
        w = 2 * math.pi * (self.f0 + k * t)  # d(arg)/dt
        s, c = np.sin(arg), np.cos(arg)
        z = _zeros(t)
        a = self.amp
        return BaseState(a * s, a * w * c, a * (2 * math.pi * k * c - w**2 * s), z, z, z)


IMPACT_TAU = 0.02
"""Decay time of a footfall impact in the ``gait`` profile [s] (§9)."""
IMPACT_FREQ = 25.0
"""Ringing frequency of a footfall impact [Hz] (§9)."""


@dataclass(frozen=True)
class Gait(Disturbance):
    """A trotting legged robot's trunk (§9).

    ψ(t) = A sin(2πFt) + 0.3 A sin(4πFt + 0.5) + Σ_k I e^(−(t−t_k)/τ) sin(2π f_i (t−t_k))
    for t ≥ t_k, t_k = k/(2F), k = 1, 2, ...; z(t) = Z sin(4πFt).

    Attributes:
        freq: stride frequency F [Hz].  pitch: A [rad].  bounce: Z [m].  impact: I [rad].
        duration: the run's length [s]: footfalls up to it are listed in ``impulses``.
    """

    freq: float = 2.0
    pitch: float = 3 * DEG
    bounce: float = 5e-3
    impact: float = 0.5 * DEG
    duration: float = 1.0

    @property
    def period(self) -> float:  # type: ignore[override]
        """1/F: the stride (two footfalls; the trunk's motion repeats with it)."""
        return 1.0 / self.freq

    @property
    def footfalls(self) -> np.ndarray:
        """The footfall times t_k = k/(2F) ≤ duration [s]."""
        if self.freq <= 0:
            return np.empty(0)
        n = int(math.floor(self.duration * 2 * self.freq + 1e-9))
        return np.arange(1, n + 1) / (2 * self.freq)

    @property
    def impulses(self) -> tuple[Impulse, ...]:  # type: ignore[override]
        # Each impact's damped sine starts at 0 with slope I ω: ψ̇ jumps by I ω at t_k.
        jump = self.impact * 2 * math.pi * IMPACT_FREQ
        return tuple(Impulse(float(tk), jump) for tk in self.footfalls) if jump else ()

    def state(self, t) -> BaseState:
        t = np.asarray(t, dtype=float)
        w = 2 * math.pi * self.freq
        p1, p2 = _sine(t, self.pitch, w), _sine(t, 0.3 * self.pitch, 2 * w, 0.5)
        psi, dpsi, ddpsi = (p1[i] + p2[i] for i in range(3))
        wi, tau = 2 * math.pi * IMPACT_FREQ, IMPACT_TAU
        for tk in self.footfalls:
            s = t - tk
            on = s >= 0
            sp = np.where(on, s, 0.0)
            e, sn, cs = self.impact * np.exp(-sp / tau), np.sin(wi * sp), np.cos(wi * sp)
            psi = psi + np.where(on, e * sn, 0.0)
            dpsi = dpsi + np.where(on, e * (wi * cs - sn / tau), 0.0)
            ddpsi = ddpsi + np.where(on, e * ((1 / tau**2 - wi**2) * sn - 2 * wi / tau * cs), 0.0)
        return BaseState(psi, dpsi, ddpsi, *_sine(t, self.bounce, 2 * w))


@dataclass(frozen=True)
class Recorded(Disturbance):
    """A measured trunk motion: ψ(t) and z(t) through cubic splines (not-a-knot) of the
    samples, so that rates and accelerations are continuous. Outside the samples the
    ends are held (ψ, z constant)."""

    t: tuple[float, ...]
    pitch: tuple[float, ...]
    z: tuple[float, ...]
    source: str = ""

    @functools.cached_property
    def _splines(self):
        from scipy.interpolate import CubicSpline

        tt = np.asarray(self.t)
        return CubicSpline(tt, np.asarray(self.pitch)), CubicSpline(tt, np.asarray(self.z))

    def state(self, t) -> BaseState:
        t = np.asarray(t, dtype=float)
        inside = (t >= self.t[0]) & (t <= self.t[-1])
        tc = np.clip(t, self.t[0], self.t[-1])
        out = []
        for spl in self._splines:
            out += [spl(tc), np.where(inside, spl(tc, 1), 0.0), np.where(inside, spl(tc, 2), 0.0)]
        return BaseState(*out)


# --- Specs: name:key=value,... ------------------------------------------------------------

class _Kind(NamedTuple):
    """A disturbance name: its keys {key: (default or None if required, minimum or None)}
    and the constructor from the parsed values and the run's length."""

    keys: dict
    build: Callable[[dict, float], Disturbance]


KINDS: dict[str, _Kind] = {
    "pitch_sine": _Kind({"amp_deg": (None, None), "freq_hz": (None, 0.0)},
                        lambda v, T: PitchSine(v["amp_deg"] * DEG, v["freq_hz"])),
    "pitch_chirp": _Kind({"amp_deg": (None, None), "f0_hz": (None, 0.0), "f1_hz": (None, 0.0)},
                         lambda v, T: PitchChirp(v["amp_deg"] * DEG, v["f0_hz"], v["f1_hz"], T)),
    "bounce_sine": _Kind({"amp_mm": (None, None), "freq_hz": (None, 0.0)},
                         lambda v, T: BounceSine(v["amp_mm"] * 1e-3, v["freq_hz"])),
    "gait": _Kind({"freq_hz": (2.0, 0.0), "pitch_deg": (3.0, None), "bounce_mm": (5.0, None), "impact_deg": (0.5, None)},
                  lambda v, T: Gait(v["freq_hz"], v["pitch_deg"] * DEG, v["bounce_mm"] * 1e-3, v["impact_deg"] * DEG, T)),
}
"""The disturbance vocabulary of §9 (``csv:FILE`` is handled by :func:`read_csv`)."""


def parse(spec: str, duration: float) -> Disturbance:
    """One disturbance from its spec, e.g. ``pitch_sine:amp_deg=1,freq_hz=2``.

    Args:
        spec: ``name:key=value,...`` or ``csv:FILE``.
        duration: the run's length T [s] (the chirp sweeps over it; the gait's footfalls
            are listed up to it).

    Raises:
        InputError: one line naming what is wrong (unknown name or key, a missing,
            repeated or non-finite value, a negative frequency, a bad CSV file).
    """
    name, sep, rest = spec.partition(":")
    name = name.strip()
    if name == "csv":
        if not rest.strip():
            raise InputError(f"disturbance {spec!r}: csv needs a file, as csv:FILE")
        return read_csv(rest.strip())
    if name not in KINDS:
        raise InputError(f"unknown disturbance {name!r} in {spec!r} (one of {', '.join(list(KINDS) + ['csv'])})")
    kind = KINDS[name]
    try:
        values = parse_values(rest if sep else "", list(kind.keys))
    except InputError as exc:
        raise InputError(f"disturbance {name}: {exc}") from None
    for key, value in values.items():
        lo = kind.keys[key][1]
        if lo is not None and value < lo:
            raise InputError(f"disturbance {name}: {key} must be >= {lo:g}, got {value:g}")
    for key, (default, _) in kind.keys.items():
        if key not in values:
            if default is None:
                raise InputError(f"disturbance {name}: missing {key} (needs {', '.join(kind.keys)})")
            values[key] = default
    if name == "gait" and values["freq_hz"] <= 0:
        raise InputError("disturbance gait: freq_hz must be > 0")
    return kind.build(values, duration)


def parse_all(specs: Sequence[str], duration: float) -> Sum:
    """The sum of the disturbances of several specs (see :func:`parse`)."""
    return Sum(tuple(parse(s, duration) for s in specs))


MIN_CSV_ROWS = 4
"""Fewest samples of a ``csv`` disturbance (a cubic spline needs four)."""


def read_csv(path: str | Path) -> Recorded:
    """A measured trunk: a CSV with columns ``t`` [s], ``pitch`` [rad] and optionally
    ``z`` [m], in any order; ``#`` lines are comments; other columns are ignored.

    Raises:
        InputError: naming the file, line and column (missing file or column, a
            non-number or non-finite value, time not strictly increasing, too few rows).
    """
    cols = read_columns(path, ("t", "pitch"), ("z",), what="disturbance")
    t = cols["t"]
    if len(t) < MIN_CSV_ROWS:
        raise InputError(f"{path}: {len(t)} samples, a disturbance needs at least {MIN_CSV_ROWS}")
    z = cols.get("z", np.zeros(len(t)))
    return Recorded(tuple(map(float, t)), tuple(map(float, cols["pitch"])), tuple(map(float, z)), str(path))
