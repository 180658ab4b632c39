"""Safe output files: atomic replacement, no following of symlinks, an exclusive folder lock.

Every output of a command is written to a hidden temporary name in its own folder and moved
into place with ``os.replace`` once complete, so a reader (or a retry) sees the old file or
the whole new one, never a torn one; ``os.replace`` swaps a symlink itself, never its target,
and temporary files are opened with ``O_EXCL | O_NOFOLLOW``.
"""
from __future__ import annotations

import errno
import os
from contextlib import contextmanager
from pathlib import Path

LOCK_NAME = ".usv-mj.lock"
_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)


class FolderBusy(OSError):
    """Another process holds the output folder's lock."""


def temp_name(path: str | os.PathLike, tag: str = "tmp") -> Path:
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}.{tag}")


def open_new(path: str | os.PathLike) -> int:
    """A file descriptor of a new file ``path`` (``O_EXCL | O_NOFOLLOW``): fails if anything,
    a symlink included, is already there."""
    return os.open(path, _FLAGS, 0o644)


def write_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file and ``os.replace``; on any error the
    temporary file is removed and ``path`` is untouched."""
    tmp = temp_name(path)
    try:
        fd = open_new(tmp)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        discard(tmp)
        raise


@contextmanager
def replacing(path: str | os.PathLike, tag: str = "tmp"):
    """``with replacing(p) as tmp:`` write ``tmp`` (a path ending in ``tag``); it replaces ``p``
    on success and is removed on failure."""
    tmp = temp_name(path, tag)
    discard(tmp)
    try:
        yield tmp
        if not tmp.exists():
            raise OSError(errno.ENOENT, "the writer produced no file", str(path))
        os.replace(tmp, path)
    except BaseException:
        discard(tmp)
        raise


def discard(path: str | os.PathLike) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


def lock_folder(folder: str | os.PathLike) -> int:
    """Take ``folder``'s exclusive lock (held until the process exits or the fd is closed);
    raises :class:`FolderBusy` at once if another process holds it."""
    import fcntl
    path = Path(folder) / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0), 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise FolderBusy(errno.EBUSY, "another usv-mj command is writing into this folder", str(folder)) from None
    return fd
