"""Output folders: checked before any work, swapped in whole, never mixed, umask respected; SIGINT and crashes."""

from __future__ import annotations

import json
import os
import re
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from potnav.errors import InputError
from reports.io import atomic_write_bytes
from verify.outdir import MANIFEST, check_output_folder, is_output_folder, output_folder, read_manifest

REPO = Path(__file__).resolve().parents[1]
SQUARE = "POLYGON ((0 0, 2 0, 2 1, 0 1, 0 0))\n"
PROGRESS = re.compile(r"^[\w .-]+: \d+/\d+ \([\d.]+ s(, ETA [\d.]+ s)?\)$")
LOG = re.compile(r"^(INFO|DEBUG) [\w.]+: ")


def _tree(root: Path) -> dict:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _old_run(folder: Path) -> dict:
    """A finished run of ours in ``folder`` (its manifest and one file); its tree."""
    with output_folder(folder, command="potnav test") as tmp:
        (tmp / "old.txt").write_text("old run\n")
    return _tree(folder)


def _leftovers(root: Path) -> list[str]:
    return [p.name for p in root.iterdir() if ".tmp-" in p.name or ".old-" in p.name]


def _cli(argv, cwd, **kw):
    env = {**os.environ, "PYTHONPATH": str(REPO), **kw.pop("env", {})}
    return subprocess.Popen([sys.executable, "-m", "verify.cli", *argv], cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def test_a_run_replaces_the_old_one_whole(tmp_path):
    old = _old_run(tmp_path / "run")
    assert set(old) == {MANIFEST, "old.txt"} and is_output_folder(tmp_path / "run")
    with output_folder(tmp_path / "run", command="potnav again") as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".run.tmp-")
        (tmp / "sub").mkdir()
        (tmp / "sub" / "new.txt").write_text("new\n")
        assert _tree(tmp_path / "run") == old  # the old run stays in place while the new one is written
    assert set(_tree(tmp_path / "run")) == {MANIFEST, "sub/new.txt"}
    man = read_manifest(tmp_path / "run")
    assert man["files"] == ["sub/new.txt"] and man["command"] == "potnav again" and man["potnav_version"]
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("error", [RuntimeError("boom"), KeyboardInterrupt()])
def test_a_failed_or_interrupted_run_leaves_the_old_one(tmp_path, error):
    old = _old_run(tmp_path / "run")
    with pytest.raises(type(error)):
        with output_folder(tmp_path / "run", command="potnav x") as tmp:
            (tmp / "half.txt").write_text("half")
            raise error
    assert _tree(tmp_path / "run") == old
    assert _leftovers(tmp_path) == []
    with pytest.raises(RuntimeError):  # no old run: nothing is left at all
        with output_folder(tmp_path / "fresh", command="potnav x") as tmp:
            (tmp / "half.txt").write_text("half")
            raise RuntimeError("boom")
    assert not (tmp_path / "fresh").exists() and _leftovers(tmp_path) == []


def test_the_folder_is_checked_before_the_block_runs(tmp_path):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "theirs").mkdir()
    (tmp_path / "theirs" / "notes.txt").write_text("keep")
    (tmp_path / "empty").mkdir()
    entered = []
    for name, match in (("afile", "is a file"), ("theirs", "not a potnav output folder")):
        with pytest.raises(InputError, match=match):
            with output_folder(tmp_path / name, command="potnav x"):
                entered.append(name)
    assert entered == [] and (tmp_path / "theirs" / "notes.txt").read_text() == "keep"
    with pytest.raises(InputError, match="is a file"):
        check_output_folder(tmp_path / "afile")
    inode = (tmp_path / "empty").stat().st_ino
    with output_folder(tmp_path / "empty", command="potnav x") as tmp:  # an empty folder is fine, and kept
        (tmp / "a").write_text("a")
    assert set(_tree(tmp_path / "empty")) == {MANIFEST, "a"} and (tmp_path / "empty").stat().st_ino == inode
    assert _leftovers(tmp_path) == []
    (tmp_path / "bad-manifest").mkdir()
    (tmp_path / "bad-manifest" / MANIFEST).write_text('{"format": "something else"}')
    with pytest.raises(InputError, match="not a potnav output folder"):
        check_output_folder(tmp_path / "bad-manifest")


@pytest.mark.parametrize("umask, file_mode, dir_mode", [(0o022, 0o644, 0o755), (0o077, 0o600, 0o700),
                                                        (0o002, 0o664, 0o775)])
