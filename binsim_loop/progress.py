"""A small progress bar on standard error (redrawn in place on a terminal, sparse otherwise)."""

from __future__ import annotations

import sys
import time

__all__ = ["ProgressBar"]


class ProgressBar:
    """``label [#####.....] k/n  elapsed, eta``, as a callable ``bar(k, n)``.

    On a terminal the line is redrawn in place; otherwise (a log file, CI) a line is written
    at every tenth of the way, so logs stay short.

    Parameters
    ----------
    label : str
    stream : file, optional
        Default standard error.
    width : int
        Characters of the bar.
    enabled : bool
        False: print nothing.
    """

    def __init__(self, label: str, stream=None, width: int = 30, enabled: bool = True):
        self.label, self.width, self.enabled = label, width, enabled
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = time.perf_counter()
        self._last_tenth = -1
        self._reused = 0

    def __call__(self, k: int, n: int, reused: int = 0) -> None:
        """Report that ``k`` of ``n`` items are done.

        ``k = 0`` means the work starts now (after any set-up); ``reused`` items were already
        done (a resumed batch): it says so, and the time estimate counts only new work.
        """
        if not self.enabled or n <= 0:
            return
        if k == 0:  # the work starts now (after any set-up): time the rest from here
            self.start = time.perf_counter()
            self._reused = reused
            if reused:
                self.stream.write(f"{self.label}: resuming: {reused} of {n} runs saved\n")
                self.stream.flush()
            return
        tenth = (10 * k) // n
        if not self.tty and tenth == self._last_tenth and k != n:
            return
        self._last_tenth = tenth
        elapsed = time.perf_counter() - self.start
        new = k - self._reused
        eta = elapsed / new * (n - k) if new > 0 else float("nan")
        filled = int(self.width * k / n)
        bar = "#" * filled + "." * (self.width - filled)
        line = f"{self.label} [{bar}] {k}/{n}  {elapsed:5.1f} s, {eta:4.1f} s left"
        if self.tty:
            self.stream.write("\r" + line + ("\n" if k == n else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
