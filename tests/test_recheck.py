"""verify.recheck: the standalone checker confirms what certify proves and rejects broken certificates."""

import ast
import copy
import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import shapely

from helpers import DATA, ROOT
from potnav import FreeSpace, deploy
from potnav.examples import maze
import verify.recheck as rc
from verify.certify.driver import certify
from verify.cli import main as potnav_main
from verify.checks.handoff import check_handoffs
from verify.result import plain

SQ = [[[0, 0], [1, 0], [1, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]], [[2, 0], [3, 0], [3, 1], [2, 1]]]
ALLOWED = {"__future__", "argparse", "base64", "binascii", "dataclasses", "fractions", "gzip", "itertools", "json", "math",
           "pathlib", "sys", "zlib", "numpy"}


@pytest.fixture(scope="module")
def maze_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("maze")
    p = out / "maze.wkt"
    p.write_text(shapely.to_wkt(maze().free_space.geometry))
    certify(p, goal=(9, 7), executor=ThreadPoolExecutor(2), out=out / "cert")
    return out / "cert"


@pytest.fixture
def maze_doc(maze_dir):
    return json.loads((maze_dir / "certificate.json").read_text())


def _verdicts(doc, base=None) -> dict:
    return {v.name: v for v in rc.recheck(doc, base=base)}


def _sq_deployment(tmp_path):
    p = tmp_path / "dep.json"
    p.write_text(json.dumps({"format": "potnav-deployment", "version": 1, "goal": [2.5, 0.5], "goal_cell": 2,
                             "cells": [{"vertices": c, "successor": s, "outlet": o}
                                       for c, s, o in zip(SQ, [1, 2, None], [1, 1, None])]}))
    return p


@pytest.mark.parametrize("path", sorted((ROOT / "verify" / "recheck").glob("*.py")), ids=lambda p: p.name)
def test_imports_only_the_standard_library_numpy_and_itself(path):
    tree = ast.parse(path.read_text())
    names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not any(isinstance(n, ast.ImportFrom) and n.level for n in ast.walk(tree))  # no relative import
    ours = {n for n in names if n == "verify.recheck" or n.startswith("verify.recheck.")}
    assert {n.split(".")[0] for n in names - ours} <= ALLOWED, names - ours
    calls = {n.func.id for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}
    assert not calls & {"__import__", "eval", "exec", "compile"}
    assert len(path.read_text().splitlines()) <= 600


def test_maze_certificate_is_confirmed(maze_dir, capsys):
    assert rc.main([str(maze_dir / "certificate.json")]) == 0
    v = rc.recheck_file(maze_dir / "certificate.json")
    by = {x.name: x.verdict for x in v}
    for name in ("geometry.goal", "geometry.decomposition", "order.in_tree", "order.complete", "order.outlets",
                 "automaton.partial_order", "automaton.guards"):
        assert by[name] == rc.CONFIRMED, name
    assert by["field.boundary_orthogonal"] == "not a proof (estimated)"
    out = capsys.readouterr().out
    assert "geometry.decomposition" in out and "7 confirmed, 0 rejected" in out


def test_arena_certificate_is_confirmed(tmp_path):
    doc = certify(DATA / "arena.mesh", goal=(24.5, 24.5), executor=ThreadPoolExecutor(2))
    v = _verdicts(doc)
    proven = [c["name"] for c in doc["checks"] if c["status"] == "proven"]
    assert proven and all(v[n].verdict == rc.CONFIRMED for n in proven if not n.startswith("automaton."))
    assert all(x.verdict != rc.CONFIRMED for x in v.values() if x.verdict.startswith("not a proof"))


@pytest.mark.parametrize("cell, vertex, dx, dy", [(0, 0, 1e-6, 0.0), (3, 2, 0.0, -1e-6), (5, 1, 1e-6, 1e-6)])
def test_a_cell_nudged_by_1e_6_is_rejected(maze_doc, cell, vertex, dx, dy):
    p = maze_doc["cells"][cell]["vertices"][vertex]
    p[0] += dx
    p[1] += dy
    v = _verdicts(maze_doc)["geometry.decomposition"]
    assert v.verdict == rc.REJECTED, v
    assert "not a partition" in v.reason or "not convex" in v.reason


