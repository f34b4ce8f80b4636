"""Progress of long runs on a stream, with the time left: in place on a terminal, plain lines in a log.

On a terminal each update rewrites one line (``\\r`` and erase-to-end). On anything else (a pipe,
a file, a CI log) nothing is rewritten: a task prints a line when it starts, at most one line per
:data:`LOG_EVERY_S` seconds while it runs, and one when it ends, so logs stay readable.
"""

from __future__ import annotations

import time
from typing import Callable, TextIO

__all__ = ["Progress", "LOG_EVERY_S", "TTY_EVERY_S", "format_duration"]

#: Off a terminal, the shortest time between two progress lines of one task, s.
LOG_EVERY_S = 5.0
#: On a terminal, the shortest time between two rewrites of the line, s.
TTY_EVERY_S = 0.2


def format_duration(seconds: float) -> str:
    """``42 s``, ``3.5 min``, ``2.1 h``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


class Progress:
    """Progress lines for tasks made of ``n`` similar items, with an estimate of the time left.

    Args:
        stream: where to write (the command's output stream).
        quiet: write nothing.
        clock: seconds, monotonic (a parameter so that tests can drive it).
    """

    def __init__(self, stream: TextIO, quiet: bool, *, clock: Callable[[], float] = time.perf_counter):
        self.stream, self.quiet, self.clock = stream, quiet, clock
        self.tty = bool(getattr(stream, "isatty", None) and stream.isatty())
        self._started: dict[str, float] = {}
        self._last_line: dict[str, float] = {}

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()

    def start(self, label: str, detail: str = "") -> float:
        """A task begins (``detail``: e.g. its estimated size); returns its start time."""
        now = self.clock()
        self._started[label] = self._last_line[label] = now
        if not self.quiet:
            self._write(f"{label}{' (' + detail + ')' if detail else ''} …" + ("" if self.tty else "\n"))
        return now

    def update(self, label: str, i: int, n: int, detail: str = "") -> None:
        """Item ``i`` (0-based) of ``n`` begins; the time left is extrapolated from the items done."""
        if self.quiet:
            return
        now = self.clock()
        started = self._started.setdefault(label, now)
        left = f", about {format_duration((now - started) / i * (n - i))} left" if i > 0 else ""
        text = f"{label}: {i + 1}/{n}{' ' + detail if detail else ''}{left}"
        if self.tty:
            self._write(f"\r{text}\033[K")
        elif now - self._last_line.get(label, started) >= LOG_EVERY_S:
            self._last_line[label] = now
            self._write(f"  {text}\n")

    def advance(self, label: str, done: float, total: float, unit: str = "s simulated") -> None:
        """``done`` of ``total`` (e.g. simulated seconds) so far; the time left is extrapolated."""
        if self.quiet or done <= 0:
            return
        now = self.clock()
        started = self._started.setdefault(label, now)
        every = TTY_EVERY_S if self.tty else LOG_EVERY_S
        if now - self._last_line.get(label, started) < every:
            return
        self._last_line[label] = now
        left = max(total - done, 0.0) * (now - started) / done
        text = f"{label}: {done:.4g} of {total:.4g} {unit}, about {format_duration(left)} left"
        self._write(f"\r{text}\033[K" if self.tty else f"  {text}\n")

    def done(self, label: str, started: float, detail: str = "") -> None:
        """A task ended."""
        if not self.quiet:
            line = f"{label}: done in {self.clock() - started:.1f} s{(' — ' + detail) if detail else ''}"
            self._write(("\r" + line + "\033[K\n") if self.tty else f"  {line}\n")
