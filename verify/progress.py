"""A small progress bar on stderr for long work.

On a terminal it redraws one line; elsewhere (logs, CI) it prints a line at
each tenth of the work, so a long run still shows that it advances.
"""

from __future__ import annotations

import sys
import time

__all__ = ["Progress", "shown_for"]


def shown_for(args, stream=None) -> bool:
    """Return whether a command's progress is shown: on a terminal, elsewhere only with ``-v``; never with ``-q``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``verbose``, ``quiet``; missing ones count as not given).
    stream : file, optional
        Where the progress goes (default ``sys.stderr``).

    Examples
    --------
    >>> import argparse, io
    >>> [shown_for(argparse.Namespace(verbose=v, quiet=q), io.StringIO()) for v, q in ((0, False), (1, False), (1, True))]
    [False, True, False]
    """
    stream = sys.stderr if stream is None else stream
    tty = bool(getattr(stream, "isatty", lambda: False)())
    return (tty or getattr(args, "verbose", 0) >= 1) and not getattr(args, "quiet", False)


class Progress:
    """Context manager; call :meth:`update` with ``(done, total)``.

    With ``delay`` it stays silent for that many seconds, so a phase that ends sooner prints
    nothing (no noise beside a one-line error).

    Examples
    --------
    >>> import io
    >>> buf = io.StringIO()
    >>> with Progress("work", total=4, stream=buf) as p:
    ...     p.update(4, 4)
    >>> "work" in buf.getvalue()
    True
    """

    def __init__(self, label: str, *, total: int, stream=None, enabled: bool = True, delay: float = 0.0) -> None:
        self.label = label
        self.delay = float(delay)  # seconds of silence first: a phase shorter than this prints nothing
        self.total = max(int(total), 1)
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1
        self._t0 = time.monotonic()
        self._done = 0
        self._drawn = -1.0

    def __enter__(self) -> "Progress":
        """Return this progress display."""
        return self

    def update(self, done: int, total: int | None = None) -> None:
        """Record that ``done`` of ``total`` units are finished."""
        if total is not None:
            self.total = max(int(total), 1)
        self._done = int(done)
        if not self.enabled or time.monotonic() - self._t0 < self.delay:
            return
        frac = min(self._done / self.total, 1.0)
        elapsed = time.monotonic() - self._t0
        eta = f", ETA {elapsed * (1.0 - frac) / frac:.0f} s" if 0 < frac < 1 else ""
        if self.tty:
            if self._done < self.total and elapsed - self._drawn < 0.1:
                return  # at most ten redraws a second
            self._drawn = elapsed
            bar = "#" * int(30 * frac)
            self.stream.write(f"\r{self.label} [{bar:<30}] {self._done}/{self.total} ({elapsed:.0f} s{eta})\x1b[K")
            self.stream.flush()
        else:
            dec = int(10 * frac)
            if dec > self._last_decile:
                self._last_decile = dec
                self.stream.write(f"{self.label}: {self._done}/{self.total} ({elapsed:.1f} s{eta})\n")

    def __exit__(self, *exc) -> None:
        """End the progress line (a newline on a terminal)."""
        if self.enabled and self.tty and time.monotonic() - self._t0 >= self.delay:
            self.stream.write("\n")
            self.stream.flush()
