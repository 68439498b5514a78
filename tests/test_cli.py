import io
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from verify.cli import main

WKT = "POLYGON ((0 0, 4 0, 4 1, 2 1, 2 3, 0 3, 0 0))"


@pytest.fixture
def wkt_file(tmp_path):
    p = tmp_path / "ell.wkt"
    p.write_text(WKT)
    return p


def test_simulate_writes_outputs_deterministically(wkt_file, tmp_path, capsys):
    args = ["simulate", str(wkt_file), "--goal", "3.5,0.5", "--start", "0.5,2.5", "--start", "1.5,0.5"]
    assert main(args + ["--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert out.count("reached_goal") == 2
    assert main(args + ["--out", str(tmp_path / "b"), "--dynamic", "--K", "10"]) == 0
    assert main(args + ["--out", str(tmp_path / "c")]) == 0
    doc = json.loads((tmp_path / "a" / "trajectories.json").read_text())
    assert [t["status"] for t in doc["trajectories"]] == ["reached_goal"] * 2
    end = np.array(doc["trajectories"][0]["states"][-1])
    assert np.hypot(*(end - [3.5, 0.5])) <= 1e-3 * 4 + 1e-12
    for name in ("trajectories.json", "simulation.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "c" / name).read_bytes()


def test_simulate_under_limits_runs_the_hybrid_automaton(wkt_file, tmp_path, capsys):
    d = tmp_path / "h"
    args = ["simulate", str(wkt_file), "--goal", "3.5,0.5", "--start", "0.5,2.5", "--start", "1.5,0.5",
            "--velocity", "0,0", "--velocity=0,-3", "--K", "4", "--V-max", "1.5", "--U-max", "10", "--out", str(d)]
    assert main(args) == 0
    doc = json.loads((d / "trajectories.json").read_text())
    assert doc["hybrid"] and (doc["V_max"], doc["U_max"]) == (1.5, 10.0)
    tr = doc["trajectories"]
    assert [t["status"] for t in tr] == ["reached_goal"] * 2
    # from rest in the nominal domain; at 3 > V_max toward a wall: Save, then intermediate, then up the chain
    assert [(s["cell"], s["mode"]) for s in tr[0]["switches"]] == [(0, "nominal"), (1, "goal")]
    assert [s["mode"] for s in tr[1]["switches"]] == ["save", "intermediate", "goal"]
    assert all(t["limits_ok"] for t in tr) and [t["u_max"] for t in tr] == pytest.approx([4.0, 10.0])
    assert (d / "simulation.png").stat().st_size > 1000
    d2 = tmp_path / "h2"  # the rank-coloured figure and the JSON are byte-for-byte reproducible
    assert main(args[:-1] + [str(d2)]) == 0
    for name in ("trajectories.json", "simulation.png"):
        assert (d / name).read_bytes() == (d2 / name).read_bytes()
    capsys.readouterr()
    assert main(["simulate", str(wkt_file), "--goal", "3.5,0.5", "--start", "0.5,2.5", "--U-max", "10"]) == 2
    assert "V-max" in capsys.readouterr().err


@pytest.mark.parametrize(
    "content, args, message",
    [
        ("POLYGON ((0 0, 2 2, 2 0, 0 2, 0 0))", ["--goal", "0.5,0.4", "--start", "0.1,0.05"], "self-intersects"),
        (WKT, ["--goal", "9,9", "--start", "0.5,0.5"], "outside"),
        (WKT, ["--goal", "3.5,0.5", "--start", "3,2"], "outside"),
        ("POLYGON ((0 0, 1 0", ["--goal", "0.5,0.5", "--start", "0.5,0.5"], "WKT"),
        (WKT, ["--goal", "nan,1", "--start", "0.5,0.5"], "finite"),
        (WKT, ["--goal", "1", "--start", "0.5,0.5"], "X,Y"),
        (WKT, ["--goal", "3.5,0.5"], "start"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, content, args, message):
    p = tmp_path / "m.wkt"
    p.write_text(content)
    assert main(["simulate", str(p), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert message.lower() in err.lower()
    assert "Traceback" not in err


def test_missing_file_exit_2(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "nope.wkt"), "--goal", "1,1", "--start", "0,0"]) == 2
    err = capsys.readouterr().err
    assert "nope.wkt" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_console_script_demo(tmp_path):
    """The README's main job, through the installed entry point's module."""
    r = subprocess.run([sys.executable, "-m", "verify.cli", "demo", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    for name in ("fig2_cell_potential.png", "fig3_kinematic.png", "fig4_dynamic.png", "summary.json"):
        assert (tmp_path / name).stat().st_size > 1000 or name == "summary.json"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["kinematic"]["status"] == ["reached_goal"]
    assert set(summary["dynamic"]["status"]) == {"reached_goal"}


def test_bench_quick_runs(capsys):
    assert main(["bench", "--quick", "--suite", "core"]) == 0
    out = capsys.readouterr().out
    assert "field X+DX" in out and "batched simulation" in out and "decomposition" in out
    assert "not judged" in out and "NOT met" not in out


@pytest.mark.slow
def test_bench_quick_runs_every_suite(capsys):
    assert main(["bench", "--quick", "--suite", "maps", "--suite", "scale"]) == 0  # controller: test_controller.py
    out = capsys.readouterr().out
    assert "occupancy tracing" in out and "generated maps" in out


def test_version_and_verbosity_after_every_subcommand(capsys):
    from verify.cli import build_parser, version

    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"potnav {version()}"
    p = build_parser()
    assert (p.parse_args(["-v", "report", "c.json"]).verbose, p.parse_args(["report", "c.json"]).verbose) == (1, 0)
    for argv in (["report", "c.json", "-vv", "-q"], ["fuzz", "--list", "-q", "-v", "-v"],
                 ["kbounds", "--example", "--verbose", "--verbose", "--quiet"], ["recheck", "c.json", "-vvq"]):
        args = p.parse_args(argv)
        assert (args.verbose, args.quiet) == (2, True), argv
    assert p.parse_args(["-q", "bench"]).quiet and not p.parse_args(["bench"]).quiet


def test_verbosity_before_and_after_the_subcommand_adds_up():
    from verify.cli import build_parser, given_options

    p = build_parser()
    for argv, level in ((["-v", "certify", "m.wkt", "-v"], 2), (["-vv", "report", "c.json", "--verbose"], 3),
                        (["certify", "-v", "m.wkt"], 1), (["-v", "certify", "m.wkt"], 1), (["certify", "m.wkt"], 0)):
        assert p.parse_args(argv).verbose == level, argv
        assert ("verbose" in given_options(argv)) == (level > 0), argv
    args = p.parse_args(["-q", "certify", "m.wkt", "-v"])
    assert (args.verbose, args.quiet) == (1, True)
    assert not hasattr(args, "verbose_after") and not hasattr(args, "quiet_after")


def test_progress_is_quiet_off_a_terminal_unless_verbose(wkt_file, capsys):
    args = ["simulate", str(wkt_file), "--goal", "3.5,0.5", "--start", "0.5,2.5"]
    assert main(args) == 0  # stderr is not a terminal here
    assert capsys.readouterr().err == ""
    assert main([*args, "-v"]) == 0
    assert "simulate: 1/1" in capsys.readouterr().err
    assert main([*args, "-v", "-q"]) == 0
    assert capsys.readouterr().err == ""


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_on_a_terminal_shows_counts_elapsed_time_and_eta():
    from verify.progress import Progress

    term = _Terminal()
    with Progress("hybrid runs", total=4, stream=term) as bar:
        bar.update(1, 4)
        bar.update(2, 4)  # within 0.1 s of the last redraw: skipped
        bar.update(4, 4)  # the end is always drawn
    lines = term.getvalue().split("\r")[1:]
    assert len(lines) == 2, lines
    assert re.fullmatch(r"hybrid runs \[#{7} +\] 1/4 \([\d.]+ s, ETA [\d.]+ s\)\x1b\[K", lines[0]), lines[0]
    assert re.fullmatch(r"hybrid runs \[#{30}\] 4/4 \([\d.]+ s\)\x1b\[K\n", lines[1]), lines[1]


def test_phases_are_one_bar_after_another():
    import io

    from verify.progress import Phases

    buf = io.StringIO()
    with Phases(stream=buf, verbose=True) as phase:
        update = phase("hand-offs", 2)
        update(1, 2)
        update(2, 2)
        phase("hybrid runs", 10)(3, 10)
    lines = buf.getvalue().splitlines()
    assert [e.split(" (")[0] for e in lines] == ["hand-offs: 0/2", "hand-offs: 1/2", "hand-offs: 2/2",
                                                 "hybrid runs: 0/10", "hybrid runs: 3/10"], lines
    assert "ETA" in lines[1] and "ETA" not in lines[2]
    quiet = io.StringIO()
    with Phases(stream=quiet) as phase:
        phase("hand-offs", 2)(1, 2)  # not a terminal and no -v: nothing
    assert quiet.getvalue() == ""


@pytest.mark.slow
def test_certify_reports_progress_in_the_phases_after_the_cells(tmp_path):
    """Hand-offs per outlet, hybrid runs as they end, savable-set figures one by one (about 12 s CPU)."""
    from concurrent.futures import ThreadPoolExecutor

    from verify.certify import certify

    p = tmp_path / "room.wkt"
    p.write_text("POLYGON ((0 0, 4 0, 4 1, 2 1, 2 3, 0 3, 0 0))\n")
    seen = []

    def phase(name, total=1):
        return lambda done, total=total: seen.append((name, done, total))

    certify(p, goal=(3.5, 0.5), V_max=1.0, U_max=2.0, executor=ThreadPoolExecutor(2), fields=False, hybrid_runs=10,
            out=tmp_path / "out", phase=phase)
    later = ("hand-offs", "hybrid runs", "savable-set figures")
    phases = [ph for ph in dict.fromkeys(s[0] for s in seen) if ph in later]
    assert phases == ["hand-offs", "hybrid runs", "savable-set figures"], phases
    by = {ph: [s[1:] for s in seen if s[0] == ph] for ph in phases}
    assert by["hand-offs"] == [(1, 1)] and by["savable-set figures"] == [(1, 2), (2, 2)]
    runs = by["hybrid runs"]
    assert runs[-1] == (10, 10) and all(t == 10 for _, t in runs) and [d for d, _ in runs] == sorted(d for d, _ in runs)


def _all_actions():
    import argparse

    from verify.cli import build_parser

    def walk(parser, name):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub_name, sub in action.choices.items():
                    yield from walk(sub, sub_name)
            else:
                yield name, parser, action

    yield from walk(build_parser(), "potnav")


def test_every_option_has_help_and_shows_its_default():
    seen = 0
    for name, parser, action in _all_actions():
        if action.dest == "help":
            continue
        label = f"{name} {'/'.join(action.option_strings) or action.dest}"
        assert action.help and action.help.strip(), label
        shown = parser._get_formatter()._get_help_string(action)
        if action.option_strings and action.nargs != 0 and action.dest != "version":
            assert shown.count("default") == 1, (label, shown)  # stated once: no "(default 20) (default: 20)"
            seen += 1
    assert seen > 60
    assert all(parser.format_help() for _, parser, _ in _all_actions())  # every help page renders


def test_t_max_help_states_its_unit(capsys):
    from verify.cli import build_parser

    with pytest.raises(SystemExit):
        build_parser().parse_args(["simulate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--t-max T_MAX time limit per trajectory, in seconds" in text
    assert "velocity-regulation gain K (default: 20)" in text


def test_lemma_takes_several_ids(capsys):
    assert main(["fuzz", "--lemma", "harmonic", "boundary-orthogonal", "--lemma", "alpha-intervals",
                 "--examples", "2", "-q"]) == 0
    out = capsys.readouterr().out
    assert [line.split(":")[0] for line in out.splitlines()[:3]] == ["harmonic", "boundary-orthogonal",
                                                                     "alpha-intervals"]
    assert "3 claims, 0 falsified" in out


@pytest.mark.parametrize("extra, message", [
    (["--theta-hi", "1.5"], "--theta-hi would be ignored without --gain"),  # given at its default value: still given
    (["--gain-rtol", "0.05"], "--gain-rtol would be ignored without --gain"),
    (["--kind", "speed"], "--kind speed would be the unit field"),
    (["--hybrid-runs", "3"], "--hybrid-runs would be ignored without --V-max/--U-max"),
    (["--V-max", "1", "--U-max", "5", "--speed-profile", "envelope"], "--speed-profile would be ignored without --kind"),
])
def test_certify_rejects_options_it_would_ignore(wkt_file, tmp_path, capsys, extra, message):
    assert main(["certify", str(wkt_file), "--goal", "3.5,0.5", *extra, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("potnav: error: " + message) and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


def test_goal_with_a_deployment_file_is_rejected(tmp_path, capsys):
    from verify.model.deployfile import DeploymentSpec

    sq = [[[0, 0], [1, 0], [1, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]]]
    p = tmp_path / "dep.json"
    p.write_text(DeploymentSpec.from_parts(sq, successor=[1, None], outlet=[1, None], goal=(1.5, 0.5),
                                           goal_cell=1).to_json())
    for argv in (["certify", str(p), "--goal", "1.5,0.5"], ["kbounds", str(p), "--method", "hm"]):
        assert main(argv) == 2
        assert "would be ignored: " in capsys.readouterr().err


def _ell_deployment_file(tmp_path):
    from potnav.deployment import deploy
    from potnav.geometry import FreeSpace
    from verify.model.deployfile import DeploymentSpec

    p = tmp_path / "dep.json"
    p.write_text(DeploymentSpec.from_deployment(deploy(FreeSpace.from_wkt(WKT), (3.5, 0.5))).to_json())
    return p


def test_simulate_a_deployment_file_and_starts_from_a_file(wkt_file, tmp_path, capsys):
    starts = tmp_path / "starts.csv"
    starts.write_text("x,y\n0.5, 2.5  # top of the L\n\n1.5 0.5\n")
    dep = _ell_deployment_file(tmp_path)
    assert main(["simulate", str(wkt_file), "--goal", "3.5,0.5", "--starts", str(starts), "-q"]) == 0
    from_map = capsys.readouterr().out.splitlines()
    assert main(["simulate", str(dep), "--starts", str(starts), "-q"]) == 0
    from_file = capsys.readouterr().out.splitlines()
    assert len(from_file) == 3 and from_file[1:] == from_map[1:]  # same runs; the first line names the method
    assert from_file[1].startswith("start (0.5, 2.5): reached_goal")
    # the deployment's parameters from the command line: a larger goal ball is reached sooner
    assert main(["simulate", str(wkt_file), "--goal", "3.5,0.5", "--starts", str(starts), "-q",
                 "--goal-radius", "0.2", "--V-b", "2", "--eps-frac", "0.3"]) == 0
    t = [float(line.split("t=")[1].split()[0]) for line in capsys.readouterr().out.splitlines()[1:]]
    t0 = [float(line.split("t=")[1].split()[0]) for line in from_map[1:]]
    assert all(a < b for a, b in zip(t, t0))


@pytest.mark.parametrize("content, message", [
    ("1,2\nfoo,3\n", "line 2: expected two numbers"),
    ("1,2,3\n", "line 1: expected X,Y"),
    ("# nothing\n\n", "holds no X,Y line"),
    ("nan,1\n", "finite"),
])
def test_bad_starts_file(wkt_file, tmp_path, capsys, content, message):
    p = tmp_path / "s.txt"
    p.write_text(content)
    assert main(["simulate", str(wkt_file), "--goal", "3.5,0.5", "--starts", str(p)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_fuzz_draws_cells_from_a_deployment_file(tmp_path, capsys):
    dep = _ell_deployment_file(tmp_path)  # read as a deployment, not as GeoJSON ("GeoJSON has type None")
    assert main(["fuzz", "--lemma", "boundary-orthogonal", "--examples", "3", "--cell-from", str(dep), "-q"]) == 0
    assert "1 claims, 0 falsified" in capsys.readouterr().out


@pytest.mark.slow
def test_certify_writes_a_deployment_file_that_certifies_again(wkt_file, tmp_path, capsys):
    """certify --json: one JSON document on stdout; deployment.json beside the certificate reads back as the same
    deployment (cells, order, outlets, goal, the parameters given on the command line)."""
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["certify", str(wkt_file), "--goal", "3.5,0.5", "--no-figures", "--jobs", "1", "-q", "--json",
                 "--V-b", "2", "--goal-radius", "0.05", "--out", str(a)]) == 0
    first = json.loads(capsys.readouterr().out)  # nothing else on stdout
    assert first["verdict"]["exit_code"] == 0 and first["summary"]["holds"] and first["cells"] == 2
    dep = json.loads((a / "deployment.json").read_text())
    assert dep["format"] == "potnav-deployment" and dep["goal"] == [3.5, 0.5]
    assert dep["parameters"]["V_b"] == 2.0 and dep["parameters"]["goal_radius"] == 0.05
    assert main(["certify", str(a / "deployment.json"), "--no-figures", "--jobs", "1", "-q", "--json",
                 "--out", str(b)]) == 0
    second = json.loads(capsys.readouterr().out)
    assert second["summary"]["holds"] and [c["status"] for c in second["checks"]] == [
        c["status"] for c in first["checks"]]
    c1, c2 = (json.loads((d / "certificate.json").read_text()) for d in (a, b))
    assert [(c["vertices"], c["outlet"], c["target"]) for c in c1["cells"]] == [
        (c["vertices"], c["outlet"], c["target"]) for c in c2["cells"]]
    assert (c1["goal_cell"], c1["parameters"]) == (c2["goal_cell"], c2["parameters"])
    assert c2["inputs"]["kind"] == "deployment file"
    assert (b / "deployment.json").read_bytes() == (a / "deployment.json").read_bytes()


def test_simulate_json(wkt_file, tmp_path, capsys):
    assert main(["simulate", str(wkt_file), "--goal", "3.5,0.5", "--start", "0.5,2.5", "--json",
                 "--out", str(tmp_path / "s")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["reached"] == 1 and doc["runs"][0]["status"] == "reached_goal" and doc["runs"][0]["cells"] == [0, 1]
    assert doc["out"] == str(tmp_path / "s") and doc["mode"] == "kinematic"


def test_scenario_batch_json(capsys):
    from helpers import DATA

    assert main(["simulate", str(DATA / "arena-merged.mesh"), "--scen", str(DATA / "arena.scen"), "--scen-first", "2",
                 "--json", "-q"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["summary"]["problems"] == doc["summary"]["reached"] == 2 and doc["scen"].endswith("arena.scen")


def test_per_cell_progress_advances_as_cells_end_whatever_their_order(tmp_path):
    """A slow first cell does not hold back the count of the others (the results stay in cell order)."""
    import threading
    from concurrent.futures import Executor, ThreadPoolExecutor

    from verify.certify import certify

    class FirstCellLast(Executor):
        def __init__(self):
            self.pool, self.release, self.first_done, self.n = ThreadPoolExecutor(2), threading.Event(), False, 0

        def submit(self, fn, /, *args, **kwargs):
            self.n += 1
            if self.n == 1:  # cell 0 ends only once the others are counted (or after 20 s)
                return self.pool.submit(self._first, fn, *args, **kwargs)
            return self.pool.submit(fn, *args, **kwargs)

        def _first(self, fn, *args, **kwargs):
            self.release.wait(20)
            out = fn(*args, **kwargs)
            self.first_done = True
            return out

    p = tmp_path / "room.wkt"
    p.write_text("POLYGON ((0 0, 4 0, 4 1, 2 1, 2 3, 0 3, 0 0))\n")
    ex, seen = FirstCellLast(), []

    def progress(done, total):
        seen.append((done, total, ex.first_done))
        if done == total - 1:
            ex.release.set()

    doc = certify(p, goal=(3.5, 0.5), executor=ex, fields=False, progress=progress)
    assert seen == [(1, 2, False), (2, 2, True)]  # cell 1 counted while cell 0 still ran
    assert [c["id"] for c in doc["cells"]] == [0, 1]
