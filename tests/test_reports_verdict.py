"""The verdict of a certificate (reports.verdict): per-cell worst status, K against K_min, fields."""

from __future__ import annotations

import copy
import json

import pytest

from reports.verdict import cell_status, gain_verdict, verdict, verdict_lines
from tests.reports_fixtures import load_fixture

room = load_fixture("cert_room_gain.json")  # see tests/reports_fixtures.py
maze_limits = load_fixture("cert_maze_limits.json")


def test_the_hand_off_failure_is_the_cells_status():
    assert maze_limits["cells"][1]["handoff"]["status"] == "falsified"
    assert cell_status(maze_limits)[1][0] == "falsified"
    only = copy.deepcopy(maze_limits)  # the hand-off alone: the cell's own checks hold, no check names it
    for ch in only["cells"][1]["checks"]:
        ch["status"] = "estimated"
    for ch in only["checks"]:
        ch["cells"] = []
    assert cell_status(only)[1] == ("falsified", "savable.handoff")
    v = verdict(maze_limits)
    assert v["answer"] == "no" and v["exit_code"] == 1
    assert v["worst_cell"]["status"] == "falsified"
    assert f"worst cell {v['worst_cell']['id']}" in v["headline"]
    assert v["K"] == 20.0 and v["field_kind"] == "unit"  # recorded in limits
    assert v["limits"] == {"V_max": 1.5, "U_max": 40.0}


def test_a_document_level_check_naming_a_cell_sets_its_status():
    doc = {"summary": {"holds": False}, "cells": [{"id": 0, "checks": [{"name": "f", "status": "proven"}]},
                                                  {"id": 1, "checks": [{"name": "f", "status": "proven"}]}],
           "checks": [{"name": "hybrid.runs", "status": "falsified", "cells": [1]},
                      {"name": "geometry.decomposition", "status": "failed", "cells": []}]}
    v = verdict(doc)
    assert [c["status"] for c in v["cells"]] == ["proven", "falsified"]
    assert v["worst_cell"] == {"id": 1, "status": "falsified", "check": "hybrid.runs", "gain": None, "K_min": None}
    assert v["deployment_checks"] == [{"name": "geometry.decomposition", "status": "failed"}]
    assert v["counts"]["falsified"] == 1 and v["counts"]["proven"] == 1


def test_gain_against_the_deployments_K():
    v = verdict(room, K=20.0, field_kind="unit")
    assert v["answer"] == "no" and v["exit_code"] == 1
    g = v["gain"]
    assert g["verdict"] == "insufficient" and g["insufficient"] == [0, 1]
    assert g["cell"] == 1 and g["K_min_max"] == pytest.approx(1763.33, abs=0.01)
    assert v["worst_cell"]["id"] == 1  # the largest K_min among equally estimated cells
    assert "cell 1" in v["headline"] and "1763" in v["headline"]
    big = verdict(room, K=5000.0, field_kind="unit")
    assert big["gain"]["verdict"] == "sufficient" and big["answer"] == "estimated" and big["exit_code"] == 0
    mid = verdict(room, K=1000.0, field_kind="unit")
    assert mid["gain"]["insufficient"] == [1] and mid["gain"]["below_found"] == [1]
    unknown = verdict(room)  # K recorded only in the e-decay entries: 20
    assert unknown["K"] == 20.0


def test_K_between_the_falsifier_and_the_bound_is_insufficient_but_not_refuted():
    g = {"K_min": 200.0, "K_found": 190.0, "status": "proven"}
    assert gain_verdict(g, 195.0) == "insufficient" and gain_verdict(g, 200.0) == "insufficient"
    assert gain_verdict(g, 200.0001) == "sufficient"
    assert gain_verdict({**g, "status": "unknown"}, 1e9) == "unknown"
    assert gain_verdict({**g, "K_min": "inf"}, 1e9) == "unknown"
    doc = {"summary": {"holds": True}, "checks": [],
           "cells": [{"id": 0, "checks": [{"name": "gain.orientation", "status": "proven"}], "gain": g}]}
    v = verdict(doc, K=195.0)
    assert v["cells"][0]["below_found"] is False and v["gain"]["below_found"] == []
    assert verdict(doc, K=100.0)["cells"][0]["below_found"] is True


def test_unknown_gain_makes_the_answer_unknown():
    doc = {"summary": {"holds": True}, "checks": [], "cells": [
        {"id": 0, "checks": [{"name": "gain.orientation", "status": "proven"}],
         "gain": {"K_min": 5.0, "K_found": 4.9, "status": "proven"}},
        {"id": 1, "checks": [{"name": "gain.orientation", "status": "unknown"}],
         "gain": {"K_min": "inf", "K_found": 3.0, "status": "unknown"}}]}
    v = verdict(doc, K=20.0)
    assert v["answer"] == "unknown" and v["exit_code"] == 1
    assert v["gain"]["unknown"] == [1] and v["gain"]["cell"] == 0
    assert v["worst_cell"]["id"] == 1


def test_every_part_names_its_field():
    v = verdict(room, K=20.0, field_kind="unit")
    parts = {f["part"]: f for f in v["fields"]}
    assert parts["deployment"]["field"] == "unit"
    assert parts["gain.orientation"]["field"] == "unit"
    assert parts["gain.edecay"]["field"] == "gradient"
    assert "computed on the gradient field inside a unit-field certificate" in parts["gain.edecay"]["note"]
    assert any("gain.edecay" in line and "gradient" in line for line in verdict_lines(v))


def test_all_proven_is_a_plain_yes():
    doc = {"summary": {"holds": True}, "checks": [{"name": "g", "status": "proven", "cells": []}],
           "cells": [{"id": 0, "checks": [{"name": "a", "status": "proven"}]}]}
    v = verdict(doc, K=20.0, field_kind="unit")
    assert v["answer"] == "proven" and v["exit_code"] == 0 and v["headline"] == "YES, proven in the one cell"


def test_the_verdict_is_plain_data_and_leaves_the_document_alone():
    before = copy.deepcopy(maze_limits)
    v = verdict(maze_limits)
    assert json.loads(json.dumps(v)) == v
    assert maze_limits == before


def test_a_merged_check_does_not_lend_its_worst_status_to_a_cell_with_its_own_entry():
    doc = {"summary": {"holds": False}, "cells": [
        {"id": 0, "checks": [{"name": "savable.sos", "status": "failed"}]},
        {"id": 3, "checks": [{"name": "savable.sos", "status": "falsified"}]}],
        "checks": [{"name": "savable.sos", "status": "falsified", "cells": [0, 3]}]}
    assert cell_status(doc) == {0: ("failed", "savable.sos"), 3: ("falsified", "savable.sos")}