def test_a_reflex_vertex_of_180_plus_a_hair_is_rejected(maze_doc):
    c = maze_doc["cells"][2]["vertices"]
    a, b = c[0], c[1]
    mid = [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2]
    c.insert(1, mid)  # a collinear vertex is fine ...
    assert _verdicts(maze_doc)["geometry.decomposition"].verdict == rc.CONFIRMED
    (nx, ny) = (-(b[1] - a[1]), b[0] - a[0])  # ... pushed inward by 1e-9 it is a reflex vertex
    c[1] = [mid[0] + 1e-9 * nx, mid[1] + 1e-9 * ny]
    v = _verdicts(maze_doc)["geometry.decomposition"]
    assert v.verdict == rc.REJECTED and "not convex" in v.reason


def test_an_uncovered_square_is_rejected(maze_doc):
    ring = maze_doc["free_space"]["parts"][0]["rings"][0]  # a tiny notch added to the free space
    i = next(k for k in range(len(ring)) if ring[k] == [10.0, 0.0])
    ring[i:i + 1] = [[10.0, 0.0], [10.0, 1.0], [10.0 + 2.5e-4, 1.0], [10.0 + 2.5e-4, 1.0 + 2.5e-4],
                     [10.0, 1.0 + 2.5e-4]]
    v = _verdicts(maze_doc)["geometry.decomposition"]
    assert v.verdict == rc.REJECTED and "not a partition" in v.reason


def test_overlapping_cells_are_rejected(maze_doc):
    maze_doc["cells"].append({"id": 11, "vertices": maze_doc["cells"][4]["vertices"], "outlet": None, "target": 5})
    assert _verdicts(maze_doc)["geometry.decomposition"].verdict == rc.REJECTED


def test_an_outlet_moved_is_rejected(maze_doc):
    c = next(c for c in maze_doc["cells"] if c["outlet"] is not None)
    c["outlet"] = (c["outlet"] + 1) % len(c["vertices"])
    v = _verdicts(maze_doc)["order.outlets"]
    assert v.verdict == rc.REJECTED, v


def test_an_outlet_shared_only_in_part_is_rejected():
    cells = [[[0, 0], [1, 0], [1, 2], [0, 2]], [[1, 0], [2, 0], [2, 1], [1, 1]], [[1, 1], [2, 1], [2, 2], [1, 2]]]
    doc = {"format": "potnav-certificate", "inputs": {"goal": [1.5, 0.5]}, "goal_cell": 1,
           "cells": [{"vertices": c, "target": t, "outlet": o} for c, t, o in zip(cells, [1, None, 1], [1, None, 0])],
           "free_space": {"parts": [{"component": 0, "rings": [[[0, 0], [2, 0], [2, 2], [0, 2]]]}]},
           "checks": [{"name": n, "status": "proven"} for n in ("geometry.decomposition", "order.outlets")]}
    v = _verdicts(doc)
    assert v["geometry.decomposition"].verdict == rc.CONFIRMED
    assert v["order.outlets"].verdict == rc.REJECTED and "not wholly shared" in v["order.outlets"].reason
    doc["cells"][2]["outlet"] = 3  # cell 2's face 3 is on x = 1, shared with cell 0, not its target
    assert "not wholly shared" in _verdicts(doc)["order.outlets"].reason


def test_a_successor_cycle_is_rejected(maze_doc):
    cells = maze_doc["cells"]
    a = next(c for c in cells if c["target"] is not None and c["target"] != maze_doc["goal_cell"])
    cells[a["target"]]["target"] = a["id"]
    v = _verdicts(maze_doc)
    assert v["order.in_tree"].verdict == rc.REJECTED and "cycle" in v["order.in_tree"].reason
    assert v["order.complete"].verdict == rc.REJECTED


def test_a_stray_root_and_a_goal_successor_are_rejected(maze_doc):
    doc = copy.deepcopy(maze_doc)
    doc["cells"][0]["target"] = None
    assert "without a successor" in _verdicts(doc)["order.in_tree"].reason
    maze_doc["cells"][maze_doc["goal_cell"]]["target"] = 0
    assert "has a successor" in _verdicts(maze_doc)["order.in_tree"].reason


def test_a_goal_outside_is_rejected(maze_doc):
    maze_doc["inputs"]["goal"] = [3.25, 1.0]  # inside the wall
    assert _verdicts(maze_doc)["geometry.goal"].verdict == rc.REJECTED


