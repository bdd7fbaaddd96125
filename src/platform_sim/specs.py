"""What the command line's specs are made of: the ``key=value,...`` lists (effects, force
profiles, trunk disturbances) and the ``csv:FILE`` tables (force profiles, recorded
trunks), each read in one place, so that every spec refuses the same faults in the same
words. What the values may be (a range, a sign, a first time) is each caller's to check.
(Measurement files have their own format and reader, :mod:`platform_sim.data`.)"""

from __future__ import annotations

import math
import os
from array import array
from pathlib import Path
from typing import Sequence

import numpy as np

from . import inputs
from .errors import InputError


def parse_values(body: str, keys: Sequence[str], noun: str = "key") -> dict[str, float]:
    """The values of a comma-separated ``key=value`` list, in the order given.

    Args:
        body: e.g. ``"amp=0.2, freq_hz=5"`` (spaces around items, keys and values are
            ignored; empty items are skipped).
        keys: the keys the spec takes.
        noun: what a key is called in messages (``"parameter"`` for an effect).

    Raises:
        InputError: one line: an item without ``=``, an unknown key (naming those
            known), a key given twice, an empty value, or one that is not a finite number.
    """
    values: dict[str, float] = {}
    for item in filter(None, (i.strip() for i in body.split(","))):
        key, eq, text = (s.strip() for s in item.partition("="))
        if not eq or not key:
            raise InputError(f"{item!r} is not {noun}=value")
        if key not in keys:
            raise InputError(f"unknown {noun} {key!r} (known: {', '.join(keys)})")
        if key in values:
            raise InputError(f"{key} given twice")
        if not text:
            raise InputError(f"{key} needs a value")
        try:
            value = float(text)
        except ValueError:
            raise InputError(f"value of {key} is not a number: {text!r}") from None
        if not math.isfinite(value):
            raise InputError(f"{key} must be finite, got {text}")
        values[key] = value
    return values


def read_columns(path: str | os.PathLike, required: Sequence[str], optional: Sequence[str] = (),
                 what: str = "table", t_from_zero: bool = False) -> dict[str, np.ndarray]:
    """The named columns of a ``csv:FILE`` table (a force profile, a recorded trunk): a
    header line, then rows of numbers; ``#`` lines and blank lines are skipped, other
    columns are ignored, ``t`` (when asked for) must strictly increase.

    Read line by line through :mod:`platform_sim.inputs` (a regular file of at most
    ``data.MAX_FILE_BYTES``), the values kept as packed doubles: the memory is about
    8 bytes per value read, well below the file's size.

    Args:
        path: the CSV file.
        required: columns it must have.
        optional: columns read when present.
        what: what the file holds, for messages.
        t_from_zero: ``t`` must start at 0 (a profile's time is the run's).

    Returns:
        Each column found, shape (nrow,) [its unit].

    Raises:
        InputError: one line naming the file, and the line and column where it applies:
            an unreadable, too large or empty file, a folder, device, FIFO or socket, a
            missing column, a row with the wrong number of cells, a value that is not a
            finite number, t not starting at 0 (with ``t_from_zero``) or not increasing.
    """
    from .data import MAX_FILE_BYTES  # the measurement files' limit holds for any table

    path = Path(path)
    header: list[str] | None = None
    header_line = 0
    values: dict[str, array] = {}
    index: dict[str, int] = {}
    for n, ln in inputs.text_lines(path, what, MAX_FILE_BYTES):
        if not ln.strip() or ln.lstrip().startswith("#"):
            continue
        cells = [c.strip() for c in ln.split(",")]
        if header is None:
            header, header_line = cells, n
            for need in required:
                if need not in header:
                    raise InputError(f"{path}:{header_line}: missing column {need!r} "
                                     f"(the header has: {','.join(header)})")
            index = {c: header.index(c) for c in (*required, *optional) if c in header}
            values = {c: array("d") for c in index}
            continue
        if len(cells) != len(header):
            raise InputError(f"{path}:{n}: {len(cells)} cells, the header has {len(header)}")
        for c, i in index.items():
            text = cells[i]
            try:
                v = float(text)
            except ValueError:
                raise InputError(f"{path}:{n}: column {c}: {text!r} is not a number") from None
            if not math.isfinite(v):
                raise InputError(f"{path}:{n}: column {c}: {text} is not finite")
            if c == "t" and t_from_zero and not values["t"] and v != 0.0:
                raise InputError(f"{path}:{n}: column t: time must start at 0, got {v:g} s")
            if c == "t" and values["t"] and not v > values["t"][-1]:
                raise InputError(f"{path}:{n}: column t: time not strictly increasing "
                                 f"({v:g} after {values['t'][-1]:g})")
            values[c].append(v)
    if header is None:
        raise InputError(f"{path}: empty {what} file (needs a header line with {', '.join(required)})")
    if not values[next(iter(values))]:
        raise InputError(f"{path}: no data rows after the header")
    return {c: np.frombuffer(v, dtype=float) for c, v in values.items()}  # no copy of the doubles
