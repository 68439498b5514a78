"""The automaton file of a large map: ``automaton.json.gz`` (compact, gzip), lossless and deterministic."""

from __future__ import annotations

import gzip
import hashlib
import json

import pytest
import shapely

from potnav.deployment import deploy
from potnav.errors import FormatError
from potnav.examples import grid_maze
from verify.certify import certify
from verify.model.automaton import build_automaton
from verify.model.automaton_json import (
    automaton_file,
    automaton_from_json,
    automaton_to_json,
    read_automaton,
    write_automaton,
)
from verify.model.certificate_schema import cell_checks, validate_certificate
import verify.recheck as rc


@pytest.fixture(scope="module")
def limited():
    ex = grid_maze(12, seed=1)
    return build_automaton(deploy(ex.free_space, ex.goal), K=5.0, V_max=1.0, U_max=2.0)


def test_compact_text_is_the_same_document(limited):
    compact = automaton_to_json(limited, compact=True)
    assert "\n" not in compact[:-1] and ": " not in compact
    assert json.loads(compact) == json.loads(automaton_to_json(limited))
    assert automaton_from_json(compact) == limited


def test_gzip_file_reads_back_exactly_and_is_deterministic(limited, tmp_path):
    name, data = automaton_file(limited, gzip_cells=0)
    assert name == "automaton.json.gz"
    assert gzip.decompress(data).decode() == automaton_to_json(limited, compact=True)
    assert automaton_file(limited, gzip_cells=0) == (name, data)  # no timestamp in the bytes
    name2, sha = write_automaton(limited, tmp_path, gzip_cells=0)
    assert name2 == name and sha == hashlib.sha256((tmp_path / name).read_bytes()).hexdigest()
    assert read_automaton(tmp_path / name) == limited
    assert len(data) < len(automaton_to_json(limited)) / 10  # the repeated per-mode text stored once


def test_small_automata_stay_plain_json(limited, tmp_path):
    name, sha = write_automaton(limited, tmp_path)
    assert name == "automaton.json"
    assert (tmp_path / name).read_text() == automaton_to_json(limited)
    assert read_automaton(tmp_path / name) == limited


def test_a_damaged_gzip_file_is_a_format_error(tmp_path):
    (tmp_path / "automaton.json.gz").write_bytes(b"not gzip")
    with pytest.raises(FormatError, match="automaton.json.gz: not gzip"):
        read_automaton(tmp_path / "automaton.json.gz")
    (tmp_path / "automaton.json.gz").write_bytes(gzip.compress(b"\xff\xfe", mtime=0))
    with pytest.raises(FormatError, match="not UTF-8"):
        read_automaton(tmp_path / "automaton.json.gz")


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("maze")
    ex = grid_maze(30, seed=2)
    p = out / "maze.wkt"
    p.write_text(shapely.to_wkt(ex.free_space.geometry))
    doc = certify(p, goal=ex.goal, out=out / "cert", jobs=1)
    return out / "cert", doc


def test_certificate_records_the_automaton_file_hash(folder):
    out, doc = folder
    (name,) = doc["automaton"]["sha256"]
    assert name == doc["automaton"]["files"][0] == "automaton.json"
    assert doc["automaton"]["sha256"][name] == hashlib.sha256((out / name).read_bytes()).hexdigest()


def test_recheck_reads_a_gzip_automaton(folder, tmp_path):
    out, doc = folder
    A = read_automaton(out / "automaton.json")
    name, sha = write_automaton(A, tmp_path, gzip_cells=0)
    doc = json.loads((out / "certificate.json").read_text())
    doc["automaton"]["files"] = [name]
    doc["automaton"]["sha256"] = {name: sha}
    validate_certificate(doc)
    v = {r.name: r.verdict for r in rc.recheck(doc, base=tmp_path)}
    assert v["automaton.guards"] == v["automaton.partial_order"] == rc.CONFIRMED
    a = json.loads(gzip.decompress((tmp_path / name).read_bytes()))
    a["transitions"][0]["target"] = "c99999.nominal"
    (tmp_path / name).write_bytes(gzip.compress(json.dumps(a).encode(), mtime=0))
    v = {r.name: r.verdict for r in rc.recheck(doc, base=tmp_path)}
    assert v["automaton.guards"] == rc.REJECTED


def test_per_cell_checks_store_their_shared_text_once(folder):
    out, doc = folder
    text = (out / "certificate.json").read_text()
    shared = doc["cell_checks"]
    assert set(shared) == {"field.boundary_orthogonal", "field.no_critical_point"}
    msg = shared["field.no_critical_point"]["message"]
    assert text.count(json.dumps(msg)) == 1
    for k, cell in enumerate(doc["cells"]):
        full = cell_checks(doc, k)
        assert [c["name"] for c in full] == [c["name"] for c in cell["checks"]]
        assert all(c["cells"] == [cell["id"]] and c["method"] and c["message"] for c in full)
        assert all("cells" not in c for c in cell["checks"])


def _ok(x, schema) -> bool:
    from verify.model.schema import validate

    try:
        validate(x, schema)
    except FormatError:
        return False
    return True


@pytest.mark.parametrize("item", [
    {"type": "number"}, {"type": "integer", "minimum": 0}, {"type": "number", "exclusiveMinimum": 0, "maximum": 2},
    {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
])
def test_fast_array_path_accepts_what_the_item_schema_accepts(item):
    values = [0, 1, -1, 2, 2.5, 0.0, 1e300, 10**400, True, False, None, "1", float("nan"), float("inf"),
              [1.0, 2.0], [1, 2], [1.0], [1.0, True], [1.0, float("nan")], (1.0, 2.0), [[1.0, 2.0]]]
    for v in values:
        one = _ok(v, item)
        assert _ok([v], {"type": "array", "items": item}) == one, v
        assert _ok([v, v], {"type": "array", "items": {"$ref": "#/$defs/x"}, "$defs": {"x": item}}) == one, v


def test_fast_array_path_still_names_the_first_bad_item():
    from verify.model.schema import validate

    with pytest.raises(FormatError, match=r"\$\[2\]\[1\]: expected number, got boolean"):
        validate([[1.0, 2.0], [3, 4], [5.0, True]], {"type": "array", "items": {"type": "array", "items": {"type": "number"}}})
