r"""Worker processes for per-cell work: how many, and that none outlives its parent.

:func:`process_pool` is the one process pool of :mod:`verify` (``potnav certify`` and
``potnav kbounds`` run their per-cell checks through it). It

* starts :func:`worker_count` workers: never more than there are tasks or CPUs
  (``--jobs 10000`` on a 2-cell map starts at most 2);
* starts them at once, with a Ctrl-C deferred while it forks them (Python swallows a
  KeyboardInterrupt raised in its at-fork hooks, and the run would go on);
* runs :func:`init_worker` in every worker: SIGINT is ignored (the parent handles Ctrl-C
  and cancels the queued tasks), on Linux the kernel sends SIGKILL to the worker when its
  parent dies (``prctl(PR_SET_PDEATHSIG)``), and everywhere a daemon watchdog thread ends
  the worker once its parent has gone (its parent pid changed or the starting process no
  longer exists) -- however the parent ends, ``kill -9`` included;
* on any exception in the ``with`` body (``KeyboardInterrupt`` included) cancels the
  queued tasks (``cancel_futures=True``), terminates its workers and re-raises.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed

from potnav.errors import InputError

__all__ = ["WATCHDOG_INTERVAL", "InlineExecutor", "cell_executor", "completed", "init_worker", "process_pool", "shared",
           "worker_count"]

log = logging.getLogger(__name__)

#: Seconds between two looks of a worker's watchdog at its parent.
WATCHDOG_INTERVAL = 0.25

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def worker_count(jobs: int | None, tasks: int, *, cpus: int | None = None) -> int:
    r"""Return the number of worker processes for ``tasks`` tasks when ``jobs`` were asked for.

    ``min(jobs, tasks, cpus)`` and at least 1; ``jobs=None`` asks for one a CPU. More
    workers than tasks would idle, more than CPUs would only compete for them. A request
    that is capped is logged at INFO.

    Parameters
    ----------
    jobs : int or None
        Requested workers, ``>= 1``; None for one a CPU.
    tasks : int
        Number of tasks (cells), ``>= 0``.
    cpus : int, optional, keyword-only
        CPUs available (default ``os.cpu_count()``, 1 if unknown).

    Returns
    -------
    int

    Raises
    ------
    InputError
        ``jobs < 1`` or ``tasks < 0``.

    Examples
    --------
    >>> worker_count(10000, 2, cpus=8), worker_count(3, 50, cpus=8), worker_count(None, 50, cpus=8)
    (2, 3, 8)
    >>> worker_count(4, 0, cpus=8)
    1
    """
    if jobs is not None and (isinstance(jobs, bool) or int(jobs) != jobs or jobs < 1):
        raise InputError(f"the number of worker processes must be an integer >= 1, got {jobs!r}")
    if tasks < 0:
        raise InputError(f"the number of tasks must be >= 0, got {tasks}")
    cpus = max(int(cpus if cpus is not None else (os.cpu_count() or 1)), 1)
    wanted = cpus if jobs is None else int(jobs)
    n = max(min(wanted, tasks, cpus), 1)
    if jobs is not None and n < wanted:
        log.info("%d worker processes asked for, starting %d (%d tasks, %d CPUs)", wanted, n, tasks, cpus)
    return n


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else (a reused pid)
        return True
    return True


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent dies; nothing elsewhere."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # no libc or no prctl: the watchdog still works
        pass


def _watch(parent: int, origin: int, interval: float) -> None:
    while os.getppid() == parent and _alive(origin):
        time.sleep(interval)
    os._exit(1)


_SHARED: list = [None]  # what the pool's parent gave its workers (process_pool(shared=...))


def shared() -> object:
    """Return the object the pool's parent shares with this worker (:func:`process_pool`'s ``shared``), else None.

    Examples
    --------
    >>> shared() is None  # not a worker of a pool given one
    True
    """
    return _SHARED[0]


def init_worker(origin: int, interval: float = WATCHDOG_INTERVAL, data=None) -> None:
    r"""Pool initializer: make this worker ignore SIGINT and end with its parent.

    Parameters
    ----------
    origin : int
        Pid of the process that started the pool; the worker exits once it is gone,
        even if the worker's own parent is another process (a fork server).
    interval : float
        Seconds between the watchdog's looks at the parent.
    data : object, optional
        What :func:`shared` returns in this worker (forked workers inherit it: no pickling).
    """
    _SHARED[0] = data
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    parent = os.getppid()
    if not _alive(origin):  # the parent died before the guard was in place
        os._exit(1)
    threading.Thread(target=_watch, args=(parent, origin, interval), name="parent-watchdog", daemon=True).start()


def _ready() -> None:
    """Run the no-op task that makes a pool start its workers."""


def _start_workers(pool: ProcessPoolExecutor) -> None:
    """Start the workers now (the first task forks them all), with Ctrl-C deferred until they run.

    A SIGINT that arrives while ``os.fork()`` runs Python's at-fork hooks is swallowed there
    ("Exception ignored in ..."), and the run would go on as if nothing had happened; in a
    child forked before :func:`init_worker` ignores SIGINT it would print a traceback. So
    SIGINT only sets a flag meanwhile (parent and children inherit that handler), and is
    raised again once the forks are done.
    """
    if threading.current_thread() is not threading.main_thread():
        pool.submit(_ready)
        return
    interrupted = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: interrupted.append(signum))
    try:
        pool.submit(_ready)
    finally:
        signal.signal(signal.SIGINT, previous)
    if interrupted:
        signal.raise_signal(signal.SIGINT)


@contextlib.contextmanager
def process_pool(jobs: int | None, tasks: int, *, data=None) -> Iterator[ProcessPoolExecutor]:
    r"""Yield a process pool of :func:`worker_count` guarded workers (see the module docstring).

    Parameters
    ----------
    jobs : int or None
        Requested workers (None: one a CPU).
    tasks : int
        Number of tasks that will be submitted.
    data : object, optional, keyword-only
        Given to every worker once, as it starts (:func:`shared`): forked workers inherit it,
        where tasks carrying it would pickle it again and again.

    Yields
    ------
    concurrent.futures.ProcessPoolExecutor
    """
    before = set(multiprocessing.active_children())
    pool = ProcessPoolExecutor(max_workers=worker_count(jobs, tasks), initializer=init_worker,
                               initargs=(os.getpid(), WATCHDOG_INTERVAL, data))
    try:
        _start_workers(pool)
        yield pool
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        for process in set(multiprocessing.active_children()) - before:
            process.terminate()
        raise
    pool.shutdown(wait=True)


class _Deferred(Future):
    """A future that runs its task in this process when its result is first asked for."""

    def __init__(self, fn, args, kwargs) -> None:
        super().__init__()
        self._task = (fn, args, kwargs)

    def result(self, timeout=None):
        """Run the task now unless it has run; return its result (or raise its exception)."""
        if self._task is not None and self.set_running_or_notify_cancel():
            fn, args, kwargs = self._task
            try:
                self.set_result(fn(*args, **kwargs))
            except Exception as exc:  # raised by result() below, as a pool's future would
                self.set_exception(exc)
        self._task = None
        return super().result(timeout)


class InlineExecutor(Executor):
    """An executor that runs each task in this process, when its result is asked for (no pickling, no worker).

    Results are asked for in order, so a progress display after each one advances as the work does.

    Examples
    --------
    >>> InlineExecutor().submit(sorted, [3, 1, 2]).result()  # one argument, as run_cell_chunk takes
    [1, 2, 3]
    """

    def submit(self, fn, task) -> Future:
        """Return a future of ``fn(task)``, run on its first ``result()``.

        Parameters
        ----------
        fn : callable
            The work, one argument (:func:`verify.certify.cells.run_cell_chunk`).
        task : object
            Its argument (a chunk of cell tasks).
        """
        return _Deferred(fn, (task,), {})


def completed(futures: list) -> Iterator[Future]:
    """Yield ``futures`` as they finish; those of an :class:`InlineExecutor` in order, each run when reached.

    :func:`concurrent.futures.as_completed` would wait forever on an in-process future, which
    runs only when its result is asked for.

    Parameters
    ----------
    futures : list of concurrent.futures.Future
        Submitted tasks, of one executor.

    Examples
    --------
    >>> ex = InlineExecutor()
    >>> [f.result() for f in completed([ex.submit(len, "ab"), ex.submit(len, "abc")])]
    [2, 3]
    """
    if all(isinstance(f, _Deferred) for f in futures):
        yield from futures
    else:
        yield from as_completed(futures)


@contextlib.contextmanager
def cell_executor(executor: Executor | None, jobs: int | None, tasks: int, *, data=None) -> Iterator[Executor]:
    r"""Yield ``executor`` when given; else this process for one worker, else a :func:`process_pool`.

    Parameters
    ----------
    executor : concurrent.futures.Executor or None
        An executor of the caller's (a ``dask.distributed`` client's included), used as is.
    jobs : int or None
        Requested workers (None: one a CPU), :func:`worker_count`.
    tasks : int
        Number of tasks (cells).
    data : object, optional, keyword-only
        Given once to each worker of the process pool (:func:`process_pool`); not to another
        executor.

    Yields
    ------
    concurrent.futures.Executor
        One worker runs :class:`InlineExecutor`: a single worker process would only add the
        pickling and the start-up to the same CPU time.
    """
    if executor is not None:
        yield executor
        return
    n = worker_count(jobs, tasks)
    if n == 1:
        yield InlineExecutor()
    else:
        with process_pool(n, tasks, data=data) as pool:  # n, not jobs: the cap is logged once
            yield pool
