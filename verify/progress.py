"""Progress on stderr for long work: one bar (:class:`Progress`) or a run of named phases (:class:`Phases`).

On a terminal a bar redraws one line with the elapsed time and an ETA; elsewhere (logs, CI)
it prints a line at each tenth of the work, so a long run still shows that it advances.
:class:`Phases` gives every phase its own bar whose clock starts when the phase does, and
is quiet when not on a terminal unless asked (``potnav certify -v``).
"""

from __future__ import annotations

import sys
import time

__all__ = ["Phases", "Progress", "eta_text", "shown_for"]


def eta_text(elapsed: float, done: int, total: int) -> str:
    """Return ``"12.3 s, ETA 4.5 s"``: the elapsed seconds and, once some work is done, the time left at that rate.

    Parameters
    ----------
    elapsed : float
        Seconds since the phase began.
    done, total : int
        Units finished and in all.

    Examples
    --------
    >>> eta_text(10.0, 5, 20), eta_text(1.0, 0, 3), eta_text(2.0, 3, 3)
    ('10.0 s, ETA 30.0 s', '1.0 s', '2.0 s')
    """
    if 0 < done < total:
        return f"{elapsed:.1f} s, ETA {elapsed * (total - done) / done:.1f} s"
    return f"{elapsed:.1f} s"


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
    nothing (no noise beside a one-line error).  The clock starts when the bar is made.

    Parameters
    ----------
    label : str
        What is counted, printed before the bar.
    total : int, keyword-only
        The number of units (at least 1 is used).
    stream : file-like, keyword-only, optional
        Where the bar goes (default: ``sys.stderr``).
    enabled : bool, keyword-only, optional
        Draw the bar at all (default True).
    delay : float, keyword-only, optional
        Seconds of silence first: a run shorter than this prints nothing (default 0).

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
        self._shown = False

    def __enter__(self) -> "Progress":
        """Return this progress display."""
        return self

    def update(self, done: int, total: int | None = None) -> None:
        """Record that ``done`` of ``total`` units are finished.

        Parameters
        ----------
        done : int
            Units finished so far.
        total : int, optional
            A new total (default: keep the current one).
        """
        if total is not None:
            self.total = max(int(total), 1)
        self._done = int(done)
        elapsed = time.monotonic() - self._t0
        if not self.enabled or elapsed < self.delay:
            return
        frac = min(self._done / self.total, 1.0)
        if self.tty:
            if self._done < self.total and elapsed - self._drawn < 0.1:
                return  # at most ten redraws a second
            self._drawn = elapsed
            bar = "#" * int(30 * frac)
            self.stream.write(f"\r{self.label} [{bar:<30}] {self._done}/{self.total} "
                              f"({eta_text(elapsed, self._done, self.total)})\033[K")
            self.stream.flush()
            self._shown = True
        else:
            dec = int(10 * frac)
            if dec > self._last_decile:
                self._last_decile = dec
                self.stream.write(f"{self.label}: {self._done}/{self.total} "
                                  f"({eta_text(elapsed, self._done, self.total)})\n")

    def close(self) -> None:
        """End the progress line (a newline on a terminal, once something was drawn)."""
        if self._shown:
            self.stream.write("\n")
            self.stream.flush()
            self._shown = False

    def __exit__(self, *exc) -> None:
        """End the progress line (:meth:`close`)."""
        self.close()


class Phases:
    """Progress over the named phases of one run; call it at each phase's start.

    ``phases(name, total)`` ends the previous phase's bar and starts a :class:`Progress`
    for ``name`` (its clock starts now) and returns its ``update(done, total)``.  Silent
    when ``enabled`` is false, and when the stream is not a terminal unless ``verbose``.

    Parameters
    ----------
    stream : file-like, optional, keyword-only
        Where to write (default stderr).
    enabled : bool, keyword-only
        False: silent (``--quiet``).
    verbose : bool, keyword-only
        Also show the phases when ``stream`` is not a terminal (``-v``).

    Examples
    --------
    >>> import io
    >>> buf = io.StringIO()
    >>> with Phases(stream=buf, verbose=True) as phase:
    ...     phase("load")(1, 1)
    ...     update = phase("cells", 2)
    ...     update(2, 2)
    >>> [line.split(" (")[0] for line in buf.getvalue().splitlines()]
    ['load: 0/1', 'load: 1/1', 'cells: 0/2', 'cells: 2/2']
    """

    def __init__(self, *, stream=None, enabled: bool = True, verbose: bool = False) -> None:
        self.stream = sys.stderr if stream is None else stream
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = bool(enabled and (tty or verbose))
        self.names: list[str] = []
        self._bar: Progress | None = None

    def __call__(self, name: str, total: int = 1):
        """Start phase ``name`` of ``total`` units; return its ``update(done, total=None)``."""
        self.close()
        self.names.append(name)
        self._bar = Progress(name, total=total, stream=self.stream, enabled=self.enabled)
        self._bar.update(0)
        return self._bar.update

    def close(self) -> None:
        """End the current phase's bar."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> "Phases":
        """Return this display."""
        return self

    def __exit__(self, *exc) -> None:
        """End the last phase's bar."""
        self.close()
