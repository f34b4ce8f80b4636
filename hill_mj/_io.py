"""Output files: checked before any work, written atomically, never over an input or each other.

Every file hill_mj writes goes through :func:`atomic_path` / :func:`atomic_open`: it is written to
a temporary file beside the target and renamed into place at the end, so a failure half-way (an
exception, a full disk, Ctrl-C, a kill) leaves the target as it was. Temporary files carry the
writer's process id; those of processes that no longer run (killed mid-write) are removed by the
next write to the same target.

A command with several outputs plans them with an :class:`OutputPlan` before it simulates
anything (each path's folder, extension, and that no two outputs and no output and input are the
same file, symlinks and hard links included) and writes them in one :meth:`OutputPlan.commit`
block: all of them appear, or none.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from pathlib import Path
from typing import IO, Iterable, Iterator

__all__ = ["OutputError", "OutputPlan", "check_writable", "atomic_path", "atomic_open", "describe_os_error",
           "remove_stale", "pid_alive"]


class OutputError(OSError):
    """An output file cannot be written where it was asked for."""


def check_writable(path: str | os.PathLike, what: str) -> Path:
    """Fail early, before any simulation, if ``path`` cannot be created; return it as a Path."""
    if str(path) == "":
        raise OutputError(f"the {what} path is empty: give a file name")
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise OutputError(f"cannot write the {what} to {str(path)!r}: it is a directory")
    if parent.exists() and not parent.is_dir():
        raise OutputError(f"cannot write the {what} to {str(path)!r}: {str(parent)!r} is a file, not a directory")
    if not parent.is_dir():
        raise OutputError(
            f"cannot write the {what} to {str(path)!r}: directory {str(parent)!r} does not exist"
        )
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(
            f"cannot write the {what} to {str(path)!r}: directory {str(parent)!r} is not writable"
        )
    if path.is_file() and not os.stat(path).st_mode & 0o222:  # the mode bits: root's os.access says yes
        raise OutputError(f"cannot write the {what} to {str(path)!r}: the file is read-only (its permissions "
                          f"say it is not to be changed); make it writable or choose another name")
    return path


def describe_os_error(exc: OSError) -> str:
    """One line for an OSError: what failed, on which file, and the system's reason."""
    if isinstance(exc, OutputError):
        return str(exc)
    reason = exc.strerror or str(exc)
    if exc.errno == errno.ENOSPC:
        reason = "no space left on the device (disk full)"
    elif exc.errno == errno.EDQUOT:
        reason = "disk quota exceeded"
    elif exc.errno == errno.EPIPE:
        reason = "the output stream was closed (broken pipe)"
    files = [f for f in (exc.filename, exc.filename2) if f]
    where = " ".join(repr(os.fsdecode(f)) for f in files)
    return f"{reason}{': ' + where if where else ''}"


def pid_alive(pid: int) -> bool:
    """Whether a process with this id runs (ours counts)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    except OSError:
        return False
    return True


def _owner_pid(name: str, prefix: str) -> int | None:
    """The process id in ``{prefix}{pid}-...``, or None if the name has none."""
    digits = name[len(prefix):].split("-", 1)[0]
    return int(digits) if digits.isdigit() else None


def remove_stale(folder: Path, prefix: str) -> list[Path]:
    """Remove ``folder/{prefix}{pid}-*`` files and folders whose process no longer runs; return them."""
    import shutil

    removed = []
    try:
        entries = list(folder.iterdir())
    except OSError:
        return removed
    for entry in entries:
        if not entry.name.startswith(prefix):
            continue
        pid = _owner_pid(entry.name, prefix)
        if pid is None or pid_alive(pid):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                entry.unlink()
        removed.append(entry)
    return removed


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _target(path: Path) -> Path:
    """The file a write to ``path`` replaces: a symlink's target (the link stays), else ``path``."""
    return path.resolve() if path.is_symlink() else path


