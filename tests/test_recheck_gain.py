"""verify.recheck.gain: the gain bound re-derived from the recorded tree; broken trees and bounds rejected."""

import base64
import copy
import json
import zlib
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import verify.recheck as rc
from potnav.cell import Cell
from verify.certify.driver import certify
from verify.gain.ratio import ratio_at, reduced_frame
from verify.recheck import gain as rg
from verify.recheck.base import Geo
from verify.recheck.cover import hulls
from verify.recheck.series import frame

L_ROOM = "POLYGON ((0 0, 4 0, 4 1, 2 1, 2 3, 0 3, 0 0))"


@pytest.fixture(scope="module")
def lroom(tmp_path_factory):
    """The L-room (two cells: an outlet cell and the goal cell) certified with --gain (about 10 s CPU)."""
    p = tmp_path_factory.mktemp("lroom") / "l.wkt"
    p.write_text(L_ROOM)
    return certify(p, goal=(3.5, 0.5), gain={}, fields=False, executor=ThreadPoolExecutor(1))


def _gain(doc) -> rc.Verdict:
    return next(v for v in rc.recheck(doc) if v.name == "gain.orientation")


def _cell(doc, i) -> Cell:
    c, par = doc["cells"][i], doc["parameters"]
    kw = {"outlet": c["outlet"]} if c["outlet"] is not None else {"goal": doc["inputs"]["goal"]}
    return Cell.build(c["vertices"], V_b=par["V_b"], eps_frac=par["eps_frac"], goal_a=par["goal_a"], **kw)


def _pack(a) -> str:
    return base64.b64encode(zlib.compress(np.ascontiguousarray(a).tobytes(), 9)).decode("ascii")


def _retree(doc, i, *, codes=None, roots=None):
    t = doc["cells"][i]["gain"]["tree"]
    if codes is not None:
        t["codes"], t["nodes"] = _pack(np.asarray(codes, np.uint8)), int(len(codes))
    if roots is not None:
        t["roots"] = _pack(np.asarray(roots, "<f8"))


def _decoded(doc, i):
    return rg.decode_tree(doc["cells"][i]["gain"]["tree"])


def _lower(doc, i, K):
    """Set cell ``i``'s K_min to ``K`` everywhere it is stated, with K_found and gap kept consistent."""
    g = doc["cells"][i]["gain"]
    g["K_min"], g["K_found"] = K, min(g["K_found"], K / 1.05)
    g["gap"] = (g["K_min"] - g["K_found"]) / abs(g["K_found"])
    for c in doc["cells"][i]["checks"]:
        if c["name"] == "gain.orientation":
            c["evidence"]["K_min"] = K


@pytest.mark.slow
def test_the_lroom_gain_bounds_are_confirmed(lroom, tmp_path, capsys):
    (tmp_path / "certificate.json").write_text(json.dumps(lroom))
    assert rc.main([str(tmp_path / "certificate.json")]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("gain.orientation"))
    assert " confirmed " in line and "cell 0:" in line and "cell 1:" in line and "0 rejected" in out


def test_a_k_min_lowered_by_1_percent_is_rejected(lroom):
    doc = copy.deepcopy(lroom)
    doc["cells"][1]["gain"]["K_min"] *= 0.99
    v = _gain(doc)
    assert v.verdict == rc.REJECTED and "cell 1" in v.reason


def test_a_k_min_below_the_supremum_is_rejected_with_a_counterexample(lroom):
    """Bookkeeping made consistent (check, K_found, gap): a state of Omega, enclosed here, shows the bound is too low."""
    doc = copy.deepcopy(lroom)
    _lower(doc, 0, 0.97 * lroom["cells"][0]["gain"]["K_found"])
    v = _gain(doc)
    assert v.verdict == rc.REJECTED and "cell 0: A/B >= " in v.reason and "counterexample" in v.reason
    state = v.reason.split("q = ")[1]
    q = json.loads(state.split("]")[0] + "]")
    theta, s = (float(state.split(f"{k} = ")[1].split(",")[0]) for k in ("theta", "s"))
    r = ratio_at(_cell(lroom, 0), [q], [theta], [s], [1.0], kind="unit")[0]  # potnav's float A/B agrees
    assert r > doc["cells"][0]["gain"]["K_min"]