def test_modes_follow_the_umask(tmp_path, umask, file_mode, dir_mode):
    old = os.umask(umask)
    try:
        with output_folder(tmp_path / "run", command="potnav x") as tmp:
            atomic_write_bytes(tmp / "deep" / "a.bin", b"a")
            (tmp / "b.txt").write_text("b")
        atomic_write_bytes(tmp_path / "plain.bin", b"p")
    finally:
        os.umask(old)
    run = tmp_path / "run"
    mode = lambda p: stat.S_IMODE(p.stat().st_mode)  # noqa: E731
    assert mode(run) == dir_mode and mode(run / "deep") == dir_mode
    assert {mode(p) for p in (run / "deep" / "a.bin", run / "b.txt", run / MANIFEST, tmp_path / "plain.bin")} == {
        file_mode}


def _run_ok(argv, cwd, timeout=600) -> str:
    p = _cli(argv, cwd)
    out, err = p.communicate(timeout=timeout)
    assert p.returncode in (0, 1), err
    assert "Traceback" not in err
    return out


def test_certify_rerun_leaves_only_the_new_runs_files(tmp_path):
    (tmp_path / "sq.wkt").write_text(SQUARE)
    base = ["certify", "sq.wkt", "--goal", "0.5,0.5", "--out", "run"]
    _run_ok([*base, "--gain", "--gain-rtol", "0.5"], tmp_path)
    first = set(_tree(tmp_path / "run"))
    assert {"kbounds.md", "certificate.json", "report.md", MANIFEST} <= first
    out = _run_ok(base, tmp_path)
    second = set(_tree(tmp_path / "run"))
    assert "kbounds.md" not in second and not any(n.startswith("gain_map") for n in second)
    assert read_manifest(tmp_path / "run")["files"] == sorted(second - {MANIFEST})
    assert "wrote run/certificate.json" in out  # printed paths name the final folder
    assert _leftovers(tmp_path) == []
    # report --out NEW: a folder that holds every file its report links
    out = _run_ok(["report", "run/certificate.json", "--out", "again"], tmp_path)
    new = tmp_path / "again"
    for page in ("report.md", "report.html"):
        text = (new / page).read_text()
        links = re.findall(r"\]\(([^)]+)\)", text) + re.findall(r"src='([^']+)'", text)
        assert links and all((new / link).is_file() for link in links), (page, links)
    assert (new / "certificate.json").read_bytes() == (tmp_path / "run" / "certificate.json").read_bytes()
    assert is_output_folder(new) and "wrote again/" in out


def test_report_in_place_keeps_the_run_and_its_manifest(tmp_path):
    (tmp_path / "sq.wkt").write_text(SQUARE)
    _run_ok(["certify", "sq.wkt", "--goal", "0.5,0.5", "--out", "run"], tmp_path)
    before = _tree(tmp_path / "run")
    (tmp_path / "run" / "report.md").unlink()
    _run_ok(["report", "run/certificate.json"], tmp_path)
    after = _tree(tmp_path / "run")
    assert set(after) == set(before) and after["report.md"] == before["report.md"]
    assert read_manifest(tmp_path / "run")["files"] == sorted(set(after) - {MANIFEST})


def _interrupt_when(argv, cwd, ready) -> tuple[int, list[str]]:
    """Start the CLI, send SIGINT to it once a stderr line satisfies ``ready``; its rc and stderr lines."""
    p = _cli(argv, cwd, bufsize=1)
    lines = []
    for line in p.stderr:
        lines.append(line.rstrip("\n"))
        if ready(lines[-1]):
            p.send_signal(signal.SIGINT)
            break
    else:
        pytest.fail(f"the run ended before it could be interrupted: {lines}")
    rest, more = p.communicate(timeout=300)
    lines += more.splitlines()
    return p.returncode, lines, rest


@pytest.mark.parametrize("argv, ready", [
    (["-v", "demo", "--out", "X"], lambda line: line.startswith("kinematic")),  # in the simulations
    (["certify", "--example", "--out", "X", "-v"], lambda line: line.startswith("figures and reports: 0/1")),
], ids=["demo", "certify"])
def test_sigint_is_one_line_exit_130_and_leaves_the_old_run(tmp_path, argv, ready):
    old = _old_run(tmp_path / "X")
    rc, lines, out = _interrupt_when(argv, tmp_path, ready)
    text = "\n".join(lines)
    assert rc == 130, text
    assert "Traceback" not in text + out
    assert [line for line in lines if not PROGRESS.match(line) and not LOG.match(line)] == ["potnav: interrupted"], text
    assert _tree(tmp_path / "X") == old and _leftovers(tmp_path) == []


