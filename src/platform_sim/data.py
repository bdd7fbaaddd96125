"""Measured data: the CSV format of docs/conventions.md §6, read, checked and written.

One file holds one experiment; a data set is a list of files or a folder of them::

    # platform-sim measurement v1
    # name: fall_m13
    t,theta,force
    0.000,-0.226893,0.0
    0.001,-0.226875,0.0

Every bad input raises :class:`~platform_sim.errors.InputError` with one line that names
the file, the line and the column, e.g. ``fall.csv:14: column 'theta': 'abc' is not a
number``. Files are opened by :mod:`platform_sim.inputs` (regular files only, within
``MAX_FILE_BYTES``, line by line). A log whose time does not start at 0 (cut from a longer
recording) is read with its first sample as t = 0; ``Measurement.t_offset`` keeps the
shift and :attr:`Measurement.time_note` says it. Writing goes through
:func:`~platform_sim.outputs.atomic_file` and uses the shortest exact representation of
each float, so that reading a written file gives the same numbers back, bit for bit.
"""

from __future__ import annotations

import math
import os
import re
from array import array
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from . import inputs
from .errors import InputError
from .outputs import atomic_file

MAGIC = "# platform-sim measurement v1"
"""The first line the writer puts in every file (the reader does not require it)."""
MIN_SAMPLES = 10
"""Fewest samples an experiment may have (docs/conventions.md §6)."""
THETA_MAX = 2 * math.pi
"""|θ| above which a ``theta`` column must be in degrees, not radians [rad]."""
T0_TOL = 1e-9
"""How far from 0 the first time stamp of a Measurement may be [s] ("starting at 0"); a
file's time is shifted to start at 0 exactly."""
MAX_FILE_BYTES = 256 * 2**20
"""Largest measurement file read [bytes] (256 MiB, ~8 million rows of t,theta,force):
a larger one is refused before it is read, instead of running out of memory."""

_KEY_RE = re.compile(r"^#\s*([A-Za-z_][A-Za-z0-9_]*)\s*:\s?(.*)$")
_KNOWN_COLUMNS = ("t", "theta", "theta_deg", "force", "S")


@dataclass
class Measurement:
    """One experiment: the platform angle measured from rest under a force command.

    Attributes:
        t: sample times [s], shape (n,), strictly increasing from 0.
        theta: measured platform angle [rad], shape (n,).
        force: commanded motor force [N], shape (n,); it holds from its sample to the next.
        S: measured shaft length [m], shape (n,), or None.
        metadata: the file's ``# key: value`` lines (``name``, ``gravity`` [m/s²],
            ``notes``, ``payload``, ...), as strings.
        path: the file it was read from, or None.
        t_offset: the time of the file's first sample [s]: ``t`` was shifted by it to
            start at 0 (0 when the file's time starts at 0).
    """

    t: np.ndarray
    theta: np.ndarray
    force: np.ndarray | None = None
    S: np.ndarray | None = None
    metadata: dict[str, str] = field(default_factory=dict)
    path: Path | None = None
    t_offset: float = 0.0

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.theta = np.asarray(self.theta, dtype=float)
        self.force = np.zeros_like(self.t) if self.force is None else np.broadcast_to(
            np.asarray(self.force, dtype=float), self.t.shape).copy()
        if self.S is not None:
            self.S = np.asarray(self.S, dtype=float)
        for label, arr in (("theta", self.theta), ("force", self.force), ("S", self.S)):
            if arr is not None and arr.shape != self.t.shape:
                raise ValueError(f"measurement: {label} has shape {arr.shape}, t has {self.t.shape}")
        self.metadata = {str(k): str(v) for k, v in self.metadata.items()}

    @property
    def name(self) -> str:
        """The ``name`` metadata, else the file's stem, else ``"measurement"``."""
        if self.metadata.get("name"):
            return self.metadata["name"]
        return self.path.stem if self.path is not None else "measurement"

    @property
    def gravity(self) -> float | None:
        """The ``gravity`` metadata [m/s²], or None if absent."""
        value = self.metadata.get("gravity")
        return None if value is None else float(value)

    @property
    def payloads(self) -> list:
        """The known loads of the ``payload`` metadata (:func:`parse_payloads`), as
        ``payload`` effects; [] if absent.

        Raises:
            InputError: a ``payload`` metadata that does not parse.
        """
        value = self.metadata.get("payload")
        return [] if value is None else parse_payloads(value)

    @property
    def n(self) -> int:
        return int(self.t.size)

    @property
    def rate(self) -> float:
        """The median sample rate [Hz]."""
        return float(1.0 / np.median(np.diff(self.t)))

    def force_at(self, t) -> np.ndarray:
        """The force command at times t [s] (zero-order hold of the samples) [N]."""
        idx = np.clip(np.searchsorted(self.t, np.asarray(t, dtype=float), side="right") - 1, 0, self.n - 1)
        return self.force[idx]

    @property
    def constant_force(self) -> float | None:
        """The force [N] if it is the same at every sample, else None."""
        return float(self.force[0]) if np.all(self.force == self.force[0]) else None

    @property
    def time_note(self) -> str | None:
        """One sentence saying that the time was shifted (:attr:`t_offset`), or None."""
        if self.t_offset == 0:
            return None
        return (f"{self.path if self.path is not None else self.name}: its time starts at {self.t_offset:.9g} s; "
                "read with that first sample as t = 0")


