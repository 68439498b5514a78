"""MovingAI scenario batches: the reader, the frames, the batched runs and ``simulate --scen``."""

import json

import numpy as np
import pytest
import shapely
from helpers import DATA, scenarios

from potnav import FormatError, FreeSpace, InputError
from potnav.scenario import parse_scenarios, read_scenarios, run_scenarios
from verify.cli import main

LINE = "0\tmaps/dao/arena.map\t49\t49\t{sx}\t{sy}\t{gx}\t{gy}\t{opt}"


def _text(*lines, header="version 1"):
    return "\n".join([header, *lines]) + "\n"


@pytest.fixture(scope="module")
def merged():
    return FreeSpace.from_mesh(DATA / "arena-merged.mesh")


@pytest.mark.parametrize("text, message", [
    ("", "expected the header 'version 1'"),
    (_text(header="version 2"), "expected the header 'version 1', got 'version 2'"),
    (_text(LINE.format(sx=1, sy=2, gx=3, gy=4, opt=1) + "\textra"), ":2: expected 9 tab-separated fields"),
    (_text("0\tm.map\t49\t49\t1\t2"), ":2: expected 9 tab-separated fields"),
    (_text(LINE.format(sx=1.5, sy=2, gx=3, gy=4, opt=1)), ":2: bucket, width, height and the coordinates must be"),
    (_text(LINE.format(sx=1, sy=2, gx=3, gy=4, opt="x")), "optimal length a number"),
    (_text(LINE.format(sx=1, sy=2, gx=49, gy=4, opt=1)), ":2: goal (49, 4) lies outside the 49 x 49 map"),
    (_text(LINE.format(sx=-1, sy=2, gx=3, gy=4, opt=1)), "start (-1, 2) lies outside"),
    (_text(LINE.format(sx=1, sy=2, gx=3, gy=4, opt=-1)), "must be finite and nonnegative"),
    (_text(LINE.format(sx=1, sy=2, gx=3, gy=4, opt="nan")), "must be finite and nonnegative"),
    (_text("0\tm.map\t0\t49\t1\t2\t3\t4\t1"), "width and height must be positive"),
    (_text(""), "no scenario lines after the header"),
])
def test_format_errors_are_one_line(text, message):
    with pytest.raises(FormatError) as e:
        parse_scenarios(text, source="f.scen")
    assert message in str(e.value) and "\n" not in str(e.value)
    assert str(e.value).startswith("f.scen")


def test_blank_lines_and_line_numbers():
    text = _text(LINE.format(sx=1, sy=2, gx=3, gy=4, opt=1), "", LINE.format(sx=1, sy=2, gx=3, gy=99, opt=1))
    with pytest.raises(FormatError, match=r"f.scen:4: goal \(3, 99\)"):
        parse_scenarios(text, source="f.scen")


def test_cell_centres_in_both_frames():
    sc = parse_scenarios(_text("3\tm.map\t10\t6\t0\t0\t9\t5\t12.5", "1\tm.map\t10\t6\t4\t1\t2\t3\t3"))
    assert sc.bucket.tolist() == [3, 1] and sc.map_name == ("m.map", "m.map")
    s, g = sc.points()
    assert s.tolist() == [[0.5, 0.5], [4.5, 1.5]] and g.tolist() == [[9.5, 5.5], [2.5, 3.5]]
    s, g = sc.points(frame="y-up")  # row 0 at the top: y = height - (row + 0.5)
    assert s.tolist() == [[0.5, 5.5], [4.5, 4.5]] and g.tolist() == [[9.5, 0.5], [2.5, 2.5]]
    with pytest.raises(InputError, match="frame must be one of"):
        sc.points(frame="down")


def test_arena_file_matches_the_independent_reader():
    sc = read_scenarios(DATA / "arena.scen")
    assert len(sc) == 160
    s, g = sc.points()
    ref = scenarios(DATA / "arena.scen")
    assert np.array_equal(s, [p for p, _ in ref]) and np.array_equal(g, [q for _, q in ref])
    assert np.all(sc.optimal > 0) and set(sc.size.ravel().tolist()) == {49}


