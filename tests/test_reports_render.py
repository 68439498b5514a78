"""Reports rendered from small certificates: verdict first, parseable tables, no Python reprs,
HTML with everything the Markdown has, every image scaled and of bounded width, progress by name."""

from __future__ import annotations

import re
import struct
from pathlib import Path

import pytest

from reports.certificate import (
    RENDERED_FIGURES,
    linked_figures,
    render_all,
    render_html,
    render_markdown,
)
from reports.fuzz import fuzz_markdown
from reports.kbounds import render_kbounds, render_kbounds_markdown
from reports.text import md_table
from tests.reports_fixtures import limits_run_folder, load_fixture

room = load_fixture("cert_room_gain.json")  # see tests/reports_fixtures.py
maze_limits = load_fixture("cert_maze_limits.json")

#: No figure of a report is wider than this (pixels).
MAX_PNG_WIDTH = 1700


def png_size(path: Path) -> tuple[int, int]:
    """Width and height of a PNG from its IHDR chunk."""
    data = Path(path).read_bytes()[:24]
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def tables(md: str) -> list[list[list[str]]]:
    """Every Markdown table as rows of cells (split on unescaped ``|``)."""
    out, cur = [], None
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
            if cur is None:
                cur = []
                out.append(cur)
            cur.append(cells)
        else:
            cur = None
    return out


def check_markdown(md: str) -> None:
    """Every table rectangular with a separator row; no Python reprs or 16-digit floats."""
    ts = tables(md)
    assert ts
    for t in ts:
        assert len({len(r) for r in t}) == 1, [len(r) for r in t]
        assert all(set(c) <= {"-"} for c in t[1])
    assert not re.search(r"\bNone\b", md)
    assert not re.search(r"\{'", md) and "np.float" not in md
    assert not re.search(r"\d\.0*[1-9]\d{9,}", md), re.findall(r"\S*\d\.0*[1-9]\d{9,}\S*", md)[:3]


def test_markdown_opens_with_the_verdict_and_the_header():
    md = render_markdown(room, K=20.0, field_kind="unit")
    lines = md.splitlines()
    assert lines[0] == "# potnav certificate: room.wkt"
    assert lines[2].startswith("**Verdict: NO") and "cell 1" in lines[2] and "1763" in lines[2]
    header = dict(tables(md)[0][2:])
    assert header["goal"] == "(3.5, 0.5) m" and header["K (velocity-regulation gain)"] == "20"
    assert header["field of the nominal modes"] == "unit" and header["limits"] == "none"
    assert header["input sha256"] == room["inputs"]["sha256"]
    assert "gradient" in header["field for gain.edecay"] and "units" in header
    check_markdown(md)


def test_pipes_in_messages_are_escaped():
    assert any("|" in c["message"] or "|" in c["method"] for c in room["checks"])  # gain.edecay's |e0|
    for doc in (room, maze_limits):
        check_markdown(render_markdown(doc))
    with pytest.raises(ValueError, match="row of 1 cells under 2 columns"):
        md_table(("a", "b"), [("x",)])


def test_cells_table_describes_outlets_and_statuses():
    md = render_markdown(maze_limits)
    cells = next(t for t in tables(md) if t[0][0] == "cell" and "outlet (face: end points -> target)" in t[0])
    rows = {r[0]: r for r in cells[2:]}
    c0 = maze_limits["cells"][0]
    assert rows["0"][2] == f"face {c0['outlet']}: (1, 3.5) to (0, 8) -> cell {c0['target']}"
    assert rows[str(maze_limits["goal_cell"])][2] == "none (goal cell)"
    assert rows["1"][3] == "falsified"  # the hand-off failure, not "estimated"
    check_markdown(md)