def test_the_automaton_claims_read_automaton_json(maze_dir, maze_doc, tmp_path):
    assert _verdicts(maze_doc)["automaton.guards"].verdict == rc.NOT_RECHECKABLE  # no folder given
    a = json.loads((maze_dir / "automaton.json").read_text())
    t = next(t for t in a["transitions"] if t["source"].split(".")[0] != t["target"].split(".")[0])
    src, dst = (int(t[k].split(".")[0][1:]) for k in ("source", "target"))
    t["target"] = f"c{next(i for i in range(11) if i not in (src, dst))}.nominal"  # a jump into a non-target
    (tmp_path / "automaton.json").write_text(json.dumps(a))
    v = _verdicts(maze_doc, base=tmp_path)
    assert v["automaton.guards"].verdict == rc.REJECTED and v["automaton.partial_order"].verdict == rc.CONFIRMED


def test_estimated_and_falsified_claims_are_never_confirmed(maze_doc):
    for c in maze_doc["checks"]:
        c["status"] = "estimated"
    v = rc.recheck(maze_doc)
    assert v and all(x.verdict == "not a proof (estimated)" for x in v)


def test_a_certificate_without_the_free_space_is_not_rechecked(maze_doc):
    del maze_doc["free_space"]
    v = _verdicts(maze_doc)
    assert v["geometry.decomposition"].verdict == rc.NOT_RECHECKABLE
    assert v["order.in_tree"].verdict == rc.CONFIRMED


def test_an_unknown_proven_claim_is_not_rechecked(maze_doc):
    maze_doc["checks"].append({"name": "field.magic", "status": "proven", "message": ""})
    assert _verdicts(maze_doc)["field.magic"].verdict == rc.NOT_RECHECKABLE


