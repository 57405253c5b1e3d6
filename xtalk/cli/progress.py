"""The progress bar of long commands, one line on stderr."""

from __future__ import annotations

import sys

__all__ = ["Progress"]


class Progress:
    """A one-line progress bar on stderr (CLI only); silent when disabled.

    ``enabled=None``: only when stderr is a terminal (a bar in a log file or a pipe is noise).
    The remaining time is shown once a first step has finished in this run (before that there is
    no rate to extrapolate).
    """

    def __init__(self, label: str, unit: str, enabled: bool | None = None) -> None:
        import time

        self.label, self.unit = label, unit
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.start = time.perf_counter()
        self.first: int | None = None
        self.shown = False
        self.width = 0

    def __call__(self, done: int, total: int) -> None:
        """Show ``done`` of ``total`` steps."""
        import time

        if not self.enabled:
            return
        if self.first is None:
            self.first = done  # resumed chunks do not count towards the rate
        elapsed = time.perf_counter() - self.start
        fresh = done - self.first
        eta = f", ETA {(total - done) * elapsed / fresh:.1f} s" if fresh > 0 else ""
        width = 30
        filled = int(width * done / max(total, 1))
        bar = "#" * filled + "-" * (width - filled)
        line = (
            f"{self.label} [{bar}] {100 * done / max(total, 1):5.1f}% {done}/{total} {self.unit}, {elapsed:.1f} s{eta}"
        )
        self.width = max(self.width, len(line))
        sys.stderr.write("\r" + line.ljust(self.width))  # spaces cover the rest of a longer previous line
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        """End the line, if a bar was shown."""
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()