def test_batch_on_the_arena(merged):
    sc = read_scenarios(DATA / "arena.scen").head(6)
    run = run_scenarios(merged, sc)
    assert run.status.tolist() == ["reached_goal"] * 6
    assert run.n_goals == len(np.unique(run.goal, axis=0))
    # a path is never shorter than the straight segment; each ratio is length over the file's optimum
    straight = np.hypot(*(run.goal - run.start).T)
    assert np.all(run.length >= straight - 1e-3 * 49)  # the goal ball's radius: 1e-3 of the extent
    assert np.allclose(run.ratio, run.length / sc.optimal)
    s = run.summary()
    assert (s["problems"], s["reached"], s["success_rate"]) == (6, 6, 1.0)
    assert s["ratio_worst"] == pytest.approx(np.max(run.ratio)) and s["time_max"] == pytest.approx(run.time.max())


def test_blocked_points_are_reported_not_run(merged):
    geom = merged.geometry
    xy = np.array([(x + 0.5, y + 0.5) for x in range(49) for y in range(49)])
    blocked = xy[~shapely.contains_xy(geom, xy[:, 0], xy[:, 1])][0].astype(int)
    bx, by = int(blocked[0]), int(blocked[1])
    text = _text(LINE.format(sx=1, sy=11, gx=1, gy=12, opt=1), LINE.format(sx=bx, sy=by, gx=1, gy=12, opt=5),
                 LINE.format(sx=1, sy=11, gx=bx, gy=by, opt=5))
    run = run_scenarios(merged, parse_scenarios(text))
    assert run.status.tolist() == ["reached_goal", "start_blocked", "goal_blocked"]
    assert np.isnan(run.time[1:]).all() and np.isnan(run.ratio[1:]).all()
    assert run.summary()["success_rate"] == pytest.approx(1 / 3)


@pytest.mark.slow
def test_cli_scen_writes_table_and_figure(tmp_path, capsys):
    args = ["simulate", str(DATA / "arena-merged.mesh"), "--scen", str(DATA / "arena.scen"), "--scen-first", "3"]
    assert main(args + ["--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "3 problems, 3 goals, kinematic: reached 3/3 (100.0 %)" in out and "path length / optimal" in out
    md = (tmp_path / "a" / "scenarios.md").read_text()
    table = [line for line in md.splitlines() if line.startswith("| ") and "bucket" not in line][-3:]
    assert len(table) == 3 and all(line.count("|") == 10 for line in table)
    doc = json.loads((tmp_path / "a" / "scenarios.json").read_text())
    assert [p["status"] for p in doc["problems"]] == ["reached_goal"] * 3
    assert (tmp_path / "a" / "scenarios.png").stat().st_size > 1000
    assert main(args + ["--out", str(tmp_path / "b")]) == 0
    for name in ("scenarios.md", "scenarios.json", "scenarios.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


@pytest.mark.parametrize("extra, message", [
    (["--goal", "1,1"], "--scen gives the starts and goals"),
    (["--scen-first", "0"], "--scen-first must be at least 1"),
])
def test_cli_scen_bad_input(tmp_path, capsys, extra, message):
    args = ["simulate", str(DATA / "arena-merged.mesh"), "--scen", str(DATA / "arena.scen"), *extra]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_cli_scen_format_error(tmp_path, capsys):
    bad = tmp_path / "bad.scen"
    bad.write_text("version 1\n0\tm.map\t49\t49\t1\n")
    assert main(["simulate", str(DATA / "arena-merged.mesh"), "--scen", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.scen:2: expected 9 tab-separated fields" in err and err.count("\n") == 1
    assert main(["simulate", str(DATA / "arena-merged.mesh")]) == 2
    assert "give --goal" in capsys.readouterr().err


def test_batch_dynamic_and_hybrid(merged):
    sc = read_scenarios(DATA / "arena.scen").head(2)
    hyb = run_scenarios(merged, sc, K=5.0, U_max=20.0, V_max=1.5)
    dyn = run_scenarios(merged, sc, K=5.0, dynamic=True)
    assert (hyb.mode, dyn.mode) == ("hybrid", "dynamic")
    assert hyb.status.tolist() == dyn.status.tolist() == ["reached_goal"] * 2
    # from rest in the nominal domain all the way, the hybrid run is the dynamic one
    assert np.allclose(hyb.time, dyn.time, rtol=1e-9) and np.allclose(hyb.length, dyn.length, rtol=1e-9)
    with pytest.raises(InputError, match="together"):
        run_scenarios(merged, sc, U_max=20.0)
