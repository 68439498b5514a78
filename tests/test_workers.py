"""The per-cell process pool: at most min(tasks, CPUs) workers, none outliving its parent."""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from potnav.errors import InputError
from potnav.meshio import Mesh, write_mesh
from verify.certify.driver import certify
from verify.workers import process_pool, worker_count

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(("jobs", "tasks", "cpus", "expected"),
                         [(10000, 2, 2, 2), (10000, 2, 64, 2), (5000, 40, 2, 2), (3, 40, 8, 3), (None, 40, 8, 8),
                          (None, 1, 8, 1), (1, 0, 8, 1), (2, 2, 2, 2)])
def test_worker_count(jobs, tasks, cpus, expected):
    assert worker_count(jobs, tasks, cpus=cpus) == expected


def test_worker_count_logs_when_capped(caplog):
    with caplog.at_level(logging.INFO, logger="verify.workers"):
        worker_count(10000, 2, cpus=4)
        worker_count(2, 10, cpus=4)
    assert [r.getMessage() for r in caplog.records] == [
        "10000 worker processes asked for, starting 2 (2 tasks, 4 CPUs)"]


@pytest.mark.parametrize("jobs", [0, -3, 1.5, True])
def test_worker_count_rejects(jobs):
    with pytest.raises(InputError):
        worker_count(jobs, 4)


def test_certify_with_huge_jobs_starts_few_workers(tmp_path, caplog):
    mesh = tmp_path / "two.mesh"
    write_mesh(mesh, Mesh.from_cells([[[0, 0], [1, 0], [1, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]]]))
    seen = []

    def progress(done, total):
        seen.append(len(multiprocessing.active_children()))

    with caplog.at_level(logging.INFO, logger="verify.workers"):
        doc = certify(mesh, goal=(1.5, 0.5), jobs=10000, progress=progress)
    assert len(doc["cells"]) == 2 and seen
    assert 1 <= max(seen) <= min(2, os.cpu_count() or 1)
    expected = worker_count(10000, 2)
    assert f"10000 worker processes asked for, starting {expected} (2 tasks" in caplog.text


