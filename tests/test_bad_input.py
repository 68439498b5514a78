"""Bad input never shows a traceback: one line on stderr, the stated exit code, no partial output.

Every case runs the real command in a subprocess (``python -m verify.cli ...``, cwd a fresh
``tmp_path``, with a timeout).  To add a case, add one line to :data:`CASES`:
``(id, argv, files_to_create, expected_rc)``; ``files_to_create`` maps a path under
``tmp_path`` to its text or bytes (a callable is called for big contents).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from potnav.errors import FormatError
from verify.model.expressions import MAX_EXPRESSION_DEPTH, parse_condition, parse_expression

REPO = Path(__file__).resolve().parents[1]
TIMEOUT = 120
WKT = "POLYGON ((0 0, 4 0, 4 1, 2 1, 2 3, 0 3, 0 0))\n"
SIM = ["simulate", "ell.wkt", "--goal", "0.5,0.5", "--start", "3.5,0.5"]
ELL = {"ell.wkt": WKT}


GRID_YAML = "image: {image}\nresolution: 1.0\norigin: [0.0, 0.0, 0.0]\noccupied_thresh: 0.65\nfree_thresh: {free}\n"
GRID_PGM = b"P5 4 1 255\n" + bytes([254, 254, 0, 254])  # free, free, wall, free


def _deep_deployment() -> str:
    return '{"format": "potnav-deployment", "version": 1, "cells": ' + "[" * 100_000 + "]" * 100_000 + "}"


def _deployment() -> str:
    from verify.model.deployfile import DeploymentSpec

    sq = [[[0, 0], [1, 0], [1, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]]]
    return DeploymentSpec.from_parts(sq, successor=[1, None], outlet=[1, None], goal=(1.5, 0.5),
                                     goal_cell=1).to_json()


#: (id, argv, files_to_create, expected_rc)
CASES = [
    ("deep-deployment-json", ["certify", "dep.json", "--out", "out"], {"dep.json": _deep_deployment}, 2),
    ("deep-deployment-json-goal", ["certify", "dep.json", "--goal", "0,0"], {"dep.json": _deep_deployment}, 2),
    ("invalid-deployment-json", ["kbounds", "dep.json"], {"dep.json": '{"format": "potnav-deployment",'}, 2),
    ("deep-geojson-free-space", ["simulate", "deep.json", "--goal", "0,0", "--start", "1,1"],
     {"deep.json": lambda: "[" * 100_000 + "]" * 100_000}, 2),
    ("binary-file-to-report", ["report", "cert.json", "--out", "out"], {"cert.json": b"\x89PNG\r\n\x1a\n\x00\xff\xfe"}, 2),
    ("deep-json-to-report", ["report", "cert.json"], {"cert.json": lambda: "[" * 100_000 + "]" * 100_000}, 2),
    ("invalid-json-to-report", ["report", "cert.json"], {"cert.json": '{"format": '}, 2),
    ("not-a-certificate", ["report", "cert.json", "--out", "out"], {"cert.json": '{"format": "x"}'}, 2),
    ("missing-certificate", ["report", "nope.json"], {}, 2),
    ("empty-free-space", ["simulate", "empty.wkt", "--goal", "0,0", "--start", "1,1"], {"empty.wkt": " \n\n"}, 2),
    ("empty-certificate", ["report", "cert.json"], {"cert.json": ""}, 2),
    ("non-utf8-free-space", ["certify", "m.wkt", "--goal", "0.5,0.5", "--out", "out"], {"m.wkt": b"POLY\xff\xfe"}, 2),
    ("delta-frac-5", ["certify", "--example", "--gain", "--delta-frac", "5", "--out", "out"], {}, 2),
    ("delta-frac-half", ["kbounds", "--example", "--delta-frac", "0.5", "--out", "out"], {}, 2),
    ("goal-delta-frac-0", ["certify", "--example", "--gain", "--goal-delta-frac", "0", "--out", "out"], {}, 2),
    ("theta-hi-above-pi-2", ["certify", "--example", "--gain", "--theta-hi", "2", "--out", "out"], {}, 2),
    ("theta-lo-above-hi", ["kbounds", "--example", "--theta-lo", "1.2", "--theta-hi", "1", "--out", "out"], {}, 2),
    ("speed-ratio-reversed", ["certify", "--example", "--gain", "--speed-ratio", "2,1", "--out", "out"], {}, 2),
    ("gain-rtol-negative", ["certify", "--example", "--gain", "--gain-rtol", "-1", "--out", "out"], {}, 2),
    ("gain-budget-0", ["certify", "--example", "--gain", "--gain-budget", "0", "--out", "out"], {}, 2),
    ("jobs-0", ["certify", "--example", "--jobs", "0", "--out", "out"], {}, 2),
    ("hybrid-runs-negative", ["certify", "--example", "--hybrid-runs", "-3", "--out", "out"], {}, 2),
    ("t-max-0", [*SIM, "--t-max", "0"], ELL, 2),
    ("t-max-nan", [*SIM, "--t-max", "nan"], ELL, 2),
    ("K-inf", ["certify", "--example", "--K", "inf", "--out", "out"], {}, 2),
    ("out-is-a-file", ["certify", "--example", "--out", "afile"], {"afile": "not a folder\n"}, 2),
    ("out-is-a-file-simulate", [*SIM, "--out", "afile"], {**ELL, "afile": "x"}, 2),
    ("out-parent-is-a-file", ["certify", "--example", "--out", "afile/sub"], {"afile": "x"}, 2),
    ("out-not-ours", ["certify", "--example", "--out", "mine"], {"mine/notes.txt": "keep me\n"}, 2),
    ("out-not-ours-demo", ["demo", "--out", "mine"], {"mine/notes.txt": "keep me\n"}, 2),
    ("out-not-ours-bench", ["bench", "--quick", "--out", "mine"], {"mine/notes.txt": "keep me\n"}, 2),
    ("out-not-ours-fuzz", ["fuzz", "--lemma", "harmonic", "--examples", "2", "--quiet", "--out", "mine"],
     {"mine/notes.txt": "keep me\n"}, 2),
    ("out-not-ours-report", ["report", "cert.json", "--out", "mine"],
     {"cert.json": '{"format": "x"}', "mine/notes.txt": "keep me\n"}, 2),
    ("unknown-option", ["certify", "--example", "--bogus"], {}, 2),
    ("unknown-command", ["frobnicate"], {}, 2),
    ("bad-point-three-numbers", ["simulate", "ell.wkt", "--goal", "1,2,3", "--start", "0.5,0.5"], ELL, 2),
    ("bad-point-words", ["simulate", "ell.wkt", "--goal", "one,two", "--start", "0.5,0.5"], ELL, 2),
    ("bad-point-infinite", ["certify", "ell.wkt", "--goal", "1e400,0", "--out", "out"], ELL, 2),
    ("goal-outside", ["certify", "ell.wkt", "--goal", "3,3", "--out", "out"], ELL, 2),
    ("missing-map", ["simulate", "nope.wkt", "--goal", "0,0", "--start", "1,1", "--out", "out"], {}, 2),
    ("coordinates-near-1e308", ["certify", "h.wkt", "--goal", "1,1", "--out", "out"],
     {"h.wkt": "POLYGON ((0 0, 1e308 0, 1e308 1e308, 0 1e308, 0 0))\n"}, 2),
    ("map-is-a-folder", ["simulate", "d.wkt", "--goal", "0,0", "--start", "1,1"], {"d.wkt/x": "x"}, 2),
    # occupancy grids (issue 15)
    ("grid-missing-image", ["certify", "m.yaml", "--goal", "0.5,0.5", "--out", "out"],
     {"m.yaml": GRID_YAML.format(image="nope.pgm", free="0.196")}, 2),
    ("grid-wrong-size", ["certify", "m.yaml", "--goal", "0.5,0.5", "--out", "out"],
     {"m.yaml": GRID_YAML.format(image="m.pgm", free="0.196"), "m.pgm": b"P5 4 4 255\n" + bytes(3)}, 2),
    ("grid-threshold-out-of-range", ["simulate", "m.yaml", "--goal", "0.5,0.5", "--start", "1.5,0.5"],
     {"m.yaml": GRID_YAML.format(image="m.pgm", free="1.2"), "m.pgm": GRID_PGM}, 2),
    ("grid-no-free-pixel", ["certify", "m.yaml", "--goal", "0.5,0.5", "--out", "out"],
     {"m.yaml": GRID_YAML.format(image="m.pgm", free="0.196"), "m.pgm": b"P5 2 2 255\n" + bytes(4)}, 2),
    ("grid-goal-in-obstacle", ["certify", "m.yaml", "--goal", "2.5,0.5", "--out", "out"],
     {"m.yaml": GRID_YAML.format(image="m.pgm", free="0.196"), "m.pgm": GRID_PGM}, 2),
    ("grid-not-an-image", ["kbounds", "m.yaml", "--goal", "0.5,0.5", "--out", "out"],
     {"m.yaml": GRID_YAML.format(image="m.png", free="0.196"), "m.png": b"\x89PNG\r\n\x1a\nbroken"}, 2),
    ("grid-yaml-unknown-key", ["certify", "m.yaml", "--goal", "0.5,0.5", "--out", "out"],
     {"m.yaml": GRID_YAML.format(image="m.pgm", free="0.196") + "!!python/object: x\n", "m.pgm": GRID_PGM}, 2),
    ("movingai-wrong-size", ["simulate", "m.map", "--goal", "0.5,0.5", "--start", "1.5,0.5"],
     {"m.map": "type octile\nheight 2\nwidth 3\nmap\n...\n"}, 2),
    ("unknown-for-a-polygon", [*SIM, "--unknown", "free"], ELL, 2),
    ("robot-larger-than-the-map", [*SIM, "--robot-radius", "5"], ELL, 2),
    ("simplify-negative", [*SIM, "--simplify", "-1"], ELL, 2),
    # options that would be ignored (issue 14)
    ("goal-with-deployment-file", ["certify", "dep.json", "--goal", "1.5,0.5", "--out", "out"], {"dep.json": _deployment}, 2),
    ("method-with-deployment-file", ["kbounds", "dep.json", "--method", "hm", "--out", "out"], {"dep.json": _deployment}, 2),
    ("goal-simulate-deployment-file", ["simulate", "dep.json", "--goal", "1.5,0.5", "--start", "0.5,0.5"],
     {"dep.json": _deployment}, 2),
    ("theta-hi-without-gain", ["certify", "ell.wkt", "--goal", "3.5,0.5", "--theta-hi", "1.5", "--out", "out"], ELL, 2),
    ("delta-frac-without-gain", ["certify", "--example", "--delta-frac", "0.2", "--out", "out"], {}, 2),
    ("kind-speed-without-limits", ["certify", "ell.wkt", "--goal", "3.5,0.5", "--kind", "speed", "--out", "out"], ELL, 2),
    ("kind-speed-without-limits-simulate", [*SIM, "--kind", "speed"], ELL, 2),
    ("speed-profile-without-kind-speed", ["certify", "--example", "--V-max", "1", "--U-max", "5", "--speed-profile",
                                          "envelope", "--out", "out"], {}, 2),
    ("hybrid-runs-without-limits", ["certify", "--example", "--hybrid-runs", "200", "--out", "out"], {}, 2),
    ("save-without-limits", [*SIM, "--save", "steering"], ELL, 2),
    ("K-kinematic", [*SIM, "--K", "20"], ELL, 2),
    ("dynamic-with-limits", [*SIM, "--dynamic", "--V-max", "1", "--U-max", "5"], ELL, 2),
    ("scen-first-without-scen", [*SIM, "--scen-first", "3"], ELL, 2),
    ("goal-radius-with-deployment-file", ["certify", "dep.json", "--goal-radius", "0.1", "--out", "out"],
     {"dep.json": _deployment}, 2),
    ("robot-radius-simulate-deployment-file", ["simulate", "dep.json", "--start", "0.5,0.5", "--robot-radius", "0.1"],
     {"dep.json": _deployment}, 2),
    ("eps-frac-1", [*SIM, "--eps-frac", "1"], ELL, 2),
    ("V-b-0", ["certify", "ell.wkt", "--goal", "3.5,0.5", "--V-b", "0", "--out", "out"], ELL, 2),
    ("starts-file-missing", ["simulate", "ell.wkt", "--goal", "0.5,0.5", "--starts", "nope.csv"], ELL, 2),
    ("starts-file-bad-line", ["simulate", "ell.wkt", "--goal", "0.5,0.5", "--starts", "s.csv", "--out", "out"],
     {**ELL, "s.csv": "1,1\n2;x\n"}, 2),
    ("fuzz-list-with-examples", ["fuzz", "--list", "--examples", "3"], {}, 2),
    ("starts-file-binary", ["simulate", "ell.wkt", "--goal", "0.5,0.5", "--starts", "s.csv"],
     {**ELL, "s.csv": b"\xff\xfe\x00"}, 2),
]


def _ngon(n: int) -> str:
    t = [2 * math.pi * k / n for k in range(n)]
    pts = ", ".join(f"{10 * math.cos(a)!r} {10 * math.sin(a)!r}" for a in t)
    return f"POLYGON (({pts}, 10.0 0.0))\n"


SQUARES = "MULTIPOLYGON (((0 0, 1 0, 1 1, 0 1, 0 0)), ((1 1, 2 1, 2 2, 1 2, 1 1)), ((5 5, 6 5, 6 6, 5 6, 5 5)))\n"

#: Inputs that used to crash, hang or be refused (issue 10), through the CLI: (id, argv, files, rc, stdout text)
WORKS = [
    # the 512-gon's field is below float rounding near its faces (|X| ~ 1e-17 of noise): that check fails, honestly
    ("convex-512-gon", ["certify", "g.wkt", "--goal", "0.5,0.5", "--out", "out"], {"g.wkt": lambda: _ngon(512)}, 1,
     "falsified  field.boundary_orthogonal"),
    ("triangle-far-from-origin", ["certify", "t.wkt", "--goal", "908.6,625", "--out", "out"],
     {"t.wkt": "POLYGON ((909 625, 907 626, 910 624, 909 625))\n"}, 0, "every check holds"),
    ("duplicate-points-bom-crlf", ["certify", "m.wkt", "--goal", "3.5,0.5", "--out", "out"],
     {"m.wkt": b"\xef\xbb\xbfPOLYGON ((0 0, 4 0, 4 0, 4 1, 2 1, 2 3, 0 3, 0 3, 0 0))\r\n"}, 0, "every check holds"),
    ("csv-header", ["certify", "m.csv", "--goal", "3.5,0.5", "--out", "out"],
     {"m.csv": "x,y\n0,0\n4,0\n4,1\n2,1\n2,3\n0,3\n"}, 0, "every check holds"),
    ("components-touching-and-disjoint", ["certify", "c.wkt", "--goal", "0.5,0.5", "--out", "out"], {"c.wkt": SQUARES},
     0, "not connected to the goal: unreachable"),
    ("jobs-10000", ["certify", "c.wkt", "--goal", "0.5,0.5", "--jobs", "10000", "--out", "out"], {"c.wkt": SQUARES}, 0,
     "every check holds"),
]


@pytest.mark.parametrize("argv, files, rc, text", [c[1:] for c in WORKS], ids=[c[0] for c in WORKS])
def test_formerly_failing_inputs_work(tmp_path, argv, files, rc, text):
    for name, content in files.items():
        content = content() if callable(content) else content
        (tmp_path / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    proc = run_cli(argv, tmp_path)
    assert "Traceback" not in proc.stderr + proc.stdout, proc.stderr
    assert proc.returncode == rc, proc.stderr
    assert text in proc.stdout
    assert (tmp_path / "out" / "certificate.json").is_file()
    assert not [p for p in tmp_path.iterdir() if ".tmp-" in p.name]


def _out_arg(argv) -> str | None:
    return argv[argv.index("--out") + 1] if "--out" in argv else None


def _snapshot(root: Path) -> dict:
    return {p.relative_to(root).as_posix(): (p.read_bytes() if p.is_file() else None) for p in root.rglob("*")}


def run_cli(argv, cwd: Path, *, timeout: float = TIMEOUT, env: dict | None = None) -> subprocess.CompletedProcess:
    """``python -m verify.cli ARGV`` in ``cwd`` (this checkout first on the path)."""
    env = {**os.environ, "PYTHONPATH": str(REPO), **(env or {})}
    return subprocess.run([sys.executable, "-m", "verify.cli", *argv], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def assert_one_line(proc: subprocess.CompletedProcess, rc: int) -> str:
    """Exit ``rc``, exactly one line on stderr starting ``potnav: ``, no traceback anywhere."""
    assert "Traceback" not in proc.stderr + proc.stdout, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("potnav: "), proc.stderr
    assert proc.returncode == rc, (proc.returncode, proc.stderr)
    return lines[0]


@pytest.mark.parametrize("argv, files, rc", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line(tmp_path, argv, files, rc):
    for name, content in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        content = content() if callable(content) else content
        (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    before = _snapshot(tmp_path)
    proc = run_cli(argv, tmp_path)
    assert_one_line(proc, rc)
    assert _snapshot(tmp_path) == before  # no output folder, no .tmp- sibling; what was there is untouched
    out = _out_arg(argv)
    assert out is None or (tmp_path / out).exists() == (out in {n.split("/")[0] for n in files})


def test_parse_expression_depth_is_a_format_error():
    deep = "(" * 50_000 + "x" + ")" * 50_000
    for text in (deep, "-" * 50_000 + "x", "x^" * 50_000 + "x", "+".join(["x"] * 50_000),
                 "sqrt(" * 5_000 + "x" + ")" * 5_000):
        with pytest.raises(FormatError, match=f"nested deeper than {MAX_EXPRESSION_DEPTH} levels"):
            parse_expression(text)
    with pytest.raises(FormatError, match="nested deeper than 100"):
        parse_condition(deep + " >= 0")
    # at the limit it parses; the limit is a stated keyword
    ok = "(" * 20 + "x" + ")" * 20
    assert parse_expression(ok) == ("var", "x")
    with pytest.raises(FormatError, match="nested deeper than 5 levels"):
        parse_expression(ok, max_depth=5)
    chain = "+".join(["x"] * MAX_EXPRESSION_DEPTH)  # a left-deep tree exactly MAX_EXPRESSION_DEPTH deep
    assert parse_expression(chain)[0] == "bin"
    with pytest.raises(FormatError):
        parse_expression(chain + "+x")


def test_gain_options_out_of_range_are_input_errors():
    from potnav.cell import Cell
    from potnav.errors import InputError
    from verify.certify.cells import MAX_DELTA_FRAC, cell_gain, check_gain_options
    from verify.gain.bound import gain_bound

    square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    for bad in ({"delta_frac": 5}, {"delta_frac": MAX_DELTA_FRAC}, {"goal_delta_frac": 0}, {"theta_hi": 2.0},
                {"theta_lo": 1.2, "theta_hi": 1.0}, {"speed_ratio": (2, 1)}, {"rtol": float("nan")},
                {"max_boxes": 0}, {"max_boxes": 2.5}, {"max_seconds": 60}, {"delta": 0.1}):
        with pytest.raises(InputError):
            check_gain_options(bad)
    with pytest.raises(InputError, match="delta_frac must be in"):  # the worker's entry checks too
        cell_gain(square, 2, None, {}, kind="gradient", delta_frac=5)
    cell = Cell.build(square, outlet=2)
    # the discs around the corners cover the square (its centre is 0.7071 from them): Omega is empty
    for delta in (0.75, 0.71):  # refuted by the initial cover / proven empty by the branch and bound
        with pytest.raises(InputError, match="the domain Omega is empty"):
            gain_bound(cell, delta=delta, theta_lo=0.4, theta_hi=1.2, rtol=0.3, falsifier_starts=1)
