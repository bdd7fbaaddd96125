"""CSV → runs: measurements checked (by :func:`platform_sim.data.check`, the one
validator) and turned into the :class:`Series` the workflow simulates, each with its wild
samples set aside and its start told (from rest or moving)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .. import data
from ..errors import InputError
from ..kinematics import LoopClosureError, check_closes
from ..params import PAPER, Params
from ..reference import THETA_REACH
from .noise import run_sigma
from .outliers import find_outliers
from .start import AT_REST, StartSpeed, start_speed

MAX_SAMPLES = 50_000
"""Most samples (all runs together) one diagnosis takes: its work grows with them (every
fit rolls every run out some hundred times per candidate), and at this size it already
takes minutes on two cores. Longer logs are refused with this number in the message: cut
them to the interesting part, or resample them."""
MAX_RUNS = 50
"""Most runs one diagnosis takes: each adds its own θ0 (and θ̇0) to every fit, the
baseline's included, so the work of a fit grows with their square."""
MAX_SIMULATED_S = 60.0
"""Most simulated time (all runs together) [s]: every fit steps through it at a 1 ms or
finer timestep some hundred times, whatever the number of samples (20 samples spread
over 95,000 s would be 1e8 steps a rollout)."""
MAX_NAME = 100
"""Longest run name (characters): names become file names in the report."""


@dataclass
class Series:
    """One measured run, ready to simulate.

    Attributes:
        name: experiment name (from the file's ``name`` metadata, else its file name).
        t: sample times [s], shape (n,), t[0] = 0.
        theta: measured θ [rad], shape (n,).
        force: commanded force at each sample [N], shape (n,); held until the next.
        params: the mechanism's parameters for this run (gravity from the metadata).
        known: the run's known loads (its ``payload`` metadata, docs/conventions.md §6):
            ``payload`` effects that are part of this run's model, under the effects
            fitted to all runs.
        source: where it came from (file path), for messages.
        outliers: indices of the wild samples set aside (:mod:`.outliers`), increasing.
        start: what the first samples say about θ̇(0) (:mod:`.start`).
        time_note: the sentence saying that the log's time was shifted to start at 0
            (:attr:`platform_sim.data.Measurement.time_note`), or None.
    """

    name: str
    t: np.ndarray
    theta: np.ndarray
    force: np.ndarray
    params: Params
    source: str = ""
    outliers: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    start: StartSpeed = AT_REST
    known: tuple = ()
    time_note: str | None = None

    @property
    def n(self) -> int:
        return len(self.t)

    @property
    def theta_dot0_guess(self) -> float | None:
        """θ̇(0) from the first samples [rad/s] when the run starts moving, the start of
        its fit; None for a run from rest, which is simulated from θ̇(0) = 0 exactly."""
        return self.start.guess

    @property
    def keep(self) -> np.ndarray:
        """The samples that count (all but the outliers), bool, shape (n,)."""
        keep = np.ones(self.n, dtype=bool)
        keep[self.outliers] = False
        return keep

    @property
    def n_kept(self) -> int:
        return self.n - len(self.outliers)

    def head(self, t_max: float) -> "Series":
        """The samples with t ≤ t_max [s] (at least ``data.MIN_SAMPLES``)."""
        n = max(int(np.searchsorted(self.t, t_max, side="right")), min(data.MIN_SAMPLES, self.n))
        return Series(self.name, self.t[:n], self.theta[:n], self.force[:n], self.params, self.source,
                      self.outliers[self.outliers < n], self.start, self.known, self.time_note)


def _as_measurement(m, k: int) -> data.Measurement:
    if isinstance(m, data.Measurement):
        return m
    try:
        return data.Measurement(m.t, m.theta, m.force, metadata=dict(m.metadata or {}))
    except (AttributeError, TypeError, ValueError) as exc:
        raise InputError(f"diagnose: measurement #{k} is not t, theta and force columns ({exc})") from None


def prepare(measurements: Sequence, base: Params = PAPER) -> list[Series]:
    """Turns measurements into :class:`Series`, with each run's wild samples
    (:func:`.outliers.find_outliers`) and whether it starts moving (:func:`.start.start_speed`).

    Args:
        measurements: :class:`platform_sim.data.Measurement` s (or objects with ``t``,
            ``theta``, ``force`` and ``metadata``).
        base: the mechanism's parameters; a run's ``gravity`` metadata replaces g, its
            ``payload`` metadata gives its known loads (``Series.known``).

    Raises:
        InputError: no measurement, more than ``MAX_SAMPLES`` samples, ``MAX_RUNS``
            runs or ``MAX_SIMULATED_S`` of simulated time, a name longer than
            ``MAX_NAME`` or not printable, a measurement
            :func:`platform_sim.data.check` refuses, or a sample beyond the mechanism's
            reach (``THETA_REACH``).
    """
    if not measurements:
        raise InputError("diagnose: no measurement given")
    ms = [_as_measurement(m, k) for k, m in enumerate(measurements)]
    total = sum(m.n for m in ms)
    if total > MAX_SAMPLES:
        raise InputError(f"diagnose: {total} samples, more than the {MAX_SAMPLES} one diagnosis takes "
                         "(cut the runs to the part that matters, or resample them)")
    if len(ms) > MAX_RUNS:
        raise InputError(f"diagnose: {len(ms)} runs, more than the {MAX_RUNS} one diagnosis takes "
                         "(diagnose a chosen few, or split the data set)")
    span = sum(float(m.t[-1] - m.t[0]) for m in ms if m.n)
    if not span <= MAX_SIMULATED_S:
        raise InputError(f"diagnose: the runs span {span:.6g} s, more than the {MAX_SIMULATED_S:g} s of simulated time "
                         "one diagnosis takes (cut the runs to the part that matters)")
    out: list[Series] = []
    seen: dict[str, int] = {}
    for k, m in enumerate(ms):
        src = str(m.path) if m.path is not None else f"#{k}"
        data.check(m, src)
        name = m.name
        if len(name) > MAX_NAME or not name.isprintable():
            shown = repr(name[:40]) + ("..." if len(name) > 40 else "")
            what = f"{len(name)} characters long" if len(name) > MAX_NAME else "not printable"
            raise InputError(f"{src}: the run's name {shown} is {what} (at most {MAX_NAME} printable characters: "
                             "it names the report's files)")
        if name in seen:
            seen[name] += 1
            name = f"{name}_{seen[name]}"
        else:
            seen[name] = 0
        far = np.abs(m.theta) > THETA_REACH
        if np.any(far):
            i = int(np.argmax(far))
            raise InputError(f"{src}: sample {i} (t = {m.t[i]:g} s): theta = {math.degrees(m.theta[i]):g} deg is no "
                             f"pose of the mechanism (|theta| <= {math.degrees(THETA_REACH):g} deg)")
        p = base if m.gravity is None else base.replace(g=m.gravity)
        try:
            check_closes(float(m.theta[0]), p)
        except LoopClosureError as exc:
            raise InputError(f"{src}: the first sample, theta = {math.degrees(m.theta[0]):g} deg, is outside the "
                             f"mechanism ({exc})") from None
        wild = find_outliers(m.t, m.theta)
        start = start_speed(m.t, m.theta, m.force, wild, run_sigma(m.t, m.theta, wild))
        out.append(Series(name, m.t, m.theta, m.force, p, src, wild, start, tuple(m.payloads), m.time_note))
    return out
