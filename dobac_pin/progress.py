"""A dependency-free progress bar on standard error."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """``bar(done, total)`` redraws one line; quiet when disabled."""

    def __init__(self, label: str, enabled: bool = True, stream=None, width: int = 30) -> None:
        self.label = label
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.width = width
        self.start = time.perf_counter()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last_decile = -1

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        frac = done / total if total else 1.0
        elapsed = time.perf_counter() - self.start
        if self.tty:
            fill = int(self.width * frac)
            bar = "#" * fill + "-" * (self.width - fill)
            end = "\n" if done >= total else ""
            self.stream.write(
                f"\r{self.label:<24} [{bar}] {100 * frac:5.1f}% {elapsed:6.1f} s{end}"
            )
        else:  # a log file: one line per 10 %
            decile = int(10 * frac)
            if decile == self._last_decile:
                return
            self._last_decile = decile
            self.stream.write(f"{self.label}: {100 * frac:.0f}% ({elapsed:.1f} s)\n")
        self.stream.flush()