@pytest.mark.parametrize("raise_, rc, message", [
    ("ZeroDivisionError('division by zero')", 1, "potnav: internal error: ZeroDivisionError: division by zero; "
                                                  "traceback in "),
    ("RecursionError('maximum recursion depth exceeded')", 2, "potnav: error: input nested too deeply"),
    ("MemoryError()", 2, "potnav: error: input too large"),
])
def test_unexpected_exceptions_are_one_line(tmp_path, raise_, rc, message):
    # a real failure inside a command: the public entry of the demo replaced by one that raises
    code = ("import sys, verify.demo, verify.cli\n"
            f"def boom(**kw):\n    raise {raise_}\n"
            "verify.demo.run_demo = boom\n"
            "sys.exit(verify.cli.main(['demo', '--out', 'X']))\n")
    env = {**os.environ, "PYTHONPATH": str(REPO), "TMPDIR": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)
    lines = proc.stderr.splitlines()
    assert proc.returncode == rc and len(lines) == 1 and lines[0].startswith(message), proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "X").exists() and _leftovers(tmp_path) == []
    if rc == 1:
        log = Path(lines[0].split("traceback in ", 1)[1])
        assert log.parent == tmp_path and re.fullmatch(r"potnav-crash-\d{8}-\d{6}-\d+\.log", log.name)
        text = log.read_text()
        assert "Traceback (most recent call last)" in text and "ZeroDivisionError: division by zero" in text
        assert "potnav demo --out X" in text


def test_deep_json_and_bom_through_the_loaders(tmp_path, caplog):
    from potnav.errors import FormatError
    from potnav.geometry import FreeSpace
    from potnav.textio import parse_json
    from verify.model.deployfile import DeploymentSpec, looks_like_deployment_file

    deep = tmp_path / "deep.json"
    deep.write_text('{"format": "potnav-deployment", "cells": ' + "[" * 100_000 + "]" * 100_000 + "}")
    assert not looks_like_deployment_file(deep)
    with pytest.raises(FormatError, match="nested 100001 deep; the limit is 64"):
        DeploymentSpec.load(deep)
    with pytest.raises(FormatError, match="deep.json: JSON nested"):
        FreeSpace.load(deep)
    assert parse_json('{"s": "[[[["}', source="x", max_depth=1) == {"s": "[[[["}  # brackets in strings
    assert json.dumps(parse_json("[" * 64 + "]" * 64, source="x")) == "[" * 64 + "]" * 64
    with pytest.raises(FormatError, match="x: JSON nested 65 deep; the limit is 64"):
        parse_json("[" * 65 + "]" * 65, source="x")
    with pytest.raises(FormatError, match="line 2 column 1"):
        parse_json('{"a":\n}', source="x")
    bom = tmp_path / "room.wkt"
    bom.write_bytes(b"\xef\xbb\xbf" + SQUARE.encode())
    with caplog.at_level("INFO", logger="potnav.textio"):
        assert FreeSpace.load(bom).area == 2.0
    assert "byte-order mark" in caplog.text
    with pytest.raises(FileNotFoundError):  # an OSError passes through, for the CLI
        DeploymentSpec.load(tmp_path / "missing.json")


def test_phases_are_quiet_off_a_terminal_unless_verbose_and_each_has_its_own_clock():
    import io

    from verify.progress import Phases

    quiet = io.StringIO()
    with Phases(stream=quiet) as phase:
        phase("load")(1, 1)
    assert quiet.getvalue() == ""
    loud = io.StringIO()
    with Phases(stream=loud, verbose=True) as phase:
        phase("load")
        time.sleep(0.2)
        update = phase("cells", 4)
        update(2, 4)
    lines = loud.getvalue().splitlines()
    assert all(PROGRESS.match(line) for line in lines), lines
    assert lines[:2] == ["load: 0/1 (0.0 s)", "cells: 0/4 (0.0 s)"]  # the clock restarts with the phase
    assert re.fullmatch(r"cells: 2/4 \([\d.]+ s, ETA [\d.]+ s\)", lines[-1]), lines
