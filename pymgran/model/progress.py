"""Progress for people: tqdm bars on a terminal, one status line every few seconds
in a log (stderr not a terminal), nothing with PYMGRAN_NO_PROGRESS set."""

from __future__ import annotations

import os
import sys
import time

from tqdm.auto import tqdm

#: wall time between two status lines in a log, s
LOG_EVERY_S = 5.0


def progress_enabled() -> bool:
    """False when PYMGRAN_NO_PROGRESS is set (tests, sweep workers)."""
    return not os.environ.get("PYMGRAN_NO_PROGRESS")


def progress_bar(total=None, desc="", unit="it", **kw):
    """A tqdm bar that is off when stderr is not a terminal or PYMGRAN_NO_PROGRESS is set."""
    disable = not progress_enabled() or not sys.stderr.isatty()
    return tqdm(total=total, desc=desc, unit=unit, disable=disable, leave=False, dynamic_ncols=True, **kw)


class LogTicker:
    """Writes a status line to stderr at most every ``every_s`` of wall time, and only
    when stderr is not a terminal (a terminal has the bar) and progress is on."""

    def __init__(self, every_s: float | None = None):
        self.every_s = LOG_EVERY_S if every_s is None else every_s
        self.on = progress_enabled() and not sys.stderr.isatty()
        self.t0 = self._last = time.perf_counter()
        self.lines = 0

    def due(self) -> bool:
        if not self.on:
            return False
        now = time.perf_counter()
        if now - self._last < self.every_s:
            return False
        self._last = now
        return True

    @property
    def wall_s(self) -> float:
        return time.perf_counter() - self.t0

    def write(self, line: str) -> None:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
        self.lines += 1
