"""Writing outputs so that a failed or interrupted command leaves nothing half-written.

- :func:`check_out_file` and :func:`check_out_dir` check an ``--out`` before any work, so
  that a long computation is not lost to a path that cannot be written.
- :func:`atomic_file` (and :func:`atomic_path`, for writers that want a file name) writes
  a hidden temporary file beside the target and renames it over the target on success;
  :func:`staged_dir` does the same for a folder of outputs.
- Neither ever replaces something that is not a regular file or a folder (a device, a
  FIFO, a socket) nor a symbolic link, and no output goes under /dev, /proc or /sys:
  ``--out /dev/full`` is refused, not turned into a file, and so is ``--out /dev/stdout``
  with stdout redirected to a file (the link would be replaced, not written through).
- SIGINT and SIGTERM: ``cli.main`` installs :func:`on_signal`, which raises
  :class:`~platform_sim.errors.Interrupted` so that the cleanup here runs. The few steps
  that must not be cut in two (creating a temporary file and remembering to remove it;
  moving the staged files into place; importing the command's modules) run in
  :func:`holding_signals`, which holds a signal back until they are done. A signal is
  never lost: it is remembered until the command ends, so that one whose Interrupted a
  library swallowed (Python 3.11 wraps an exception raised inside ``__set_name__`` into a
  RuntimeError, and matplotlib's import catches that) is raised again at the next safe
  point (:func:`checkpoint`: each progress line, each commit of an output, the command's
  end), and a later signal raises again. A SIGKILL or a power cut can still leave a hidden
  ``.NAME.*.tmp`` file or ``.NAME.stage.*`` folder beside the target; nothing else.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import stat
import sys
import tempfile
from pathlib import Path
from typing import Iterator

from .errors import InputError, Interrupted

_hold_depth = 0
_received: int | None = None
"""The first SIGINT/SIGTERM of this command (None: none yet); kept until :func:`reset_signals`."""


def _unwinding() -> bool:
    """True while an Interrupted is on its way out: the code running now is an ``except``
    or ``finally`` block (or a ``with`` block's exit) that it set off, or one below it."""
    exc = sys.exc_info()[1]
    seen = 0
    while exc is not None and seen < 100:  # a chain of contexts; bounded, as it may loop
        if isinstance(exc, Interrupted):
            return True
        if exc.__cause__ is not None:  # raised *from* it: the Interrupted was turned into
            return False  # another exception (3.11's __set_name__), which is being swallowed
        exc, seen = exc.__context__, seen + 1
    return False


def on_signal(signum: int, frame) -> None:
    """Signal handler for SIGINT and SIGTERM (installed by ``cli.main``).

    Records the signal and raises Interrupted at once, or at the end of the current
    :func:`holding_signals` block. While an Interrupted is already unwinding the command
    (its cleanup is running), a further signal is only recorded: it must not cut that
    cleanup short. If the Interrupted was swallowed instead, a later signal raises again.
    """
    global _received
    if _received is None:
        _received = signum
    if _hold_depth or _unwinding():
        return
    raise Interrupted(_received)


def reset_signals() -> None:
    """Forgets an earlier interruption (``cli.main`` calls it on each start)."""
    global _received
    _received = None


def checkpoint() -> None:
    """A safe point: raises Interrupted if a signal has arrived and nothing is unwinding
    for it (a library swallowed its Interrupted). Outside a :func:`holding_signals` block
    this is where a swallowed signal comes back; inside one it raises too (the block is
    the caller's to leave)."""
    if _received is not None and not _unwinding():
        raise Interrupted(_received)


@contextlib.contextmanager
def holding_signals() -> Iterator[None]:
    """Holds back SIGINT/SIGTERM (as handled by :func:`on_signal`) until the block ends,
    then raises the one that arrived (unless an Interrupted is already unwinding)."""
    global _hold_depth
    _hold_depth += 1
    try:
        yield
    finally:
        _hold_depth -= 1
    if not _hold_depth:
        checkpoint()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"),
          (stat.S_ISSOCK, "a socket"))


def _special(path: Path) -> str | None:
    """What ``path`` is if it exists and is neither a regular file nor a folder, else None."""
    try:
        mode = os.stat(path).st_mode  # follows a symlink: /dev/stdout is a device
    except (FileNotFoundError, NotADirectoryError):
        return None
    for test, kind in _KINDS:
        if test(mode):
            return kind
    return None


def _never_replaced(path: Path) -> str | None:
    """Why an output must not replace what is at ``path`` (a device, FIFO or socket, or a
    symbolic link: replacing a link would not write where it points), else None."""
    kind = _special(path)
    if kind:
        return f"is {kind}, not a regular file; it is never replaced"
    if os.path.islink(path):
        return (f"is a symbolic link (to {os.readlink(path)!r}); it is never replaced: "
                "give the file it points to")
    return None


def _check_writable(folder: Path, path: Path, option: str) -> None:
    """Raises InputError unless a file can be created in ``folder``.

    Tried, not predicted: ``os.access`` says yes to root on a read-only mount or in /proc.
    The probe is an unnamed O_TMPFILE where the file system has it, else a hidden file
    removed at once.
    """
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise InputError(f"{option} {str(path)!r}: cannot write in {str(folder)!r} ({exc.strerror})") from None


def _check_parent(path: Path, option: str) -> None:
    """Raises InputError unless the folders above ``path`` exist or can be created there."""
    parent = Path(os.path.abspath(path)).parent
    while not os.path.lexists(parent):
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{option} {str(path)!r}: {str(parent)!r} is not a folder")
    _check_writable(parent, path, option)