def test_html_has_everything_the_markdown_has(tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    for name in ("certificate.json", "kbounds.md", "automaton.json", "gain_map_c1.png", "notes.txt"):
        (out / name).write_text("x")
    files = render_all(room, out, K=20.0, field_kind="unit", artefacts="all")
    assert [f.name for f in files] == ["report.md", "report.html", *RENDERED_FIGURES]
    md, page = (out / "report.md").read_text(), (out / "report.html").read_text()
    for text in ("Checks by status: proven 9, estimated 2", "parameter goal_radius", "Statuses: proven = a sound",
                 "Verdict: NO", "worst check"):
        assert text in md and text in page, text
    md_links = sorted(set(re.findall(r"\]\(([^)]+)\)", md)))
    html_links = sorted(set(re.findall(r"(?:src|href)='([^']+)'", page)))
    assert md_links == html_links
    assert {"kbounds.md", "automaton.json", "gain_map_c1.png", "certificate.json", "report.md"} <= set(md_links)
    assert "notes.txt" not in md_links
    assert all((out / link).is_file() for link in md_links)


def test_without_figures_nothing_is_drawn_or_linked(tmp_path):
    seen = []
    files = render_all(room, tmp_path, figures=False, progress=lambda *a: seen.append(a))
    assert [f.name for f in files] == ["report.md", "report.html"] and seen == []
    assert not any((tmp_path / n).exists() for n in RENDERED_FIGURES)
    assert ".png" not in (tmp_path / "report.md").read_text()
    paths = render_kbounds(room, tmp_path, K=20.0, figures=False)
    assert [p.name for p in paths] == ["kbounds.md", "kbounds.html"] and "![" not in paths[0].read_text()
    assert "<img" not in paths[1].read_text()


def test_progress_names_every_figure_as_it_goes(tmp_path):
    seen = []
    render_all(room, tmp_path, progress=lambda done, total, name: seen.append((done, total, name)))
    assert seen == [(1, 2, "decomposition.png"), (2, 2, "cell_status.png")]
    seen.clear()
    render_kbounds(room, tmp_path, K=20.0, progress=lambda done, total, name: seen.append((done, total, name)))
    assert [s[2] for s in seen] == ["edecay_routes.png", "kmin_cells.png"] and seen[-1][:2] == (2, 2)


def test_kbounds_opens_with_the_verdict():
    md = render_kbounds_markdown(room, K=20.0, field_kind="unit")
    assert md.splitlines()[2].startswith("**Verdict: NO")
    gain = next(t for t in tables(md) if t[0][:4] == ["cell", "K_min", "K_found", "gap"])
    assert [r[5] for r in gain[2:]] == ["insufficient", "insufficient"]
    assert "computed on the gradient field inside a unit-field certificate" in md
    check_markdown(md)


def test_kbounds_html_has_everything_the_markdown_has(tmp_path):
    render_kbounds(room, tmp_path, K=20.0)
    md, page = (tmp_path / "kbounds.md").read_text(), (tmp_path / "kbounds.html").read_text()
    md_tables = tables(md)
    html_tables = re.findall(r"<table>(.*?)</table>", page, re.DOTALL)
    assert len(html_tables) == len(md_tables) >= 2
    for t, h in zip(md_tables, html_tables):
        assert h.count("<tr>") == len(t) - 1  # the separator row is Markdown's only
        assert len(re.findall(r"<t[dh][ >]", h)) == sum(len(r) for r in t) - len(t[1])
    assert page.count("<td style='background:") >= 2  # the status column coloured
    imgs = re.findall(r"\]\(([^)]+\.png)\)", md)
    assert imgs and all(f"<img src='{i}'" in page for i in imgs)
    assert "<b>Verdict: NO" in page and "| ---" not in page and "![" not in page  # no Markdown left over
    paragraphs = [b for b in md.split("\n\n") if b and b[0] not in "#|!*-"]
    assert len(re.findall(r"<p>", page)) == len(paragraphs)  # a blank line ends a paragraph


def test_every_image_is_scaled_and_of_bounded_width(tmp_path):
    out, doc = limits_run_folder(maze_limits, tmp_path)
    page = (out / "report.html").read_text()
    imgs = re.findall(r"<img [^>]*>", page)
    assert len(imgs) == len(linked_figures(doc)) + len(RENDERED_FIGURES)
    assert "img{max-width:100%;height:auto" in page
    for tag in imgs:
        assert "max-width:100%" in tag and "height:auto" in tag, tag
        src = re.search(r"src='([^']+)'", tag).group(1)
        w, h = png_size(out / src)
        assert 300 <= w <= MAX_PNG_WIDTH and h <= 1700, (src, w, h)
    check_markdown((out / "report.md").read_text())


def test_a_bigger_map_gets_a_bigger_figure_with_legible_ids(tmp_path):
    """Figures grow with the map (capped); ids are drawn where a cell is large enough."""
    n = 30  # n x n unit squares, each pointing left (then down the first column) to the goal cell 0
    cells = []
    for k in range(n * n):
        i, j = divmod(k, n)
        cells.append({"id": k, "vertices": [[j, i], [j + 1, i], [j + 1, i + 1], [j, i + 1]], "checks": [],
                      "outlet": 3 if j else (0 if i else None), "target": k - 1 if j else (k - n if i else None)})
    doc = {"inputs": {"path": "grid.wkt", "sha256": "0", "kind": "free space", "goal": [0.5, 0.5]},
           "parameters": {}, "cells": cells, "goal_cell": 0, "checks": [], "summary": {"holds": True, "counts": {}}}
    render_all(doc, tmp_path)
    big = png_size(tmp_path / "decomposition.png")
    small_doc = dict(doc, cells=cells[:4])
    render_all(small_doc, tmp_path / "s")
    small = png_size(tmp_path / "s" / "decomposition.png")
    assert big[0] > small[0] and big[0] <= MAX_PNG_WIDTH + 300
    check_markdown((tmp_path / "report.md").read_text())
    assert "(all" not in render_html(doc)


def test_fuzz_markdown_has_no_raw_dicts():
    md = fuzz_markdown({"command": "potnav fuzz", "seed": 3, "claims": [{
        "id": "c1", "statement": "s", "falsified": True, "examples": 7,
        "counterexample": {"vertices": [[0, 0], [1, 0], [0.3333333333333333, 1]], "outlet": 1,
                           "point": [0.1234567890123, 0.2], "velocity": None, "k": 2.0,
                           "extra": {"theta": 0.123456789012, "flag": True}},
        "numbers": {"margin": -1.234567890123e-05, "where": {"x": 0.5}}}]})
    assert "{'" not in md and "None" not in md and "0.333333333" not in md
    assert "theta = 0.1235" in md and "margin: -1.235e-05" in md


def test_by_default_only_the_certificate_and_the_reports_are_linked(tmp_path):
    """The same links wherever a certificate is re-rendered (``potnav report --out NEW`` copies only it)."""
    (tmp_path / "automaton.json").write_text("x")
    render_all(room, tmp_path, figures=False)
    links = re.findall(r"\]\(([^)]+)\)", (tmp_path / "report.md").read_text())
    assert links == ["report.md", "report.html"]
    (tmp_path / "certificate.json").write_text("{}")
    render_all(room, tmp_path, figures=False)
    assert re.findall(r"\]\(([^)]+)\)", (tmp_path / "report.md").read_text())[0] == "certificate.json"
