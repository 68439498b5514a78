"""Search budgets are counted in work (boxes), never in seconds (issue 16 item 5).

The same inputs give the same statuses and bytes whatever else the machine runs: a gain bound
with a tiny box budget comes back ``unknown`` with the same result with and without a busy
thread beside it, and no search entry point takes a wall-clock budget.
"""

from __future__ import annotations

import inspect
import json
import re
import threading
from pathlib import Path

import pytest

from potnav.cell import Cell
from potnav.errors import FormatError
from verify.certify.cells import (
    GAIN_DEFAULTS,
    cell_gain,
    check_gain_options,
    gain_check,
)
from verify.edecay.certificate import edecay_certificate
from verify.gain.bound import DEFAULT_MAX_BOXES, GainBound, gain_bound
from verify.model.certificate_schema import CERTIFICATE_SCHEMA
from verify.model.schema import validate

SQUARE = [[0, 0], [1, 0], [1, 1], [0, 1]]
TIMING = {"seconds", "bb_seconds"}


def _untimed(doc: dict) -> str:
    """The result's bytes without its recorded times."""
    doc = {k: v for k, v in doc.items() if k not in TIMING}
    doc["extra"] = {k: v for k, v in doc.get("extra", {}).items() if k not in TIMING}
    return json.dumps(doc, sort_keys=True)


class _Busy:
    """A thread that spins (and competes for the interpreter) while the block runs."""

    def __enter__(self):
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._spin, daemon=True)
        self._t.start()
        return self

    def _spin(self):
        x = 0
        while not self._stop.is_set():
            x = (x * 31 + 7) % 1_000_003

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join()


def _tiny(**kw) -> GainBound:
    return gain_bound(Cell.build(SQUARE, outlet=2), delta=0.1, theta_lo=0.1, theta_hi=1.5, rtol=1e-6,
                      max_boxes=50, falsifier_starts=2, **kw)


def test_tiny_box_budget_is_unknown_and_deterministic_under_load():
    quiet = _tiny()
    with _Busy():
        loaded = _tiny()
    assert quiet.status == "unknown" and loaded.status == "unknown"
    assert "budget of 50 boxes exhausted" in quiet.message
    assert quiet.max_boxes == 50 and quiet.boxes >= 50
    assert _untimed(quiet.to_dict()) == _untimed(loaded.to_dict())
    assert GainBound.from_dict(quiet.to_dict()).max_boxes == 50


def test_budget_reaches_the_certificate_entry_and_check():
    g = cell_gain(SQUARE, 2, None, {}, kind="unit", max_boxes=50)
    assert g["status"] == "unknown" and g["max_boxes"] == 50
    ev = gain_check(0, g).evidence
    assert ev["max_boxes"] == 50 and ev["boxes"] == g["boxes"]
    validate(g, CERTIFICATE_SCHEMA["$defs"]["gain"])
    with pytest.raises(FormatError):
        validate({**g, "max_boxes": "many"}, CERTIFICATE_SCHEMA["$defs"]["gain"])
    assert check_gain_options({})["max_boxes"] == DEFAULT_MAX_BOXES


def test_edecay_box_budget_is_deterministic():
    cell = Cell.build(SQUARE, outlet=2)
    a = edecay_certificate(cell, levels=4, rtol=0.01, max_boxes=10, falsifier_starts=0)
    with _Busy():
        b = edecay_certificate(cell, levels=4, rtol=0.01, max_boxes=10, falsifier_starts=0)
    assert not a.converged and "budget of 10 boxes exhausted" in a.message
    assert a.max_boxes == 10
    assert _untimed(a.to_dict()) == _untimed(b.to_dict())


WALL = re.compile(r"seconds|timeout|time_limit|deadline", re.IGNORECASE)


def test_no_wall_clock_budget_parameter_remains():
    from verify.bench.gain_bench import bench_cells
    from verify.gain.curves import gain_curve_delta, gain_curve_theta
    from verify.gain.kbounds import gain_curves

    for f in (gain_bound, edecay_certificate, cell_gain, bench_cells, gain_curves, gain_curve_delta,
              gain_curve_theta):
        names = [p for p in inspect.signature(f).parameters if WALL.search(p)]
        assert names == [], f"{f.__qualname__} takes a time budget {names}"
    assert not [k for k in GAIN_DEFAULTS if WALL.search(k)]


def test_no_loop_stops_on_a_clock():
    """No ``if <clock>() - t0 > limit`` in verify/: clocks are read only to record time."""
    root = Path(__file__).resolve().parents[1] / "verify"
    pat = re.compile(r"(perf_counter|monotonic|process_time|time\.time)\(\)\s*-\s*\w+\s*(>|<|>=|<=)")
    hits = [f"{p.relative_to(root)}:{n}" for p in sorted(root.rglob("*.py"))
            for n, line in enumerate(p.read_text().splitlines(), 1) if pat.search(line)]
    allowed = {"progress.py"}  # the progress bar's display delay (silence before printing), not a budget
    assert [h for h in hits if h.split(":")[0] not in allowed] == []