SYSTEM_TREES = ("/dev", "/proc", "/sys")
"""Kernel file systems: root may create files there, but results never belong there."""


def _nonempty(path: str | os.PathLike, option: str) -> Path:
    """``path`` as a Path; refuses an empty path and one inside :data:`SYSTEM_TREES`, as
    written or where its links lead (an existing device is named by the callers' own
    checks): ``/dev/stdout`` redirected to a file resolves to that file, but is a link in
    /dev."""
    if not str(path).strip():
        raise InputError(f"{option}: empty path")
    path = Path(path)
    for where in (Path(os.path.abspath(path)), Path(os.path.realpath(path))):
        tree = next((t for t in SYSTEM_TREES if Path(t) in where.parents), None)
        if tree is not None and _special(path) is None:
            raise InputError(f"{option} {str(path)!r}: is under {tree}, not a place for results")
    return path


def check_out_file(path: str | os.PathLike, option: str = "--out") -> Path:
    """Checks, before any work, that a file can be written (or replaced) at ``path``.

    Args:
        path: the output file.
        option: how the message names it.

    Returns:
        ``path`` as a Path.

    Raises:
        InputError: an empty path, a folder, a device, FIFO or socket, a symbolic
            link, a place under /dev, /proc or /sys, or a place where no file can be
            created (inside a file, in a folder not writable).
    """
    path = _nonempty(path, option)
    if path.is_dir():
        raise InputError(f"{option} {str(path)!r} is a folder; give a file name")
    why = _never_replaced(path)
    if why:
        raise InputError(f"{option} {str(path)!r} {why}")
    _check_parent(path, option)
    return path


def check_out_dir(path: str | os.PathLike, option: str = "--out") -> Path:
    """Checks, before any work, that ``path`` is or can become a folder the outputs go into.

    Args:
        path: the output folder.
        option: how the message names it.

    Returns:
        ``path`` as a Path.

    Raises:
        InputError: an empty path, an existing file, device, FIFO or socket, a folder
            that is not writable, or a place where no folder can be created.
    """
    path = _nonempty(path, option)
    if path.is_dir():
        _check_writable(path, path, option)
        return path
    if os.path.lexists(path):
        raise InputError(f"{option} {str(path)!r} is {_special(path) or 'a file'}, not a folder")
    _check_parent(path, option)
    return path


def _make_folders(folder: Path) -> list[Path]:
    """Creates ``folder`` and the missing folders above it; returns those it made, deepest first."""
    made = []
    f = folder
    while not os.path.lexists(f):
        made.append(f)
        f = f.parent
    folder.mkdir(parents=True, exist_ok=True)
    return made


def _remove_folders(made: list[Path]) -> None:
    """Removes the folders :func:`_make_folders` made, where they are still empty."""
    for f in made:
        with contextlib.suppress(OSError):
            f.rmdir()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[Path]:
    """Yields the name of a hidden temporary file beside ``path``; it replaces ``path`` on success.

    For writers that open the file themselves (ffmpeg). The temporary file exists, empty,
    with the permissions ``open()`` would give; it is removed on any failure or interrupt.

    Raises:
        InputError: ``path`` is not a regular file or a place for one (:func:`check_out_file`).
    """
    path = check_out_file(path, "output")
    made: list[Path] = []
    tmp = None
    done = False
    try:
        with holding_signals():
            made = _make_folders(path.parent)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
        os.close(fd)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 would outlive the rename
        yield Path(tmp)
        with holding_signals():
            checkpoint()  # a signal whose Interrupted was swallowed: nothing is committed
            why = _never_replaced(path)  # the check again: something may have appeared meanwhile
            if why:
                raise InputError(f"output {str(path)!r} {why}")
            os.replace(tmp, path)
            done = True
    finally:
        if not done:
            with holding_signals():  # the cleanup is not cut short
                if tmp is not None:
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(tmp)
                _remove_folders(made)


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike, mode: str = "w") -> Iterator:
    """Opens a temporary file beside ``path``; it replaces ``path`` only on success.

    Raises:
        InputError: ``path`` is not a regular file or a place for one (:func:`check_out_file`).
    """
    with atomic_path(path) as tmp, open(tmp, mode) as fh:
        yield fh


@contextlib.contextmanager
def staged_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Yields an empty staging folder; its files are moved into ``path`` only on success.

    Existing files in ``path`` that the command does not write are left alone; a staged
    name that exists in ``path`` as something other than a regular file or folder (a
    device, FIFO, socket or symbolic link) makes the whole move fail before anything moves.

    Raises:
        InputError: ``path`` is not a folder or a place for one (:func:`check_out_dir`).
    """
    path = check_out_dir(path, "output folder")
    made: list[Path] = []
    stage = None
    done = False
    try:
        with holding_signals():
            made = _make_folders(path.resolve().parent)
            stage = Path(tempfile.mkdtemp(dir=path.resolve().parent, prefix=f".{path.name}.stage."))
        os.chmod(stage, 0o777 & ~_umask())
        yield stage
        made[:0] = _make_folders(path)
        items = sorted(stage.iterdir())
        for item in items:
            why = _never_replaced(path / item.name)
            if why:
                raise InputError(f"{str(path / item.name)!r} {why}")
        with holding_signals():  # all of the outputs or none of them
            checkpoint()  # a signal whose Interrupted was swallowed: nothing is committed
            for item in items:
                target = path / item.name
                if target.is_dir():
                    shutil.rmtree(target)
                os.replace(item, target)
        done = True
    finally:
        with holding_signals():  # the cleanup is not cut short
            if stage is not None:
                shutil.rmtree(stage, ignore_errors=True)
            if not done:
                _remove_folders(made)
