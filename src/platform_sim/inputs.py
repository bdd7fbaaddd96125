"""The user's input files, opened in one place: regular files only, each within a size bound.

Every file a command reads goes through :func:`open_text` or :func:`check_file`: a
measurement CSV (:mod:`platform_sim.data`), a ``csv:`` force profile or disturbance
(:func:`platform_sim.specs.read_columns`), a ``--model`` MJCF. What they refuse at once,
in one line naming the file (the CLI's exit 2):

- anything that is not a regular file once its links are followed: a folder, a device
  (``/dev/zero`` would be read forever), a FIFO (opening one waits for a writer, so it is
  opened without waiting and then refused), a socket;
- a file larger than the caller's bound, before it is read;
- a line longer than :data:`MAX_LINE` characters (a file without line breaks would
  otherwise be one line held in memory whole), and any read beyond the bound (a file
  that grows while it is read).

A symbolic link to a regular file is read like the file.
"""

from __future__ import annotations

import io
import os
import stat
from pathlib import Path
from typing import Iterator

from .errors import InputError

MAX_LINE = 1 << 16
"""Longest line a text input may have [characters] (64 Ki)."""
MAX_MODEL_BYTES = 16 * 2**20
"""Largest ``--model`` MJCF file read [bytes] (16 MiB; diagnose writes some kilobytes)."""

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))


def _kind(mode: int) -> str | None:
    """What a file of this mode is, if it is not a regular file."""
    for test, kind in _KINDS:
        if test(mode):
            return kind
    return None if stat.S_ISREG(mode) else "not a regular file"


def _size(n: int) -> str:
    return f"{n / 2**20:.3g} MiB" if n >= 2**20 else f"{n} bytes"


def _size_error(path: Path, size: int, max_bytes: int, what: str) -> InputError:
    return InputError(f"{path}: {_size(size)}, larger than the {_size(max_bytes)} a {what} file may have")


def check_file(path: str | os.PathLike, what: str, max_bytes: int) -> Path:
    """Checks that ``path`` is a regular file of at most ``max_bytes`` (for readers that
    open the file themselves, as MuJoCo's MJCF parser does).

    Args:
        path: the file.
        what: what it holds, for messages ("measurement", "model", ...).
        max_bytes: the largest size accepted [bytes].

    Returns:
        ``path`` as a Path.

    Raises:
        InputError: one line naming the file: missing, unreadable, not a regular file,
            or too large.
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"{path}: cannot read: no such {what} file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read the {what} file: {exc.strerror or exc}") from None
    kind = _kind(st.st_mode)
    if kind:
        raise InputError(f"{path}: is {kind}, not a {what} file (only regular files are read)")
    if st.st_size > max_bytes:
        raise _size_error(path, st.st_size, max_bytes, what)
    return path


def open_text(path: str | os.PathLike, what: str, max_bytes: int) -> io.TextIOBase:
    """Opens a regular file of at most ``max_bytes`` for reading as UTF-8 text (a BOM is
    dropped); the checks of :func:`check_file` are made on the opened file itself, so
    that nothing can be swapped in between.

    Raises:
        InputError: as :func:`check_file`.
    """
    path = check_file(path, what, max_bytes)
    try:
        # O_NONBLOCK: a FIFO put in place meanwhile is opened without waiting for a writer.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise InputError(f"{path}: cannot read the {what} file: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        kind = _kind(st.st_mode)
        if kind:
            raise InputError(f"{path}: is {kind}, not a {what} file (only regular files are read)")
        if st.st_size > max_bytes:
            raise _size_error(path, st.st_size, max_bytes, what)
        os.set_blocking(fd, True)
        raw = os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
    return io.TextIOWrapper(raw, encoding="utf-8-sig", newline=None)


def text_lines(path: str | os.PathLike, what: str, max_bytes: int) -> Iterator[tuple[int, str]]:
    """The lines of a text input, numbered from 1, without their line break.

    Reads line by line (memory: one line), at most ``max_bytes`` characters in all and
    :data:`MAX_LINE` per line.

    Raises:
        InputError: as :func:`open_text`; a line that is too long or a file that grows
            beyond the bound (naming the line); a file that is not UTF-8 text.
    """
    path = Path(path)
    with open_text(path, what, max_bytes) as fh:
        total = 0
        lineno = 0
        while True:
            try:
                line = fh.readline(MAX_LINE + 1)
            except UnicodeDecodeError as exc:
                raise InputError(f"{path}: not a text file ({exc.reason})") from None
            except OSError as exc:
                raise InputError(f"{path}: cannot read the {what} file: {exc.strerror or exc}") from None
            if not line:
                return
            lineno += 1
            total += len(line)
            if total > max_bytes:
                raise InputError(f"{path}:{lineno}: more than the {_size(max_bytes)} a {what} file may have "
                                 "(it grew while it was read)")
            text = line.rstrip("\r\n")
            if len(text) > MAX_LINE:
                raise InputError(f"{path}:{lineno}: a line longer than {MAX_LINE} characters: not a {what} file")
            yield lineno, text