def parse_payloads(text: str) -> list:
    """The known loads of a ``# payload:`` metadata (docs/conventions.md §6):
    ``mass=M,x=X,y=Y`` [kg, m in the platform's frame], several separated by ``;``.

    Returns:
        ``payload`` effects (:mod:`platform_sim.effects`), in the order given.

    Raises:
        InputError: one line saying what is wrong (an empty load, a missing, unknown or
            non-numeric parameter, a value out of the effect's bounds).
    """
    from . import effects  # not at import: reading a CSV needs no MuJoCo unless it states a load

    parts = [part.strip() for part in text.split(";")]
    if not any(parts):
        raise InputError("metadata 'payload': empty (expected mass=M,x=X,y=Y[; ...])")
    out = []
    for k, part in enumerate(parts, start=1):
        if not part:
            raise InputError(f"metadata 'payload': load {k} is empty (expected mass=M,x=X,y=Y)")
        try:
            out.append(effects.parse_effect(f"payload:{part}"))
        except InputError as exc:
            why = str(exc).split(": ", 1)[-1].removeprefix("effect payload: ")
            raise InputError(f"metadata 'payload': load {k} {part!r}: {why}") from None
    return out


def format_payloads(loads) -> str:
    """The ``# payload:`` metadata of ``payload`` effects (read back by
    :func:`parse_payloads` to the same values)."""
    return "; ".join(",".join(f"{k}={float(v)!r}" for k, v in e.values.items()) for e in loads)


# ---------------------------------------------------------------------------------------
# reading


class _Where:
    """Formats error messages that name the file, the line and the column."""

    def __init__(self, path: Path):
        self.path = path

    def error(self, line: int | None, message: str, column: str | None = None, index: int | None = None) -> InputError:
        where = f"{self.path}" + (f":{line}" if line is not None else "")
        col = ""
        if column is not None:
            col = f" column {column!r}" + (f" ({index})" if index is not None else "") + ":"
        return InputError(f"{where}:{col} {message}")


def _parse_number(text: str, where: _Where, line: int, column: str, index: int) -> float:
    try:
        value = float(text)
    except ValueError:
        shown = text if text else "(empty)"
        raise where.error(line, f"{shown!r} is not a number", column, index) from None
    if not math.isfinite(value):
        raise where.error(line, f"{text!r} is not a finite number", column, index)
    return value


def _columns(header: list[str], where: _Where, line: int) -> tuple[list[str], dict[str, int], str]:
    """(the known columns present, their indices, the θ column) of a checked header."""
    for i, name in enumerate(header, start=1):
        if not name:
            raise where.error(line, "empty column name in the header", "", i)
        if name in header[: i - 1]:
            raise where.error(line, f"the column appears twice (also column {header.index(name) + 1})", name, i)
    if "t" not in header:
        raise where.error(line, f"missing column (the header has: {','.join(header)})", "t")
    if "theta" in header and "theta_deg" in header:
        raise where.error(line, "both 'theta' [rad] and 'theta_deg' [deg] given; keep one", "theta_deg",
                          header.index("theta_deg") + 1)
    theta_col = "theta" if "theta" in header else "theta_deg" if "theta_deg" in header else None
    if theta_col is None:
        raise where.error(line, f"missing column, or 'theta_deg' (the header has: {','.join(header)})", "theta")
    wanted = [c for c in _KNOWN_COLUMNS if c in header]
    return wanted, {c: header.index(c) for c in wanted}, theta_col


