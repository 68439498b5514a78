"""How the ``potnav`` command reports a failure: one line on stderr and an exit code, never a traceback.

Bad input (:class:`~potnav.errors.PotnavError`, an ``OSError``, input nested too deeply or too
large) is ``potnav: error: ...`` and exit 2; any other exception is ``potnav: internal error:
...`` naming a log file with the traceback, and exit 1.
"""

from __future__ import annotations

import os
import shlex
import sys
import tempfile
import time
import traceback
from pathlib import Path

from potnav.errors import PotnavError

__all__ = ["crash_log", "one_line", "report_failure"]


def one_line(text) -> str:
    r"""Return ``text`` on one line (newlines become ``"; "``).

    Parameters
    ----------
    text : object
        A message (converted with ``str``).

    Returns
    -------
    str
        Its non-blank lines, stripped and joined by ``"; "``; ``"(no message)"`` when there is none.

    Examples
    --------
    >>> one_line("bad input\n  line 2\n")
    'bad input; line 2'
    """
    return "; ".join(part.strip() for part in str(text).splitlines() if part.strip()) or "(no message)"


def crash_log(exc: BaseException, argv) -> str | None:
    """Write the traceback of ``exc`` to a new log file in the temporary folder.

    Parameters
    ----------
    exc : BaseException
        The exception, with its traceback.
    argv : list of str
        The command line (without the program name), written at the top of the log.

    Returns
    -------
    str or None
        The log file's path, or ``None`` if it could not be written.
    """
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = Path(tempfile.gettempdir()) / f"potnav-crash-{stamp}-{os.getpid()}.log"
    text = (f"potnav {shlex.join(argv)}\npython {sys.version.split()[0]}\n\n"
            + "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))
    try:
        path.write_text(text, encoding="utf-8")
    except OSError:
        return None
    return str(path)


def _os_error(exc: OSError) -> str:
    where = exc.filename if exc.filename is not None else ""
    return one_line(f"{exc.strerror or exc}: {where}".rstrip(": "))


def report_failure(exc: Exception, argv) -> int:
    """Print the one line about ``exc`` on stderr; return the exit code.

    Parameters
    ----------
    exc : Exception
        What a command raised.
    argv : list of str
        The command line (without the program name), for the crash log.

    Returns
    -------
    int
        2 for bad input, 1 for an internal error (its traceback in a log file).
    """
    if isinstance(exc, PotnavError):
        message = one_line(exc)
    elif isinstance(exc, OSError):
        message = _os_error(exc)
    elif isinstance(exc, RecursionError):
        message = "input nested too deeply to process (recursion limit)"
    elif isinstance(exc, MemoryError):
        message = "input too large to process (out of memory)"
    else:  # the last resort: one line, the traceback in a log file
        log_path = crash_log(exc, argv)
        where = f"; traceback in {log_path}" if log_path else ""
        print(f"potnav: internal error: {type(exc).__name__}: {one_line(exc)}{where}", file=sys.stderr)
        return 1
    print(f"potnav: error: {message}", file=sys.stderr)
    return 2
