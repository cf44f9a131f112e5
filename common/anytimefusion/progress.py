"""A small stderr progress bar for long commands (no dependencies, quiet when not a TTY)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """``with Progress(total, "simulate") as bar: ... bar.update()``.

    Draws ``label [#####.....] 12/223 3.4 s`` on stderr, redrawn at most ~10 times a second;
    when stderr is not a terminal it prints one line at 0 %, every 25 % and at the end.
    """

    def __init__(self, total: int, label: str = "", stream: TextIO | None = None, width: int = 30):
        self.total = max(int(total), 0)
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self.count = 0
        self.start = time.monotonic()
        self._last_draw = 0.0
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_quarter = -1

    def update(self, n: int = 1) -> None:
        self.count += n
        now = time.monotonic()
        if self._tty:
            if now - self._last_draw >= 0.1 or self.count >= self.total:
                self._draw(now)
                self._last_draw = now
        else:
            quarter = (4 * self.count) // self.total if self.total else 4
            if quarter != self._last_quarter:
                self._last_quarter = quarter
                self.stream.write(self._line(now) + "\n")
                self.stream.flush()

    def _line(self, now: float) -> str:
        frac = self.count / self.total if self.total else 1.0
        filled = int(round(frac * self.width))
        bar = "#" * filled + "." * (self.width - filled)
        return f"{self.label} [{bar}] {self.count}/{self.total} {now - self.start:.1f} s"

    def _draw(self, now: float) -> None:
        self.stream.write("\r" + self._line(now))
        self.stream.flush()

    def close(self) -> None:
        if self._tty:
            self._draw(time.monotonic())
            self.stream.write("\n")
            self.stream.flush()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