def read_csv(path: str | os.PathLike, max_samples: int | None = None) -> Measurement:
    """Reads and checks one measurement file (docs/conventions.md §6), line by line.

    Args:
        path: the CSV file.
        max_samples: refuse a file with more samples than this (None: no limit but
            ``MAX_FILE_BYTES``); reading stops at the first sample too many.

    Returns:
        The :class:`Measurement`, θ in radians (``theta_deg`` is converted), its time
        shifted to start at 0 (``t_offset``).

    Raises:
        InputError: one line naming file, line and column: an unreadable or empty file,
            a folder, device, FIFO or socket, a line longer than ``inputs.MAX_LINE``, no
            header, a missing, empty or repeated column, a row with the wrong number
            of fields, a non-number, NaN or inf, time not strictly
            increasing, fewer than ``MIN_SAMPLES`` samples (or more than max_samples),
            |θ| > 2π in ``theta`` (degrees?) or > 360 in ``theta_deg``, a ``gravity``
            that is not a number, a ``payload`` that does not parse, or a file larger than ``MAX_FILE_BYTES``.
    """
    path = Path(path)
    where = _Where(path)
    try:
        lines = inputs.text_lines(path, "measurement", MAX_FILE_BYTES)
        return _parse((text for _, text in lines), path, where, max_samples)
    except MemoryError:
        raise where.error(None, "too large to read into memory") from None


def _parse(lines: Iterable[str], path: Path, where: _Where, max_samples: int | None) -> Measurement:
    metadata: dict[str, str] = {}
    header: list[str] | None = None
    header_line = last_line = lineno = 0
    values: dict[str, array] = {}
    prev_t = None
    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line:
            continue
        last_line = lineno
        if line.startswith("#"):
            m = _KEY_RE.match(line)
            if m:
                key, value = m.group(1), m.group(2).strip()
                if key == "notes" and "notes" in metadata:
                    metadata["notes"] += "\n" + value
                else:
                    metadata[key] = value
                if key == "payload":
                    try:
                        parse_payloads(value)
                    except InputError as exc:
                        raise where.error(lineno, str(exc)) from None
                if key == "gravity":
                    try:
                        g = float(value)
                    except ValueError:
                        raise where.error(lineno, f"metadata 'gravity': {value!r} is not a number [m/s^2]") from None
                    if not math.isfinite(g):
                        raise where.error(lineno, f"metadata 'gravity': {value!r} is not a finite number")
            continue
        fields = [f.strip() for f in line.split(",")]
        if header is None:
            header, header_line = fields, lineno
            wanted, idx, theta_col = _columns(header, where, header_line)
            values = {c: array("d") for c in wanted}
            continue
        if len(fields) != len(header):
            k = min(len(fields), len(header))  # the first column that is missing or extra
            col = header[k] if len(fields) < len(header) else "(extra)"
            raise where.error(lineno, f"{len(fields)} fields, but the header has {len(header)}", col, k + 1)
        if max_samples is not None and len(values["t"]) >= max_samples:
            raise where.error(lineno, f"too many samples: at most {max_samples} can be taken here", "t", idx["t"] + 1)
        for c in wanted:
            v = _parse_number(fields[idx[c]], where, lineno, c, idx[c] + 1)
            if c == "t":
                if prev_t is not None and not v > prev_t:
                    raise where.error(lineno, f"time not increasing: {v:.9g} s after {prev_t:.9g} s", c, idx[c] + 1)
                prev_t = v
            elif c == "theta" and abs(v) > THETA_MAX:
                raise where.error(
                    lineno, f"|theta| = {abs(v):g} > 2 pi: theta is in radians (use 'theta_deg' for degrees)",
                    c, idx[c] + 1,
                )
            elif c == "theta_deg" and abs(v) > math.degrees(THETA_MAX):
                raise where.error(lineno, f"|theta_deg| = {abs(v):g} > 360: not an angle in degrees", c, idx[c] + 1)
            values[c].append(v)
    if not last_line:
        raise where.error(1, "empty file")
    if header is None:
        raise where.error(lineno, "no header line (expected e.g. 't,theta,force')")
    n = len(values["t"])
    if n < MIN_SAMPLES:
        raise where.error(last_line, f"only {n} sample{'' if n == 1 else 's'}, need at least {MIN_SAMPLES}", "t",
                          idx["t"] + 1)
    theta = np.asarray(values[theta_col])
    if theta_col == "theta_deg":
        theta = np.radians(theta)
    t = np.asarray(values["t"])
    t_offset = float(t[0]) if abs(t[0]) > T0_TOL else 0.0
    return Measurement(
        t=t - t_offset if t_offset else t,
        theta=theta,
        force=np.asarray(values["force"]) if "force" in values else None,
        S=np.asarray(values["S"]) if "S" in values else None,
        metadata=metadata,
        path=path,
        t_offset=t_offset,
    )


