"""The sweep's progress on stderr: runs done, failed and left, and the time to go.

On a terminal one line is redrawn in place; elsewhere (a log file, CI) a plain line is printed
for each failure and at most every ``every`` seconds otherwise.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


def _duration(seconds: float) -> str:
    s = int(round(seconds))
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"


class Progress:
    """``total`` runs to do in this session (``skipped`` were already in the table)."""

    def __init__(
        self,
        total: int,
        skipped: int = 0,
        stream: TextIO | None = None,
        every: float = 10.0,
        width: int = 24,
    ):
        self.total = total
        self.skipped = skipped
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.every = every
        self.width = width
        self.ok = 0
        self.failed = 0
        self.t0 = time.perf_counter()
        self._last_print = -float("inf")

    @property
    def finished(self) -> int:
        return self.ok + self.failed

    @property
    def left(self) -> int:
        return self.total - self.finished

    def eta(self) -> float | None:
        """Seconds to go at this session's rate (None before the first run has finished)."""
        if not self.finished:
            return None
        return (time.perf_counter() - self.t0) / self.finished * self.left

    def line(self) -> str:
        eta = self.eta()
        text = (
            f"{self.ok} done, {self.failed} failed, {self.left} left"
            f", ETA {'?' if eta is None else _duration(eta)}"
        )
        if self.skipped:
            text += f" ({self.skipped} already in the table)"
        if self.tty:
            filled = int(self.width * self.finished / self.total) if self.total else self.width
            return f"sweep [{'#' * filled}{'.' * (self.width - filled)}] {text}"
        return f"sweep: {text}"

    def start(self) -> None:
        self._show(force=True)

    def update(self, ok: bool, error: str | None = None, label: str = "") -> None:
        if ok:
            self.ok += 1
        else:
            self.failed += 1
            if self.tty:
                self.stream.write("\r\033[K")
            self.stream.write(f"sweep: failed {label}: {error}\n")
        self._show(force=not ok or self.left == 0)

    def _show(self, force: bool = False) -> None:
        now = time.perf_counter()
        if self.tty:
            self.stream.write("\r\033[K" + self.line())
        elif force or now - self._last_print >= self.every:
            self.stream.write(self.line() + "\n")
        else:
            return
        self._last_print = now
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