@pytest.mark.parametrize("text, word", [
    ("{", "not JSON"),
    ("[]", "not a potnav certificate"),
    ('{"format": "potnav-certificate", "checks": [], "cells": []}', "no cells"),
    ('{"format": "potnav-certificate", "checks": [], "cells": [{"vertices": [[0, 0], [1, NaN], [1, 1]]}]}',
     "finite"),
    ('{"format": "potnav-certificate", "goal_cell": 7, "checks": [{"name": "order.in_tree", "status": "proven"}],'
     ' "cells": [{"vertices": [[0, 0], [1, 0], [1, 1]], "target": null}]}', "goal_cell"),
    ("[" * 100000 + "]" * 100000, "not"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, text, word):
    p = tmp_path / "certificate.json"
    p.write_text(text)
    assert potnav_main(["recheck", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("potnav: error:") and word in err and len(err.strip().splitlines()) == 1


def test_missing_file_exits_2(tmp_path, capsys):
    assert rc.main([str(tmp_path / "none.json")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_potnav_recheck_exits_1_on_a_rejected_claim(maze_dir, tmp_path, capsys):
    doc = json.loads((maze_dir / "certificate.json").read_text())
    doc["cells"][0]["vertices"][0][0] += 1e-6
    (tmp_path / "certificate.json").write_text(json.dumps(doc))
    assert potnav_main(["recheck", str(tmp_path / "certificate.json")]) == 1
    assert "rejected" in capsys.readouterr().out
    assert potnav_main(["recheck", str(maze_dir / "certificate.json")]) == 0


@pytest.mark.slow
def test_gain_claims_of_three_squares_are_confirmed_and_rejected_when_broken(tmp_path):
    """More in tests/test_recheck_gain.py (the L-room: an outlet cell and the goal cell)."""
    doc = certify(_sq_deployment(tmp_path), gain={}, fields=False, executor=ThreadPoolExecutor(2))
    v = _verdicts(doc)["gain.orientation"]
    assert v.verdict == rc.CONFIRMED, v.reason
    doc["cells"][0]["gain"]["K_min"] *= 0.99  # a K_min lowered by 1 %: its check and gap disagree
    v = _verdicts(doc)["gain.orientation"]
    assert v.verdict == rc.REJECTED and "cell 0" in v.reason


@pytest.fixture(scope="module")
def sq_limits(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sq")
    return certify(_sq_deployment(tmp), V_max=1.0, U_max=2.0, hybrid_runs=0, fields=False,
                   executor=ThreadPoolExecutor(2))


def test_evidence_is_stored_once(sq_limits):
    """Per-cell evidence lives in ``cells[i].checks`` / ``cells[i].handoff``; merged checks point there."""
    merged = {c["name"]: c for c in sq_limits["checks"]}
    for c in merged.values():
        assert "per_cell" not in c["evidence"], c["name"]
    h = merged["savable.handoff"]["evidence"]
    assert h["stored_in"] == "cells[i].handoff" and h["n_cells"] == 2 and h["worst_cell"] in (0, 1)
    per = [r for cell in sq_limits["cells"] for r in cell["checks"] if r["name"] in merged]
    assert per and all(merged[r["name"]]["evidence"]["stored_in"] == "cells[i].checks" for r in per)
    text = json.dumps(sq_limits["cells"][0]["handoff"]["proof"], sort_keys=True)
    assert json.dumps(sq_limits, sort_keys=True).count(text) == 1  # the proof once, in the cell's entry
    assert _verdicts(sq_limits)["savable.handoff"].verdict == rc.CONFIRMED


def _gram_index(g, e1, e2):
    """Position of Gram entry (e1, e2) in the recorded upper triangle."""
    E = [tuple(int(v) for v in e.split(",")) for e in g["exponents"].split(";")]
    n = sum(sum(e) <= 2 for e in E)
    a, b = sorted((E.index(e1), E.index(e2)))
    return a * n - a * (a - 1) // 2 + (b - a)


@pytest.mark.slow
def test_sos_containment_is_confirmed_and_a_negative_gram_eigenvalue_is_rejected(sq_limits):
    doc = copy.deepcopy(sq_limits)
    assert all(c["savable"]["sos_status"] == "certified" for c in doc["cells"])
    assert _verdicts(doc)["savable.sos.containment"].verdict == rc.CONFIRMED
    assert _verdicts(doc)["savable.sos"].verdict == "not a proof (estimated)"
    g = doc["cells"][1]["savable"]["gram"]
    Q = [float(x) for x in g["grams"][0].split()]
    one, x, xx = (0, 0, 0, 0), (1, 0, 0, 0), (2, 0, 0, 0)
    Q[_gram_index(g, one, xx)] += 10.0  # 1 * x^2 and x * x are the same monomial: the polynomial is unchanged,
    Q[_gram_index(g, x, x)] -= 20.0  # but the diagonal entry of x is negative
    g["grams"][0] = " ".join(map(repr, Q))
    v = _verdicts(doc)["savable.sos.containment"]
    assert v.verdict == rc.REJECTED and "not PSD" in v.reason


@pytest.mark.slow
def test_sos_residual_and_faces_are_rechecked(sq_limits):
    doc = copy.deepcopy(sq_limits)
    g = doc["cells"][0]["savable"]["gram"]
    p = [float(x) for x in g["p"].split()]
    p[3] += 1e-3  # p no longer matches the Gram matrices
    g["p"] = " ".join(map(repr, p))
    assert "residual" in _verdicts(doc)["savable.sos.containment"].reason
    doc = copy.deepcopy(sq_limits)
    t = [float(x) for x in doc["cells"][0]["savable"]["gram"]["targets"][0].split()]
    t[0] += 1e-3  # a face line moved outward: containment in a larger set only
    doc["cells"][0]["savable"]["gram"]["targets"][0] = " ".join(map(repr, t))
    assert "not a face line" in _verdicts(doc)["savable.sos.containment"].reason
    del doc["cells"][0]["savable"]["gram"]
    assert _verdicts(doc)["savable.sos.containment"].verdict == rc.NOT_RECHECKABLE


@pytest.mark.slow
def test_maze_with_limits_has_nothing_rejected(tmp_path):
    p = tmp_path / "maze.wkt"
    p.write_text(shapely.to_wkt(maze().free_space.geometry))
    doc = certify(p, goal=(9, 7), V_max=1.5, U_max=40.0, K=20.0, executor=ThreadPoolExecutor(2), out=tmp_path / "o",
                  hybrid_runs=0, figures=False)
    v = rc.recheck_file(tmp_path / "o" / "certificate.json")
    assert not [x for x in v if x.verdict == rc.REJECTED]
    by = {x.name: x.verdict for x in v}
    assert by["geometry.decomposition"] == rc.CONFIRMED and by["savable.sos.containment"] == rc.CONFIRMED
    assert len(v) >= len(doc["checks"])
    proven = [c["id"] for c in doc["cells"] if (c.get("handoff") or {}).get("status") == "proven"]
    assert proven and rc.CONFIRMED in (by.get("savable.handoff"), by.get("savable.handoff.outlets")), by


def test_coordinates_near_the_float_limits_are_exact():
    big = [[0.0, 0.0], [1e300, 0.0], [1e300, 1e300], [0.0, 1e300]]
    doc = {"format": "potnav-certificate", "goal_cell": 0, "inputs": {"goal": [1e-300, 1e-300]},
           "cells": [{"vertices": big, "target": None, "outlet": None}],
           "free_space": {"parts": [{"component": 0, "rings": [[p[:] for p in big]]}]},
           "checks": [{"name": n, "status": "proven"} for n in ("geometry.goal", "geometry.decomposition")]}
    assert {v.verdict for v in rc.recheck(doc)} == {rc.CONFIRMED}
    big[2] = [1e300, 1e300 * (1 + 2 ** -52)]
    assert _verdicts(doc)["geometry.decomposition"].verdict == rc.REJECTED


# ------------------------------------------------------------------ savable.handoff from the recorded proofs
def _handoff_doc(fs, goal, *, U, V) -> dict:
    """A certificate of the deployment's geometry and its hand-off checks (what recheck reads of certify's)."""
    dep = deploy(fs, goal)
    results = check_handoffs(dep, U_max=U, V_max=V, n_samples=200, n_excluded=200)
    cells = [{"id": i, "vertices": c.vertices.tolist(), "outlet": c.outlet, "target": dep.successor[i]}
             for i, c in enumerate(dep.cells)]
    for r in results:
        cells[r.cells[0]]["handoff"] = plain({**r.evidence, "status": r.status})
    status = min((r.status for r in results), key=["falsified", "estimated", "proven"].index)
    return {"format": "potnav-certificate", "goal_cell": dep.goal_cell, "inputs": {"goal": list(goal)},
            "limits": {"U_max": U, "V_max": V}, "cells": cells,
            "checks": [{"name": "savable.handoff", "status": status, "message": ""}]}


def _strip(geometry_doc: dict) -> dict:
    return json.loads(json.dumps(geometry_doc))  # through JSON, as a certificate file is read


@pytest.fixture(scope="module")
def sq_handoffs():
    fs = FreeSpace(shapely.box(0, 0, 3, 1), cells=tuple(np.array(c, dtype=float) for c in SQ))
    return _strip(_handoff_doc(fs, (2.5, 0.5), U=10.0, V=1.0))


def test_proven_handoffs_are_confirmed_from_the_recorded_proofs(sq_handoffs):
    assert [c["handoff"]["status"] for c in sq_handoffs["cells"][:2]] == ["proven", "proven"]
    v = _verdicts(sq_handoffs)["savable.handoff"]
    assert v.verdict == rc.CONFIRMED and "2 outlets" in v.reason, v


def _proof(doc, i=0):
    return doc["cells"][i]["handoff"]["proof"]


@pytest.mark.parametrize("breakage, word", [
    ("box removed", "unproven"),  # the first piece and its leading edge: the outlet next to vertex a is not covered
    ("radius shrunk", "unproven"),  # the stated neighbourhood no longer holds the unproven end
    ("margin flipped", "margin bound"),  # a recorded margin below -tol: the evidence contradicts 'proven'
    ("margin raised", "margin bound"),  # a recorded margin above what its enclosure shows
    ("enclosure flipped", "not inside the recorded enclosure"),  # a field rectangle pointing back into the cell
    ("pieces shuffled", "increasing"),
    ("outlet moved", "not its outlet face"),
    ("vertices swapped", "not its outlet face"),  # the radii stated at the other vertices
    ("faster", "not the certificate's"),  # the proof is for another V_max than the certificate states
])
def test_broken_handoff_proofs_are_rejected(sq_handoffs, breakage, word):
    doc = copy.deepcopy(sq_handoffs)
    p, h = _proof(doc), doc["cells"][0]["handoff"]
    k = len(p["X"]) // 2
    if breakage == "box removed":
        del p["X"][0], p["margin"][0], p["edges"][0]
    elif breakage == "radius shrunk":
        for e in (p["excluded"][1], h["excluded"][1]):
            e["radius"] *= 0.5
    elif breakage == "margin flipped":
        p["margin"][k] = -p["margin"][k] - 1e-3
    elif breakage == "margin raised":
        p["margin"][k] += 1.0
    elif breakage == "enclosure flipped":
        x0, x1, y0, y1 = p["X"][k]
        p["X"][k] = [-x1, -x0, -y1, -y0]
    elif breakage == "pieces shuffled":
        p["edges"][k], p["edges"][k + 1] = p["edges"][k + 1], p["edges"][k]
    elif breakage == "outlet moved":
        p["outlet"][0] = [1.0, 0.5]
    elif breakage == "vertices swapped":
        p["excluded"][0]["vertex"], p["excluded"][1]["vertex"] = p["excluded"][1]["vertex"], p["excluded"][0]["vertex"]
    else:
        p["V_max"] = 2.0
    v = _verdicts(doc)["savable.handoff"]
    assert v.verdict == rc.REJECTED and word in v.reason, v


def test_a_failed_proof_marked_proven_is_rejected():
    """A narrowing target: the proof fails inside the outlet; 'proven' with flipped margins is rejected."""
    src = np.array([[-1.0, 0.0], [0.0, 0.0], [0.0, 1.0], [-1.0, 1.0]])
    tgt = np.array([[0.0, 0.0], [1.0, 0.3], [1.0, 0.7], [0.0, 1.0]])
    fs = FreeSpace(shapely.union_all([shapely.Polygon(src), shapely.Polygon(tgt)]), cells=(src, tgt))
    doc = _strip(_handoff_doc(fs, (0.8, 0.5), U=1.0, V=2.0))
    h = doc["cells"][0]["handoff"]
    assert h["status"] != "proven" and not h["proof"]["proven"] and min(h["proof"]["margin"]) < -1e-3
    assert _verdicts(doc)["savable.handoff"].verdict == "not a proof (falsified)"
    h["status"], doc["checks"][0]["status"] = "proven", "proven"
    h["proof"]["margin"] = [abs(m) for m in h["proof"]["margin"]]
    v = _verdicts(doc)["savable.handoff"]
    assert v.verdict == rc.REJECTED and "margin bound" in v.reason, v


def test_proven_outlets_are_rechecked_when_the_whole_claim_is_not(sq_handoffs):
    doc = copy.deepcopy(sq_handoffs)
    doc["checks"][0]["status"] = doc["cells"][1]["handoff"]["status"] = "falsified"
    v = _verdicts(doc)
    assert v["savable.handoff"].verdict == "not a proof (falsified)"
    assert v["savable.handoff.outlets"].verdict == rc.CONFIRMED and "1 outlets" in v["savable.handoff.outlets"].reason
    _proof(doc)["margin"][0] = -1.0
    assert _verdicts(doc)["savable.handoff.outlets"].verdict == rc.REJECTED
    doc["cells"][0]["handoff"]["proof"] = None
    assert _verdicts(doc)["savable.handoff.outlets"].verdict == rc.NOT_RECHECKABLE


@pytest.mark.slow
def test_every_proven_handoff_of_arena_merged_is_confirmed():
    """arena-merged.mesh, goal in cell 31, V_max 1.5, U_max 40: certify's hand-off proofs, each re-decided."""
    fs = FreeSpace.from_mesh(DATA / "arena-merged.mesh")
    doc = _strip(_handoff_doc(fs, (40.5, 25.5), U=40.0, V=1.5))
    _check_enclosure(doc, deploy(fs, (40.5, 25.5)), n=5)
    proven = [i for i, c in enumerate(doc["cells"]) if (c.get("handoff") or {}).get("status") == "proven"]
    assert len(proven) >= 30
    v = _verdicts(doc)
    claim = v.get("savable.handoff.outlets", v["savable.handoff"])
    assert claim.verdict == rc.CONFIRMED and f"{len(proven)} outlets" in claim.reason, claim
    assert "re-enclosed here" in claim.reason


# ------------------------------------------------------------------ the field re-enclosed (verify.recheck.enclosure)
def _mp_field(F, q, digits=50):
    """The exact-real gradient field of the recorded parameters at ``q``, in mpmath (a third implementation)."""
    import mpmath as mp

    with mp.workdps(digits):
        c, (r00, r01, r10, r11) = [mp.mpf(v) for v in F["center"]], [mp.mpf(v) for v in F["rotation"]]
        r = mp.matrix([mp.mpf(q[0]) - c[0], mp.mpf(q[1]) - c[1]])
        R = mp.matrix([[r00, r01], [r10, r11]])
        lines = [mp.matrix([mp.mpf(a), mp.mpf(b)]) for a, b in F["m"]]
        d = [1 + (m.T * r)[0] for m in lines]
        beta = mp.mpf(F["g"]) * mp.fprod(d)
        grad_beta = sum((lines[i] * mp.mpf(F["g"]) * mp.fprod(d[:i] + d[i + 1:]) for i in range(len(d))),
                        mp.matrix([0, 0]))
        t = mp.norm(r)
        w = t + beta
        p = R * r / w
        J = (R - p * (r / t + grad_beta).T) / w
        E = [mp.mpc(*map(mp.mpf, e)) for e in F["E"]]
        fp = 1 / (E[0] - mp.mpc(p[0], p[1])) - 1 / (E[1] - mp.mpc(p[0], p[1]))
        g = mp.matrix([mp.mpf(F["k"]) * fp.imag, mp.mpf(F["k"]) * fp.real])
        return [-(J.T * g)[k] for k in range(2)]


@pytest.fixture(scope="module")
def turned_handoffs():
    """The three squares turned by 0.5 rad: non-dyadic vertices, no outlet along an axis."""
    c, s = np.cos(0.5), np.sin(0.5)
    cells = tuple(np.array(q, dtype=float) @ np.array([[c, s], [-s, c]]) for q in SQ)
    fs = FreeSpace(shapely.union_all([shapely.Polygon(q) for q in cells]), cells=cells)
    goal = np.array([2.5, 0.5]) @ np.array([[c, s], [-s, c]])
    return _strip(_handoff_doc(fs, tuple(goal), U=10.0, V=1.0)), deploy(fs, tuple(goal))


def _outlet_cells(doc):
    return [(i, c) for i, c in enumerate(doc["cells"]) if (c.get("handoff") or {}).get("proof")]


def _check_enclosure(doc, dep, n=20):
    """At points of every outlet (two 1e-6 from the exit vertices): a point enclosure holds the 60-digit field
    and, far from the vertices, is tight and agrees with potnav's float field (built from the same vertices)."""
    from verify.recheck.enclosure import segment_field

    rng = np.random.default_rng(1)
    for i, c in _outlet_cells(doc):
        F, (a, b) = c["handoff"]["proof"]["field"], c["handoff"]["proof"]["outlet"]
        t = np.concatenate([rng.uniform(0.05, 0.95, n), [1e-6, 1 - 1e-6]])
        lo0, hi0, lo1, hi1 = segment_field(F, a, b, t, t)
        q = np.asarray(a) + t[:, None] * (np.asarray(b) - np.asarray(a))
        X = dep.cells[i].field(q, kind="gradient")
        size, far = np.hypot(*X.T)[:n], slice(0, n)
        assert np.all(np.hypot(hi0 - lo0, hi1 - lo1)[far] <= 1e-9 * size), i  # tight
        for k, (lo, hi) in enumerate(((lo0, hi0), (lo1, hi1))):
            assert np.all(np.abs(X[far, k] - 0.5 * (lo + hi)[far]) <= 0.5 * (hi - lo)[far] + 1e-12 * size), i
        for j in (0, n, n + 1):  # one far point, both near ones: the 60-digit field inside, exactly
            ref = _mp_field(F, q[j], digits=60)
            assert lo0[j] <= ref[0] <= hi0[j] and lo1[j] <= ref[1] <= hi1[j], (i, j, ref, lo0[j], hi0[j])


def test_the_enclosure_holds_the_field_of_potnav_and_of_mpmath(turned_handoffs):
    doc, dep = turned_handoffs
    _check_enclosure(doc, dep)
    v = _verdicts(doc)["savable.handoff"]
    assert v.verdict == rc.CONFIRMED and "re-enclosed here" in v.reason, v


def test_a_field_rectangle_shrunk_by_a_little_is_rejected(sq_handoffs):
    """X_k's upper bound of the normal component set 1e-9 (relative) below the field's largest value: rejected."""
    doc = copy.deepcopy(sq_handoffs)
    p = _proof(doc)
    k = len(p["X"]) // 3
    t = p["edges"][k:k + 2]
    (a, b), F = p["outlet"], p["field"]
    ends = [_mp_field(F, [a[j] + s * (b[j] - a[j]) for j in range(2)], digits=30) for s in np.linspace(*t, 65)]
    j = int(abs(ends[0][1]) > abs(ends[0][0]))  # the outlet is vertical: X0 is the normal component
    top = float(max(e[j] for e in ends))
    assert p["X"][k][2 * j + 1] >= top  # the recorded rectangle holds the field
    p["X"][k][2 * j + 1] = top - 1e-9 * abs(top)
    v = _verdicts(doc)["savable.handoff"]
    assert v.verdict == rc.REJECTED and f"piece {k} " in v.reason and "not inside" in v.reason, v


@pytest.mark.parametrize("change, word", [
    (lambda F: F.update(center=[F["center"][0] + 1e-3, F["center"][1]],  # the same lines seen from elsewhere
                        m=[[x / (1 + 1e-3 * x), y / (1 + 1e-3 * x)] for x, y in F["m"]]), "analytic centre"),
    (lambda F: F["E"].reverse(), "exit points"),
    (lambda F: F.__setitem__("g", 2 * F["g"]), "scale"),
    (lambda F: F["m"].pop(), "face of the cell"),
    (lambda F: F.__setitem__("epsilon", 10.0), "blend radius"),
])
def test_a_field_that_is_not_the_cells_is_rejected(sq_handoffs, change, word):
    doc = copy.deepcopy(sq_handoffs)
    change(_proof(doc)["field"])
    v = _verdicts(doc)["savable.handoff"]
    assert v.verdict == rc.REJECTED and "not the cell's" in v.reason and word in v.reason, v


def test_a_proof_without_its_field_is_not_rechecked(sq_handoffs, tmp_path, capsys):
    doc = copy.deepcopy(sq_handoffs)
    del _proof(doc)["field"]
    v = _verdicts(doc)["savable.handoff"]
    assert v.verdict == rc.NOT_RECHECKABLE and "proof.field" in v.reason
    _proof(doc)["field"] = {"center": "here"}  # malformed: one line, exit 2
    (tmp_path / "certificate.json").write_text(json.dumps(doc))
    assert potnav_main(["recheck", str(tmp_path / "certificate.json")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("potnav: error:") and len(err.strip().splitlines()) == 1


def test_python_m_verify_recheck_runs(maze_dir):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "verify.recheck", str(maze_dir / "certificate.json")],
                       capture_output=True, text=True, cwd=ROOT, env={"PYTHONPATH": str(ROOT)}, check=False)
    assert r.returncode == 0 and "7 confirmed, 0 rejected" in r.stdout, r.stderr


def test_the_enclosure_holds_the_60_digit_field_on_random_cells_near_the_exit_vertices():
    """Random convex cells (hulls of random points), points 1e-12 ... 1e-1 (of the outlet) from an exit vertex."""
    from potnav.cell import Cell
    from verify.checks.handoff import field_parameters
    from verify.recheck.enclosure import segment_field

    rng = np.random.default_rng(7)
    for _ in range(6):
        hull = shapely.MultiPoint(rng.uniform(-3, 3, (9, 2))).convex_hull
        v = np.array(hull.exterior.coords)[:-1][::-1]  # counter-clockwise
        v = v if shapely.Polygon(v).exterior.is_ccw else v[::-1]
        f = int(rng.integers(len(v)))
        F = field_parameters(Cell.build(v, outlet=f))
        a, b = v[f].tolist(), v[(f + 1) % len(v)].tolist()
        t = np.concatenate([10.0 ** rng.uniform(-12, -1, 4), 1 - 10.0 ** rng.uniform(-12, -1, 4)])
        lo0, hi0, lo1, hi1 = segment_field(F, a, b, t, t)
        for j, s in enumerate(t):
            ref = _mp_field(F, [a[k] + s * (b[k] - a[k]) for k in range(2)], digits=60)
            assert lo0[j] <= ref[0] <= hi0[j] and lo1[j] <= ref[1] <= hi1[j], (v, f, s)


def test_a_rectangle_tighter_than_one_enclosure_is_confirmed_by_bisection(turned_handoffs):
    """X_k replaced by the hull of the enclosures of its 8 parts: one enclosure sticks out, the parts do not."""
    from verify.recheck.enclosure import segment_field
    from verify.recheck.handoff import uncovered_pieces

    doc = copy.deepcopy(turned_handoffs[0])
    p = _proof(doc)
    k = int(np.argmax(np.diff(p["edges"])))  # the longest piece
    s = np.linspace(p["edges"][k], p["edges"][k + 1], 9)
    E = np.array(segment_field(p["field"], *p["outlet"], s[:-1], s[1:]))
    p["X"][k] = [E[0].min(), E[1].max(), E[2].min(), E[3].max()]
    one = [p["edges"][k], p["edges"][k + 1]]
    assert uncovered_pieces(p["field"], *p["outlet"], one, [p["X"][k]], depth=0).size == 1
    assert uncovered_pieces(p["field"], *p["outlet"], one, [p["X"][k]], depth=3).size == 0
    assert _verdicts(doc)["savable.handoff"].verdict == rc.CONFIRMED