def _is_stream(path: Path) -> bool:
    """An existing target that is not a regular file (``/dev/stdout``, a named pipe): written directly,
    as it cannot be replaced by a rename; so is anything under /dev or /proc (``/dev/stdout`` may be a
    link to a regular file, which is the caller's and not to be renamed over)."""
    if Path(path).absolute().parts[1:2] in (("dev",), ("proc",)):
        return True
    try:
        return not stat.S_ISREG(os.stat(path).st_mode)
    except OSError:  # does not exist (yet)
        return False


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, what: str = "file") -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); on success it is renamed to ``path``."""
    path = check_writable(path, what)
    if _is_stream(path):
        yield path
        return
    path = _target(path)
    prefix = f".{path.name}.tmp"
    remove_stale(path.parent, prefix)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f"{prefix}{os.getpid()}-", suffix=path.suffix)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes it private; give it normal permissions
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
            if not _is_stream(tmp):  # a pipe cannot be synced
                os.fsync(f.fileno())


def _same_file(a: Path, b: Path) -> bool:
    """Whether two paths name one file: equal once resolved (symlinks), or one inode (hard links)."""
    if a.resolve() == b.resolve():
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        return False


class OutputPlan:
    """The outputs of one command, checked together before any work, then written all or none.

    ``inputs`` are the files the command reads; no output may be one of them.

    >>> plan = OutputPlan(inputs=["data.csv"])          # doctest: +SKIP
    >>> out = plan.add("fit.json", "parameter file", suffixes=(".json",))
    >>> with plan.commit() as staged:                   # staged(out): where to write it now
    ...     save_params(params, staged(out))
    """

    def __init__(self, inputs: Iterable[str | os.PathLike] = ()):
        self.inputs = [(Path(p), "input") for p in inputs if p is not None and str(p) != ""]
        self.outputs: list[tuple[Path, str]] = []

    def add(self, path: str | os.PathLike | None, what: str, *, suffixes: tuple[str, ...] | None = None,
            allow_input: bool = False) -> Path | None:
        """Check one output (None: not asked for) and return it as a Path.

        ``suffixes``: the file extensions of the format written (case-insensitive); ``allow_input``
        lets it be the same file as an input (an in-place rewrite).
        """
        if path is None:
            return None
        path = check_writable(path, what)
        for other, other_what in self.outputs:
            if _same_file(path, other):
                raise OutputError(f"the {what} and the {other_what} are the same file ({str(path)!r}): "
                                  f"give them different names")
        if not allow_input:
            for other, _ in self.inputs:
                if _same_file(path, other):
                    raise OutputError(f"the {what} {str(path)!r} is the input file {str(other)!r}: writing it "
                                      f"would overwrite the input; give another name")
        if suffixes is not None and path.suffix.lower() not in suffixes and not _is_stream(path):
            allowed = " or ".join(repr(s) for s in suffixes)
            raise OutputError(f"the {what} {str(path)!r} must end in {allowed} (the format written), "
                              f"not {path.suffix or 'no extension'!r}")
        self.outputs.append((path, what))
        return path

    @contextlib.contextmanager
    def commit(self) -> Iterator:
        """Yield ``staged(path)``, a temporary path beside each planned output; when the block ends
        without error every output written there is renamed into place, else all are removed."""
        stack = contextlib.ExitStack()
        staged: dict[Path, Path] = {}
        final: list[tuple[Path, Path]] = []

        def stage(path: Path) -> Path:
            if path not in staged:
                if all(p != path for p, _ in self.outputs):
                    raise ValueError(f"{str(path)!r} is not a planned output")
                if _is_stream(path):
                    staged[path] = path
                    return path
                target = _target(path)
                prefix = f".{target.name}.tmp"
                remove_stale(target.parent, prefix)
                fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f"{prefix}{os.getpid()}-", suffix=target.suffix)
                os.close(fd)
                staged[path] = Path(tmp)
                final.append((Path(tmp), target))
                stack.callback(Path(tmp).unlink, missing_ok=True)
                os.chmod(tmp, 0o666 & ~_umask())
            return staged[path]

        with stack:
            yield stage
            for tmp, target in final:
                if tmp.stat().st_size == 0:
                    raise OutputError(f"{str(target)!r} came out empty; nothing was written")
            for tmp, target in final:  # all are complete: only renames are left
                os.replace(tmp, target)