def test_a_k_min_lowered_consistently_but_still_above_the_supremum_is_a_true_bound(lroom):
    """Not a broken certificate: 0.99 K_min still bounds A/B (gap 5 %), and the leaves show it here."""
    doc = copy.deepcopy(lroom)
    _lower(doc, 0, 0.99 * lroom["cells"][0]["gain"]["K_min"])
    p = rg.prepare(Geo(doc), doc, 0, doc["cells"][0]["gain"])
    assert "<= K_min" in rg.bound_leaves(p)


def test_a_leaf_recoded_as_outside_is_rejected(lroom):
    doc = copy.deepcopy(lroom)
    _, nodes, codes = _decoded(doc, 0)
    c = np.mean(doc["cells"][0]["vertices"], axis=0)
    j = int(np.flatnonzero((codes == 0) & (nodes[:, 6] == -1) & (nodes[:, 0] <= c[0]) & (c[0] <= nodes[:, 1])
                           & (nodes[:, 2] <= c[1]) & (c[1] <= nodes[:, 3]))[0])
    codes = codes.copy()
    codes[j] = 1
    _retree(doc, 0, codes=codes)
    v = _gain(doc)
    assert v.verdict == rc.REJECTED and "coded outside" in v.reason


@pytest.mark.parametrize("cut", [1, 100])
def test_a_truncated_tree_is_rejected(lroom, cut):
    doc = copy.deepcopy(lroom)
    _, _, codes = _decoded(doc, 1)
    _retree(doc, 1, codes=codes[:-cut])
    v = _gain(doc)
    assert v.verdict == rc.REJECTED and "tree" in v.reason


def test_a_root_box_shrunk_is_rejected(lroom):
    doc = copy.deepcopy(lroom)
    roots, _, _ = _decoded(doc, 0)
    roots = roots.copy()
    c = np.mean(doc["cells"][0]["vertices"], axis=0)  # a root far from the vertices' sectors
    k = int(np.flatnonzero((roots[:, 6] == -1) & (roots[:, 0] <= c[0]) & (c[0] <= roots[:, 1])
                           & (roots[:, 2] <= c[1]) & (c[1] <= roots[:, 3]))[0])
    roots[k, 1] = roots[k, 0] + 0.9 * (roots[k, 1] - roots[k, 0])
    _retree(doc, 0, roots=roots)
    v = _gain(doc)
    assert v.verdict == rc.REJECTED and "no root holds it" in v.reason


@pytest.mark.parametrize("change, word", [
    (lambda d: d["domain"].update(theta_lo=0.05), "theta"),
    (lambda d: d["domain"].update(delta=0.9 * d["domain"]["delta"], delta_frac=0.09), "excluded radius"),
    (lambda d: d["domain"].update(delta=0.9 * d["domain"]["delta"]), "delta_frac"),
    (lambda d: d["field_parameters"]["m"][0].__setitem__(0, 1.01 * d["field_parameters"]["m"][0][0] + 1e-3),
     "not the cell's"),
    (lambda d: d["field_parameters"].update(c=[0.0, 0.0]), "phi(goal)"),
    (lambda d: d["tree"].update(codes="not base64!"), "do not decode"),
])
def test_a_changed_domain_field_or_tree_is_rejected(lroom, change, word):
    doc = copy.deepcopy(lroom)
    change(doc["cells"][1]["gain"])
    v = _gain(doc)
    assert v.verdict == rc.REJECTED and word in v.reason, v.reason


def test_without_a_tree_or_the_field_it_is_not_rechecked(lroom):
    for key in ("tree", "field_parameters"):
        doc = copy.deepcopy(lroom)
        doc["cells"][0]["gain"][key] = None
        assert _gain(doc).verdict == rc.NOT_RECHECKABLE
    doc = copy.deepcopy(lroom)
    doc["cells"][0]["gain"]["field"] = "speed"
    assert "'speed'" in _gain(doc).reason


