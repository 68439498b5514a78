import json
from concurrent.futures import ThreadPoolExecutor

import pytest
import shapely

from potnav.examples import maze
from helpers import DATA
from potnav.errors import InputError
from verify.certify.driver import certify
from verify.cli import main
from verify.model.deployfile import DeploymentSpec

SQ = [
    [[0, 0], [1, 0], [1, 1], [0, 1]],
    [[1, 0], [2, 0], [2, 1], [1, 1]],
    [[2, 0], [3, 0], [3, 1], [2, 1]],
]


@pytest.fixture
def maze_wkt(tmp_path):
    p = tmp_path / "maze.wkt"
    p.write_text(shapely.to_wkt(maze().free_space.geometry))
    return p


def test_certify_maze_twice_gives_identical_bytes(maze_wkt, tmp_path, capsys):
    for d in ("a", "b"):
        assert main(["certify", str(maze_wkt), "--goal", "9,7", "--out", str(tmp_path / d), "--jobs", "2"]) == 0
    out = capsys.readouterr().out
    assert "every check holds" in out
    for name in ("certificate.json", "report.md", "report.html", "decomposition.png", "cell_status.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    doc = json.loads((tmp_path / "a" / "certificate.json").read_text())
    assert doc["format"] == "potnav-certificate" and doc["summary"]["holds"]
    assert len(doc["inputs"]["sha256"]) == 64
    names = [c["name"] for c in doc["checks"]]
    assert {"order.in_tree", "order.complete", "order.outlets", "geometry.decomposition", "geometry.goal"} <= set(names)
    for cell in doc["cells"]:
        assert set(cell) >= {"id", "vertices", "outlet", "target", "checks"}
    # report re-renders the same bytes from the certificate alone
    assert main(["report", str(tmp_path / "a" / "certificate.json"), "--out", str(tmp_path / "c")]) == 0
    assert (tmp_path / "c" / "report.md").read_bytes() == (tmp_path / "a" / "report.md").read_bytes()


def test_certify_arena_mesh(tmp_path):
    doc = certify(DATA / "arena.mesh", goal=(24.5, 24.5), executor=ThreadPoolExecutor(2))
    assert doc["summary"]["holds"], [c["message"] for c in doc["checks"] if c["status"] not in ("proven", "estimated")]
    assert len(doc["cells"]) == 120


@pytest.mark.parametrize(
    "successor, outlet, goal, word",
    [
        ((1, 0, None), (1, 3, None), (2.5, 0.5), "cycle"),
        ((1, 2, None), (0, 1, None), (2.5, 0.5), "not the shared segment"),
        ((1, 2, None), (1, 1, None), (7.0, 0.5), "outside"),
    ],
)
def test_broken_deployment_files_exit_1_with_the_reason(tmp_path, capsys, successor, outlet, goal, word):
    spec = DeploymentSpec.from_parts(SQ, successor=list(successor), outlet=list(outlet), goal=goal, goal_cell=2)
    p = tmp_path / "dep.json"
    p.write_text(spec.to_json())
    assert main(["certify", str(p), "--out", str(tmp_path / "o")]) == 1
    out = capsys.readouterr().out
    assert word in out and "NOT every check holds" in out
    doc = json.loads((tmp_path / "o" / "certificate.json").read_text())
    assert any(c["status"] == "falsified" for c in doc["checks"])


def test_malformed_inputs_exit_2(tmp_path, capsys):
    p = tmp_path / "dep.json"
    p.write_text('{"format": "potnav-deployment", "version": 1, "goal": [0, 0], "goal_cell": 0, "cells": []}')
    assert main(["certify", str(p)]) == 2
    assert "non-empty" in capsys.readouterr().err
    q = tmp_path / "m.wkt"
    q.write_text("POLYGON ((0 0, 1 0, 1 1, 0 1, 0 0))")
    assert main(["certify", str(q)]) == 2  # a free space needs a goal
    assert "--goal" in capsys.readouterr().err
    r = tmp_path / "c.json"
    r.write_text("[1, 2]")
    assert main(["report", str(r)]) == 2


def test_certify_builtin_example(tmp_path, capsys):
    assert main(["certify", "--example", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "maze.wkt").exists() and (tmp_path / "report.html").exists()
    assert main(["certify"]) == 2


def test_certify_through_a_dask_executor():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=":0") as cluster, distributed.Client(cluster) as client:
        doc = certify(DATA / "arena.mesh", goal=(24.5, 24.5), executor=client.get_executor())
    local = certify(DATA / "arena.mesh", goal=(24.5, 24.5), executor=ThreadPoolExecutor(1))
    assert doc == local and doc["summary"]["holds"]


def test_certificate_validates_against_its_schema_and_bad_ones_do_not(maze_wkt, tmp_path, capsys):
    from potnav.errors import FormatError
    from verify.model.certificate_schema import validate_certificate

    doc = certify(maze_wkt, goal=(9, 7), executor=ThreadPoolExecutor(2), out=tmp_path)
    on_disk = json.loads((tmp_path / "certificate.json").read_text())
    validate_certificate(on_disk)
    assert json.loads((tmp_path / "certificate.schema.json").read_text())["title"] == "potnav certificate"
    broken = [
        (lambda d: d.pop("summary"), "missing required key 'summary'"),
        (lambda d: d["checks"][0].update(status="maybe"), "is not one of"),
        (lambda d: d["cells"][0].update(outlet=-1), "not >= 0"),
        (lambda d: d["inputs"].update(sha256="xyz"), "does not match"),
    ]
    for mutate, msg in broken:
        d = json.loads(json.dumps(doc))
        mutate(d)
        with pytest.raises(FormatError, match=msg):
            validate_certificate(d)
    bad = tmp_path / "bad.json"
    d = json.loads(json.dumps(doc))
    d["checks"][0]["status"] = "maybe"
    bad.write_text(json.dumps(d))
    assert main(["report", str(bad)]) == 2
    assert "is not one of" in capsys.readouterr().err


@pytest.mark.slow
def test_certify_with_limits_runs_savable_and_handoff_checks(tmp_path):
    from potnav.save import braking_savable
    from verify.model.certificate_schema import validate_certificate
    from verify.model.cells import build_cell

    p = tmp_path / "ell.wkt"
    p.write_text("POLYGON ((0 0, 4 0, 4 1, 2 1, 2 3, 0 3, 0 0))")
    doc = certify(p, goal=(3.5, 0.5), V_max=1.0, U_max=2.0, executor=ThreadPoolExecutor(2), out=tmp_path / "a")
    # a second run, with too many cells for figures: no figure, a note; otherwise the same certificate
    few = certify(p, goal=(3.5, 0.5), V_max=1.0, U_max=2.0, executor=ThreadPoolExecutor(2), out=tmp_path / "d",
                  savable_figures=1)
    assert few["limits"]["figures"] == [] and "skipped" in few["limits"]["figures_note"]
    assert not list((tmp_path / "d").glob("savable_cell*.png"))
    assert all("figure" not in c["savable"] for c in few["cells"])
    same = json.loads(json.dumps(doc))
    for c in same["cells"]:
        c["savable"].pop("figure")
    same["limits"].update(figures=[], figures_note=few["limits"]["figures_note"])
    assert same == few
    by = {c["name"]: c for c in doc["checks"]}
    assert {"savable.sos", "savable.handoff"} <= set(by)
    assert by["savable.sos"]["status"] in ("estimated", "falsified", "failed")
    ho = by["savable.handoff"]
    assert ho["status"] in ("proven", "estimated", "falsified")
    if ho["status"] == "falsified":
        assert "face" in ho["message"] and "qdot" in ho["message"]
    assert doc["automaton"]["modes"] == 3 * len(doc["cells"])
    lim = doc["limits"]
    assert (lim["V_max"], lim["U_max"], lim["K"]) == (1.0, 2.0, 20.0)
    assert lim["figures"] == [f"savable_cell{i}.png" for i in range(len(doc["cells"]))]
    for cell in doc["cells"]:
        sv = cell["savable"]
        status = next(c["status"] for c in cell["checks"] if c["name"] == "savable.sos")
        assert sv["status"] == status and sv["degree"] == 4 and sv["solver"] == "CLARABEL"
        assert sv["braking_fraction"] <= sv["exact_fraction"] and sv["savable_fraction"] <= sv["exact_fraction"]
        if sv["sos_status"] == "certified":
            assert max(sv["residuals"]) <= sv["res_tol"] and min(sv["min_eigs"]) >= -sv["eig_tol"]
            assert 0 <= sv["false_positives"] <= sv["n_inside"] <= sv["n_fresh"]
        assert (tmp_path / "a" / sv["figure"]).read_bytes()[:4] == b"\x89PNG"
        if cell["target"] is None:
            assert "handoff" not in cell
            continue
        h = cell["handoff"]
        assert h["target"] == cell["target"] and h["face"] == cell["outlet"]
        assert sum(h["landing"].values()) == h["n_samples"]
        assert h["landing"]["none"] == h["domains"]["save"]["misses"] == h["misses"]
        assert h["status"] == h["domains"]["save"]["status"]
        if h["status"] == "falsified":  # the named state is not braking-savable in the target
            t = doc["cells"][h["target"]]
            tc = build_cell(t["vertices"], t["outlet"], doc["inputs"]["goal"], doc["parameters"])
            assert not braking_savable(tc, h["state"]["q"], h["state"]["qdot"], U_max=2.0)
    # the report shows the tables and the figures; `potnav report` re-renders the same Markdown
    from reports.certificate import render_all

    render_all(doc, tmp_path / "a", artefacts="all")
    md = (tmp_path / "a" / "report.md").read_text()
    assert "### Savable sets per cell" in md and "### Hand-offs per outlet" in md
    assert md.count("](savable_cell") == len(doc["cells"])
    assert main(["report", str(tmp_path / "a" / "certificate.json"), "--out", str(tmp_path / "c")]) == 0
    assert (tmp_path / "c" / "report.md").read_text() == md
    assert "Savable sets per cell" in (tmp_path / "a" / "report.html").read_text()
    # the whole automaton simulated from random starts, drawn by mode
    hyb = [c for c in doc["checks"] if c["name"] == "hybrid.runs"]
    assert len(hyb) == 1 and hyb[0]["status"] in ("estimated", "falsified")
    assert sum(hyb[0]["evidence"]["counts"].values()) == 200
    assert doc["limits"]["hybrid_figure"] == "hybrid_runs.png" and (tmp_path / "a" / "hybrid_runs.png").exists()
    assert "![hybrid runs](hybrid_runs.png)" in md and "hybrid_runs.png" not in json.dumps(few["checks"])
    # schema: the named fields are checked
    for mutate, msg in [(lambda d: d["cells"][0]["savable"].pop("fp_upper"), "fp_upper"),
                        (lambda d: d["cells"][0]["handoff"]["landing"].update(none=-1), "not >= 0"),
                        (lambda d: d["limits"].pop("K"), "'K'")]:
        d = json.loads(json.dumps(doc))
        mutate(d)
        with pytest.raises(Exception, match=msg):
            validate_certificate(d)
    with pytest.raises(Exception, match="both"):
        certify(p, goal=(3.5, 0.5), V_max=1.0)


@pytest.mark.slow
def test_envelope_speed_profile_makes_the_hand_offs_hold(tmp_path):
    """Unit field: hand-offs fail at the exit vertices; the envelope profile (slow where the flow bends) passes them."""
    p = tmp_path / "ell.wkt"
    p.write_text("POLYGON ((0 0, 4 0, 4 1, 2 1, 2 3, 0 3, 0 0))")
    kw = dict(goal=(3.5, 0.5), V_max=1.0, U_max=2.0, executor=ThreadPoolExecutor(2), fields=False)
    unit = certify(p, field_kind="unit", **kw)
    env = certify(p, field_kind="speed", speed_profile="envelope", **kw)
    hu = [c["handoff"]["status"] for c in unit["cells"] if "handoff" in c]
    he = [c["handoff"]["status"] for c in env["cells"] if "handoff" in c]
    assert "falsified" in hu and len(he) == len(hu) == len(unit["cells"]) - 1
    assert set(he) <= {"proven", "estimated"}
    assert all(c["handoff"]["speed_bound"] == "field" for c in env["cells"] if "handoff" in c)
    prof = env["limits"]["speed_profile"]
    assert prof["name"] == "envelope" and len(prof["cells"]) == len(env["cells"])
    assert all(c["check_samples"] > 0 and 0 <= c["violation_bound"] < 0.05 for c in prof["cells"])
    with pytest.raises(InputError, match="speed field"):
        certify(p, field_kind="unit", speed_profile="envelope", **kw)
    with pytest.raises(InputError, match="unknown speed profile"):
        certify(p, field_kind="speed", speed_profile="bogus", **kw)


@pytest.mark.parametrize("kind", ["wkt", "deployment"])
def test_huge_coordinates_exit_2_at_entry(tmp_path, capsys, kind):
    """1e308 coordinates used to crash deep inside (a KD-tree overflow, exit 1)."""
    if kind == "wkt":
        p = tmp_path / "huge.wkt"
        p.write_text("POLYGON ((0 0, 1e308 0, 1e308 1e308, 0 1e308, 0 0))")
        args, where = ["--goal", "1,1"], "shell"
    else:
        spec = DeploymentSpec.from_parts(SQ, successor=[1, 2, None], outlet=[1, 1, None], goal=(2.5, 0.5),
                                         goal_cell=2)
        doc = json.loads(spec.to_json())
        doc["cells"][0]["vertices"][1] = [1e300, 0.0]
        doc.pop("free_space", None)
        p = tmp_path / "dep.json"
        p.write_text(json.dumps(doc))
        args, where = [], "cells[0].vertices[1]"
    assert main(["certify", str(p), *args, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"potnav: error: {where} has the coordinate 1e+")
    assert "within +-1e+12" in err and "Traceback" not in err


class _Recording:
    """An in-process executor that keeps every submitted chunk of cell tasks."""

    def __init__(self):
        from verify.workers import InlineExecutor

        self.inner, self.chunks = InlineExecutor(), []

    def submit(self, fn, tasks):
        self.chunks.append(list(tasks))
        return self.inner.submit(fn, tasks)


def test_one_deploy_per_run_and_tasks_carry_their_cells(maze_wkt, monkeypatch):
    import dataclasses

    import potnav.deployment
    import verify.certify.driver as driver
    from verify.certify.cells import run_cell_task
    from verify.certify.driver import chunk_size

    calls = []
    real = potnav.deployment.deploy

    def counting(*args, **kwargs):
        calls.append(kwargs.get("method"))
        return real(*args, **kwargs)

    monkeypatch.setattr(potnav.deployment, "deploy", counting)  # to_deployment's import
    monkeypatch.setattr(driver, "deploy", counting)  # certify's own
    rec = _Recording()
    doc = certify(maze_wkt, goal=(9, 7), executor=rec)
    assert calls == ["auto"] and doc["summary"]["holds"]  # loaded once, not again in to_deployment
    tasks = [t for chunk in rec.chunks for t in chunk]
    n = len(doc["cells"])
    assert [t.seed for t in tasks] == list(range(n)) and all(t.cell is not None for t in tasks)
    assert len(rec.chunks) == -(-n // chunk_size(n))
    # the cell a task carries gives what a worker rebuilding it from the plain data gets
    assert [run_cell_task(dataclasses.replace(t, cell=None)) for t in tasks] == [run_cell_task(t) for t in tasks]


def test_deployment_file_is_deployed_once_after_its_checks(tmp_path, monkeypatch):
    import potnav.deployment

    spec = DeploymentSpec.from_parts(SQ, successor=[1, 2, None], outlet=[1, 1, None], goal=(2.5, 0.5), goal_cell=2)
    path = tmp_path / "dep.json"
    path.write_text(spec.to_json())
    calls = []
    real = potnav.deployment.deploy
    monkeypatch.setattr(potnav.deployment, "deploy", lambda *a, **k: calls.append(k["method"]) or real(*a, **k))
    doc = certify(path, jobs=1)
    assert calls == ["given"] and doc["summary"]["holds"]


def test_spaceex_export_is_skipped_above_its_cell_limit(tmp_path):
    spec = DeploymentSpec.from_parts(SQ, successor=[1, 2, None], outlet=[1, 1, None], goal=(2.5, 0.5), goal_cell=2)
    path = tmp_path / "dep.json"
    path.write_text(spec.to_json())
    small = certify(path, jobs=1, out=tmp_path / "a", spaceex_cells=3)
    large = certify(path, jobs=1, out=tmp_path / "b", spaceex_cells=2)
    assert small["automaton"]["files"] == ["automaton.json", "automaton.xml", "automaton.cfg"]
    assert (tmp_path / "a" / "automaton.xml").is_file() and not (tmp_path / "b" / "automaton.xml").exists()
    assert large["automaton"]["files"] == ["automaton.json"]
    assert large["automaton"]["spaceex"].startswith("SpaceEx export skipped: 3 cells > 2")
    assert {k: v for k, v in large.items() if k != "automaton"} == {k: v for k, v in small.items() if k != "automaton"}


def test_certify_phases_are_announced_in_order(maze_wkt):
    seen = []
    certify(maze_wkt, goal=(9, 7), jobs=1, phase=lambda name, total=1: seen.append((name, total)))
    names = [n for n, _ in seen]
    assert names == ["load", "decompose", "build cells", "order checks", "automaton", "cells", "certificate"]
    assert dict(seen)["cells"] == dict(seen)["build cells"] > 1


def test_goal_on_a_face_records_the_attractor_that_builds_the_goal_cell(tmp_path):
    """A goal on the face between the L-room's two cells: deploy moves it inside its cell; the certificate
    records where (``inputs.attractor``), and the goal cell rebuilt from the record (as kbounds does) builds."""
    from verify.model.cells import build_cell

    p = tmp_path / "room.wkt"
    p.write_text("POLYGON ((0 0, 4 0, 4 1, 2 1, 2 3, 0 3, 0 0))\n")
    doc = certify(p, goal=(1.0, 0.5), fields=False)
    assert all(c["status"] != "failed" for c in doc["checks"]), doc["checks"]
    entry = doc["cells"][doc["goal_cell"]]
    attractor = doc["inputs"]["attractor"]
    assert attractor != doc["inputs"]["goal"] == [1.0, 0.5]
    cell = build_cell(entry["vertices"], entry["outlet"], attractor, doc["parameters"])
    assert cell.is_goal
    with pytest.raises(InputError, match="not strictly inside"):
        build_cell(entry["vertices"], entry["outlet"], doc["inputs"]["goal"], doc["parameters"])