def _state(pid: int) -> str | None:
    """Process state letter from /proc, or None if the process is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[0]


def _children(pid: int) -> set[int]:
    found = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            found |= {int(c) for c in (task / "children").read_text().split()}
        except OSError:
            pass
    return found


def _running_with(marker: str) -> set[int]:
    """Live processes whose command line contains ``marker`` (forked workers share their parent's)."""
    found = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes().decode(errors="replace")
            except OSError:
                continue
            if marker in cmdline and _state(int(entry.name)) not in (None, "Z"):
                found.add(int(entry.name))
    return found


def _wait_for_workers(parent) -> set[int]:
    """The worker pids of ``parent``, once it has any (120 s at most)."""
    workers: set[int] = set()
    deadline = time.monotonic() + 120
    while not workers and parent.poll() is None and time.monotonic() < deadline:
        workers = _children(parent.pid)
        time.sleep(0.005)
    return workers


def _alive_after(workers: set[int], parent, marker: str, seconds: float = 10.0) -> set[int]:
    """The workers (or processes forked after the first scan: their command line is their parent's) still alive."""
    deadline = time.monotonic() + seconds
    alive = workers
    while alive and time.monotonic() < deadline:
        alive = {w for w in alive | _running_with(marker) if w != parent.pid and _state(w) not in (None, "Z")}
        time.sleep(0.05)
    return alive


def _kill_leftovers(parent, workers: set[int], marker: str) -> None:
    """End the parent and only our own workers (their command line names our tmp_path)."""
    if parent.poll() is None:
        parent.kill()
        parent.communicate()
    for w in workers | _running_with(marker):
        if w != parent.pid and _state(w) not in (None, "Z"):
            os.kill(w, signal.SIGKILL)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs /proc")
def test_workers_die_with_a_killed_parent(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    marker = str(tmp_path / "out")
    cmd = [sys.executable, "-m", "verify.cli", "certify", "--example", "--jobs", "2", "--out", marker]
    parent = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers: set[int] = set()
    try:
        workers = _wait_for_workers(parent)
        assert workers, "the run ended before any worker started"
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        alive = _alive_after(workers, parent, marker)
        assert not alive, f"workers {sorted(alive)} outlived their parent"
    finally:
        _kill_leftovers(parent, workers, marker)


def _interrupted(_):
    raise KeyboardInterrupt


def test_pool_interrupt_cancels_and_ends_workers():
    before = set(multiprocessing.active_children())
    with pytest.raises(KeyboardInterrupt), process_pool(2, 8) as pool:
        futures = [pool.submit(time.sleep, 30) for _ in range(8)]
        while not set(multiprocessing.active_children()) - before:
            time.sleep(0.01)
        _interrupted(None)
    deadline = time.monotonic() + 10  # the tasks sleep 30 s: only cancelling ends them this soon
    while (set(multiprocessing.active_children()) - before or not all(f.done() for f in futures)) \
            and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not set(multiprocessing.active_children()) - before
    assert all(f.cancelled() or f.exception() is not None for f in futures)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs /proc")
def test_ctrl_c_ends_the_run_without_worker_tracebacks(tmp_path):
    """SIGINT to the whole process group, as a terminal's Ctrl-C sends it."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    marker = str(tmp_path / "out")
    cmd = [sys.executable, "-m", "verify.cli", "kbounds", "--example", "--jobs", "2", "--out", marker]
    parent = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True, start_new_session=True)
    workers: set[int] = set()
    try:
        workers = _wait_for_workers(parent)
        assert workers, "the run ended before any worker started"
        os.killpg(parent.pid, signal.SIGINT)
        err = parent.communicate(timeout=300)[1]  # the cells take minutes: without cancelling they would all run
        assert parent.returncode == 130, err
        assert "Traceback" not in err and err.splitlines()[-1] == "potnav: interrupted", err
        alive = _alive_after(workers, parent, marker)
        assert not alive, f"workers {sorted(alive)} outlived their parent"
    finally:
        _kill_leftovers(parent, workers, marker)


def test_inline_executor_runs_each_task_when_asked_and_keeps_its_exception():
    from verify.workers import InlineExecutor

    ran = []
    ex = InlineExecutor()
    futures = [ex.submit(lambda k: ran.append(k) or k * k, k) for k in range(3)]
    assert ran == [] and not futures[0].done()  # nothing runs before its result is asked for
    assert [f.result() for f in futures] == [0, 1, 4] and ran == [0, 1, 2]
    bad = ex.submit(lambda k: 1 // k, 0)
    with pytest.raises(ZeroDivisionError):
        bad.result()
    assert isinstance(bad.exception(), ZeroDivisionError)


def test_cell_executor_runs_one_job_in_this_process():
    from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

    from verify.workers import InlineExecutor, cell_executor

    with cell_executor(None, 1, 50) as ex:
        assert isinstance(ex, InlineExecutor)
    with cell_executor(None, 5, 1) as ex:  # capped at one task: no pool either
        assert isinstance(ex, InlineExecutor)
    given = ThreadPoolExecutor(1)
    with cell_executor(given, 4, 50) as ex:
        assert ex is given
    given.shutdown()
    if (os.cpu_count() or 1) > 1:
        with cell_executor(None, 2, 50) as ex:
            assert isinstance(ex, ProcessPoolExecutor)


@pytest.mark.slow  # starts a two-process dask cluster (several seconds)
def test_certify_through_a_two_worker_local_cluster_gives_the_same_bytes(tmp_path):
    distributed = pytest.importorskip("distributed")
    from potnav.examples import grid_maze
    from verify.certify.driver import chunk_size

    ex = grid_maze(200, seed=3)
    src = tmp_path / "maze.wkt"
    src.write_text(__import__("shapely").to_wkt(ex.free_space.geometry) + "\n")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster, distributed.Client(cluster) as client:
        doc = certify(src, goal=ex.goal, executor=client.get_executor(), out=tmp_path / "a")
    local = certify(src, goal=ex.goal, jobs=1, out=tmp_path / "b")
    assert chunk_size(len(doc["cells"])) > 1  # chunked tasks
    assert (tmp_path / "a" / "certificate.json").read_bytes() == (tmp_path / "b" / "certificate.json").read_bytes()
    assert doc == local and doc["summary"]["holds"]


def _shared_len(k):
    from verify.workers import shared

    return k, len(shared())


def test_pool_workers_get_the_shared_data_once_and_tasks_name_their_cell(tmp_path):
    import dataclasses

    from potnav.deployment import deploy
    from potnav.examples import grid_maze
    from verify.certify.cells import CellTask, run_cell_task
    from verify.workers import shared

    with process_pool(2, 4, data=list(range(7))) as pool:
        assert sorted(pool.map(_shared_len, range(4))) == [(k, 7) for k in range(4)]
    assert shared() is None  # the parent's own is untouched
    ex = grid_maze(12, seed=3)
    dep = deploy(ex.free_space, ex.goal)
    i = 1
    c = dep.cells[i]
    task = CellTask(c.vertices.tolist(), c.outlet, list(ex.goal), dict(dep.parameters), i, cell=c)
    with process_pool(2, 2, data=dep.cells) as pool:
        named = pool.submit(run_cell_task, dataclasses.replace(task, cell=None, shared_cell=True)).result()
    assert named == run_cell_task(task)
