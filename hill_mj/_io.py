"""Atomic output files: written to a temporary file beside the target, renamed into place at the end.

A failure half-way (an exception, a full disk, Ctrl-C) leaves the target as it was and no
temporary file behind.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import IO, Iterator

__all__ = ["OutputError", "check_writable", "atomic_path", "atomic_open"]


class OutputError(OSError):
    """An output file cannot be written where it was asked for."""


def check_writable(path: str | os.PathLike, what: str) -> Path:
    """Fail early, before any simulation, if ``path`` cannot be created; return it as a Path."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise OutputError(f"cannot write the {what} to {str(path)!r}: it is a directory")
    if not parent.is_dir():
        raise OutputError(
            f"cannot write the {what} to {str(path)!r}: directory {str(parent)!r} does not exist"
        )
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(
            f"cannot write the {what} to {str(path)!r}: directory {str(parent)!r} is not writable"
        )
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, what: str = "file") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed to ``path``."""
    path = check_writable(path, what)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes it private; give it normal permissions
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, what: str = "file", **open_kwargs) -> Iterator[IO]:
    """``open(path, "w")`` that only replaces ``path`` once the block finishes without error."""
    with atomic_path(path, what) as tmp:
        with open(tmp, "w", **open_kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
