import json

import pytest

from verify.cli import main


@pytest.mark.slow
def test_kbounds_writes_the_per_cell_report(tmp_path, capsys):
    p = tmp_path / "ell.wkt"
    p.write_text("POLYGON ((0 0, 4 0, 4 1, 2 1, 2 3, 0 3, 0 0))")
    args = ["kbounds", str(p), "--goal", "3.5,0.5", "--out", str(tmp_path / "o"), "--jobs", "1",
            "--delta-frac", "0.25", "--theta-lo", "0.2", "--theta-hi", "1.4", "--speed-ratio", "0.8,1.25",
            "--curves"]
    assert main(args) == 1  # K = 20 is below a proven K_min: the deployment's gain is insufficient
    out = capsys.readouterr().out
    assert "K_min" in out and "insufficient" in out.lower()
    doc = json.loads((tmp_path / "o" / "certificate.json").read_text())
    gains = [c["gain"] for c in doc["cells"] if "gain" in c]
    assert gains
    for c in doc["cells"]:  # the goal cell's entry, once certify covers it, states its goal ball
        if c["id"] == doc["goal_cell"] and c.get("gain") is not None:
            assert 0 < c["gain"]["domain"]["goal_delta"]
    for g in gains:
        assert g["K_found"] <= g["K_min"] and g["status"] == "proven"
        assert g["field"] == "gradient"
        d = g["domain"]
        assert (d["theta_lo"], d["theta_hi"], d["speed_ratio"]) == (0.2, 1.4, [0.8, 1.25])
        assert d["delta"] > 0
    md = (tmp_path / "o" / "kbounds.md").read_text()
    assert "| cell | K_min | K_found | gap |" in md
    worst = max((c for c in doc["cells"] if "gain" in c), key=lambda c: c["gain"]["K_min"])
    for c in doc["cells"]:  # one heat map per outlet cell (fewer than --maps), curves for the worst one only
        assert (tmp_path / "o" / f"gain_map_c{c['id']}.png").exists() == ("gain" in c)
        assert (tmp_path / "o" / f"gain_curves_c{c['id']}.png").exists() == (c is worst)
    assert (tmp_path / "o" / f"gain_curves_c{worst['id']}.png").stat().st_size > 1000
    assert f"![cell {worst['id']}](gain_map_c{worst['id']}.png)" in md
    assert "theta_lo -> K_min" in md and "delta -> K_min" in md
    # Lemma 3.4 by the velocity-error route beside it, compared with the orientation route of the same search
    for c in doc["cells"]:
        if "gain" not in c or c["id"] == doc["goal_cell"]:
            assert "edecay" not in c
            continue
        e = c["edecay"]
        assert e["status"] == "proven" and e["field"] == "gradient"
        assert all(lo <= hi for lo, hi in zip(e["m_lo"], e["m_found"]))
        rows = e["comparison"]["rows"]
        assert {r["K_min"] for r in rows} == {c["gain"]["K_min"]}  # no second gain search
        assert all(r["orientation"] == 0.0 for r in rows if r["K"] <= c["gain"]["K_min"])
        assert [r["exit"] for r in rows] == sorted(r["exit"] for r in rows)  # (a) grows with K
    assert "## Lemma 3.4 by the velocity-error route" in md
    assert (tmp_path / "o" / "edecay_routes.png").stat().st_size > 1000
    assert any(r["name"] == "gain.edecay" and r["status"] == "proven" for r in doc["checks"])
    assert main(["kbounds", str(p), "--goal", "3.5,0.5", "--theta-lo", "1.5", "--theta-hi", "1.0"]) == 2
