"""Spatial run files: CSV with the columns ``t, roll, pitch, yaw, S0, S1, S2``.

The layout follows docs/conventions.md §6: ``#`` lines are comments, ``# key: value``
lines metadata, then the header and one row per sample. t is in s, roll, pitch and yaw
in degrees (R = Rz(yaw) Ry(pitch) Rx(roll)), the strokes S0..S2 in m.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import InputError
from ..outputs import atomic_file
from .experiments import COLUMNS, Trace

FORMATS = ("%.6f", "%.10f", "%.10f", "%.10f", "%.12e", "%.12e", "%.12e")
"""t to the microsecond; angles [°] to 1e-10°; strokes [m] to 13 digits."""
MAGIC = "# platform-sim spatial run v1"


def csv_text(name: str, trace: Trace, notes: list[str], period: float = 1e-3) -> str:
    """The run as CSV text, one row per ``period`` [s] (a whole number of its steps)."""
    return _text(name, trace.rows(period), notes)


def _text(name: str, rows: np.ndarray, notes: list[str]) -> str:
    lines = [MAGIC, f"# name: {name}", *[f"# {n}" for n in notes], ",".join(COLUMNS)]
    lines += [",".join(f % (v + 0.0) for f, v in zip(FORMATS, row)) for row in rows]  # + 0.0: no "-0"
    return "\n".join(lines) + "\n"


def write_csv(path: str | os.PathLike, name: str, trace: Trace, notes: list[str], period: float = 1e-3) -> int:
    """Writes :func:`csv_text` atomically; returns the number of rows."""
    rows = trace.rows(period)
    with atomic_file(Path(path), "w") as fh:
        fh.write(_text(name, rows, notes))
    return len(rows)


class RunFile(NamedTuple):
    """A spatial run read back: t [s] (n,), euler (roll, pitch, yaw) [rad] (n, 3), S [m]
    (n, 3) and the metadata."""

    t: np.ndarray
    euler: np.ndarray
    S: np.ndarray
    meta: dict


def read_csv(path: str | os.PathLike) -> RunFile:
    """Reads a spatial run file.

    Raises:
        InputError: a missing column, a non-number, time not increasing, or no rows
            (one line naming the file and what is wrong); a file that is no regular file
            or is too large (:mod:`platform_sim.inputs`).
    """
    from ..data import MAX_FILE_BYTES
    from ..inputs import text_lines  # a regular file, within the bound, line by line

    path = Path(path)
    lines = [line for _, line in text_lines(path, "spatial run", MAX_FILE_BYTES)]
    meta, body = {}, []
    for line in lines:
        if line.startswith("#"):
            key, sep, value = line[1:].partition(":")
            if sep:
                meta[key.strip()] = value.strip()
        elif line.strip():
            body.append(line)
    if not body:
        raise InputError(f"{path}: no header line")
    header = [h.strip() for h in body[0].split(",")]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)} (need {', '.join(COLUMNS)})")
    idx = [header.index(c) for c in COLUMNS]
    data = np.empty((len(body) - 1, len(COLUMNS)))
    for r, line in enumerate(body[1:]):
        cells = line.split(",")
        try:
            data[r] = [float(cells[i]) for i in idx]
        except (ValueError, IndexError):
            raise InputError(f"{path}:{r + 2 + sum(1 for x in lines if x.startswith('#'))}: "
                             "expected a number in every column") from None
    if len(data) < 1 or not np.all(np.isfinite(data)):
        raise InputError(f"{path}: no rows, or a value that is not finite")
    if np.any(np.diff(data[:, 0]) <= 0):
        raise InputError(f"{path}: column 't' is not strictly increasing")
    return RunFile(data[:, 0], np.radians(data[:, 1:4]), data[:, 4:7], meta)


def euler_deg_close(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a − b| of angles in degrees, wrapped into [0°, 180°]."""
    d = (np.asarray(a, dtype=float) - np.asarray(b, dtype=float) + 180.0) % 360.0 - 180.0
    return np.abs(d)