def test_a_malformed_tree_exits_2_with_one_line(lroom, tmp_path, capsys):
    doc = copy.deepcopy(lroom)
    del doc["cells"][0]["gain"]["tree"]["roots"]
    (tmp_path / "c.json").write_text(json.dumps(doc))
    assert rc.main([str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err


@pytest.mark.parametrize("i", [0, 1])
def test_the_enclosure_holds_potnavs_frame_and_ratio_inside_leaves(lroom, i):
    """Oracle: potnav's float field and the symbolic A/B at random states inside random leaves (polar ones too)."""
    g, cell = lroom["cells"][i]["gain"], _cell(lroom, i)
    _, nodes, codes = _decoded(lroom, i)
    rng = np.random.default_rng(i)
    L = nodes[codes == 0][rng.choice(int((codes == 0).sum()), 300, replace=False)]
    goal = [tuple(lroom["inputs"]["goal"])] if i == lroom["goal_cell"] else []
    centres = np.array([tuple(v) for v in lroom["cells"][i]["vertices"]] + goal)
    ub = rg.leaf_bounds(g["field_parameters"], g["field"], L, centres, *g["domain"]["speed_ratio"])
    M = frame(g["field_parameters"], hulls(L, centres), g["field"])
    for _ in range(4):
        u, w = (L[:, 2 * a] + rng.random(len(L)) * (L[:, 2 * a + 1] - L[:, 2 * a]) for a in range(2))
        pol = L[:, 6] >= 0
        C = centres[np.maximum(L[:, 6], 0).astype(int)]
        q = np.where(pol[:, None], C + u[:, None] * np.c_[np.cos(w), np.sin(w)], np.c_[u, w])
        keep = cell.contains(q)
        X, DX = cell.field_and_jacobian(q, kind=g["field"])
        Mf = reduced_frame(X[:, 0], X[:, 1], DX[:, 0, 0], DX[:, 0, 1], DX[:, 1, 0], DX[:, 1, 1])
        for m, mf in zip(M, Mf):
            mf = np.broadcast_to(mf, q[:, 0].shape)
            tol = 1e-10 * np.maximum(1.0, np.abs(mf))
            assert np.all(((m.lo - tol <= mf) & (mf <= m.hi + tol))[keep])
        theta = L[:, 4] * (L[:, 5] / L[:, 4]) ** rng.random(len(L))
        s = rng.uniform(*g["domain"]["speed_ratio"], len(L))
        r = ratio_at(cell, q, theta, s, rng.choice([-1.0, 1.0], len(L)), kind=g["field"])
        ok = np.isnan(r) | (r <= ub + 1e-9 * np.abs(ub))
        assert np.all(ok[keep])


def test_theta_bound_holds_the_ratio_on_a_grid():
    """sP + s^2 Q of MATH §6 at a grid of (theta, s, sigma) and random frames is below the bound."""
    rng = np.random.default_rng(3)
    M = [rng.normal(size=50) for _ in range(4)]
    w = [np.abs(rng.normal(size=50)) * 0.1 for _ in range(4)]
    Iv = type(frame.__globals__["Iv"](0.0))
    ub = rg.theta_bound([Iv(m - d, m + d) for m, d in zip(M, w)], np.full(50, 0.2), np.full(50, 1.4), 0.5, 2.0)
    for th in np.linspace(0.2, 1.4, 13):
        for s in np.linspace(0.5, 2.0, 13):
            for sg in (1.0, -1.0):
                c, sn = np.cos(th), np.sin(th)
                Mee, Mep, Mpe, Mpp = (m + d * rng.uniform(-1, 1, 50) for m, d in zip(M, w))
                P = (Mpp - Mee) * c + sg * (c * c * Mpe - sn * sn * Mep) / sn
                Q = -sg * c * Mpe / sn - Mpp
                assert np.all(s * P + s * s * Q <= ub + 1e-12 * np.abs(ub))


def test_a_goal_sector_of_exactly_minus_pi_to_pi_is_rejected(lroom):
    """The float pi is below pi: [-pi, pi] leaves a wedge of 2.4e-16 rad about the goal uncovered."""
    doc = copy.deepcopy(lroom)
    i = doc["goal_cell"]
    roots, _, _ = _decoded(doc, i)
    roots = roots.copy()
    goal = roots[:, 6] == len(doc["cells"][i]["vertices"])
    assert goal.any() and roots[goal, 2].min() < -np.pi and roots[goal, 3].max() > np.pi  # widened by certify
    roots[goal, 2:4] = np.clip(roots[goal, 2:4], -np.pi, np.pi)
    _retree(doc, i, roots=roots)
    v = _gain(doc)
    assert v.verdict == rc.REJECTED and "sector" in v.reason and "corner" in v.reason


def test_a_box_touching_omega_only_on_a_face_line_holds_none_of_it():
    from fractions import Fraction

    from verify.recheck.cover import outside
    square = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    balls = [(Fraction(0), Fraction(0), Fraction(1, 100))]
    H = np.array([[0.2, 0.8, -1.0, 0.0], [0.2, 0.8, -1.0, 1e-12], [0.0, 0.1, 0.0, 0.0], [0.05, 0.1, 0.0, 0.05]])
    assert outside(H, square, balls).tolist() == [True, False, True, False]