def read_dataset(paths: str | os.PathLike | Iterable[str | os.PathLike], max_samples: int | None = None
                 ) -> list[Measurement]:
    """Reads a data set: CSV files, and folders whose ``*.csv`` files it reads in name order.

    Args:
        paths: files and folders.
        max_samples: the most samples of all files together (None: no limit); reading
            stops at the first sample too many.

    Raises:
        InputError: a path that does not exist, a folder without CSV files, no files at
            all, two experiments with the same name, or any error of :func:`read_csv`.
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            # Every *.csv entry, so that one that is no regular file (a FIFO, a link to a
            # device) is refused by read_csv rather than skipped without a word.
            found = sorted(q for q in p.iterdir() if q.suffix.lower() == ".csv")
            if not found:
                raise InputError(f"{p}: folder has no .csv files")
            files.extend(found)
        elif p.exists():
            files.append(p)
        else:
            raise InputError(f"{p}: no such file or folder")
    if not files:
        raise InputError("no measurement files given")
    data = []
    for f in files:
        left = None if max_samples is None else max(max_samples - sum(m.n for m in data), 0)
        data.append(read_csv(f, left))
    seen: dict[str, Path] = {}
    for m in data:
        if m.name in seen:
            raise InputError(f"{m.path}: experiment name {m.name!r} is already used by {seen[m.name]}")
        seen[m.name] = m.path
    return data


# ---------------------------------------------------------------------------------------
# writing


def _fmt(x: float) -> str:
    # repr gives the shortest string that reads back as the same float.
    return repr(float(x)) if x != 0 else "0.0"


def check(m: Measurement, label: str = "measurement") -> None:
    """The one validator of measurements: raises InputError if ``m`` is not something
    :func:`read_csv` would accept (docs/conventions.md §6). ``diagnose`` checks its input with it,
    ``simulate`` its output (through :func:`write_csv`).

    Args:
        m: the measurement.
        label: what to call it in the message (its file).

    Raises:
        InputError: fewer than ``MIN_SAMPLES`` samples, a NaN or inf, time not starting
            at 0 or not strictly increasing, |θ| > 2π, a ``gravity`` metadata that is not
            a finite number >= 0 [m/s²], a ``payload`` that does not parse, or metadata
            that would not read back.
    """
    if m.n < MIN_SAMPLES:
        raise InputError(f"{label}: only {m.n} sample{'' if m.n == 1 else 's'}, need at least {MIN_SAMPLES}")
    cols = {"t": m.t, "theta": m.theta, "force": m.force, **({"S": m.S} if m.S is not None else {})}
    for name, arr in cols.items():
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{label}: column {name!r} has a NaN or inf at sample {int(np.argmin(np.isfinite(arr)))}")
    if abs(m.t[0]) > T0_TOL:
        raise InputError(f"{label}: time must start at 0, got {m.t[0]:g} s")
    if np.any(np.diff(m.t) <= 0):
        raise InputError(f"{label}: time not increasing at sample {int(np.argmax(np.diff(m.t) <= 0)) + 1}")
    if np.any(np.abs(m.theta) > THETA_MAX):
        raise InputError(f"{label}: |theta| > 2 pi rad at sample {int(np.argmax(np.abs(m.theta) > THETA_MAX))}")
    g = m.metadata.get("gravity")
    if g is not None:
        try:
            ok = math.isfinite(float(g)) and float(g) >= 0
        except ValueError:
            ok = False
        if not ok:
            raise InputError(f"{label}: metadata gravity must be a finite number >= 0 [m/s^2], got {g!r}")
    if "payload" in m.metadata:
        try:
            parse_payloads(m.metadata["payload"])
        except InputError as exc:
            raise InputError(f"{label}: {exc}") from None
    for key, value in m.metadata.items():
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise InputError(f"{label}: metadata key {key!r} is not a word")
        if key != "notes" and "\n" in value:
            raise InputError(f"{label}: metadata {key!r} spans lines (only notes may)")


def write_csv(path: str | os.PathLike, m: Measurement) -> Path:
    """Writes ``m`` in the format of docs/conventions.md §6, atomically.

    Columns ``t,theta,force`` (and ``S`` when present); metadata first, ``name``,
    ``gravity`` and ``notes`` (one ``# notes:`` line per line of notes) leading.

    Raises:
        InputError: if ``m`` would not read back (see :func:`check`).
    """
    path = Path(path)
    check(m, str(path))
    order = [k for k in ("name", "gravity") if k in m.metadata] + sorted(
        k for k in m.metadata if k not in ("name", "gravity", "notes"))
    head = [MAGIC] + [f"# {k}: {m.metadata[k]}" for k in order]
    if "notes" in m.metadata:
        head += [f"# notes: {line}" for line in m.metadata["notes"].split("\n")]
    cols: list[tuple[str, np.ndarray]] = [("t", m.t), ("theta", m.theta), ("force", m.force)]
    if m.S is not None:
        cols.append(("S", m.S))
    body = [",".join(name for name, _ in cols)]
    body += [",".join(_fmt(v) for v in row) for row in zip(*(arr.tolist() for _, arr in cols))]
    with atomic_file(path) as fh:
        fh.write("\n".join(head + body) + "\n")
    return path


def names(data: Sequence[Measurement]) -> list[str]:
    """The experiment names of a data set."""
    return [m.name for m in data]
