"""A progress bar on standard error: tqdm on a terminal, one line per run in a log."""

from __future__ import annotations

import os
import sys
import time

from tqdm import tqdm


class _Bar(tqdm):
    """tqdm without its monitor thread (a bar redrawn by its own calls needs none, and a
    process without other threads can fork its runs: dobac_pin._parallel)."""

    monitor_interval = 0


class ProgressBar:
    """``bar(done, total)`` reports progress; nothing at all when disabled.

    On a terminal (``stream.isatty()``) tqdm draws the bar in place (carriage returns)
    and leaves it at 100 % when ``done`` reaches ``total`` (a first call with ``done > 0``,
    a resumed sweep, starts the bar there: its rate counts only what this process does).
    Elsewhere (a log file, a pipe) nothing is written until the end, then one line:
    ``label: total/total in T s``; a run that stops early (a divergence) writes nothing,
    its error says the rest.
    ``width`` is the bar's length in characters (less on a narrow terminal).
    """

    def __init__(self, label: str, enabled: bool = True, stream=None, width: int = 30) -> None:
        self.label = label
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.start = time.perf_counter()
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())
        self._bar: _Bar | None = None
        self._closed = False

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled or self._closed:
            return
        if self.tty:
            if self._bar is None:
                size = _terminal_size(self.stream)
                # the bar shrinks (to 10) before the counts and the rate do on a narrow terminal
                bar = max(10, min(self.width, size["ncols"] - len(self.label) - 55))
                self._bar = _Bar(
                    total=total,
                    initial=done,
                    desc=self.label,
                    file=self.stream,
                    leave=True,
                    bar_format=f"{{l_bar}}{{bar:{bar}}}{{r_bar}}",
                    mininterval=0.1,
                    **size,
                )
            self._bar.total = total
            self._bar.update(done - self._bar.n)
        if done >= total:
            self.close(total)

    def close(self, total: int | None = None) -> None:
        """End the bar (the in-place bar keeps its last state; a log gets its one line)."""
        if self._closed or not self.enabled:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.close()
        elif total is not None:
            elapsed = time.perf_counter() - self.start
            self.stream.write(f"{self.label}: {total}/{total} in {elapsed:.1f} s\n")
            self.stream.flush()


def _terminal_size(stream) -> dict[str, int]:
    """tqdm's ncols and nrows: the terminal's, or 80 x 24 where it reports none (a bare
    pty says 0 x 0, and tqdm would then draw nothing at all)."""
    try:
        size = os.get_terminal_size(stream.fileno())
    except (AttributeError, OSError, ValueError):
        return {"ncols": 80, "nrows": 24}
    return {"ncols": size.columns or 80, "nrows": size.lines or 24}
