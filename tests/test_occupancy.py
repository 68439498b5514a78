"""Occupancy grids in: exact conservative tracing, map_server semantics, MovingAI grids, the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st
from PIL import Image
from scipy import ndimage

from potnav.errors import FormatError, GeometryError
from potnav.footprint import simplify_inside
from potnav.geometry import FreeSpace
from potnav.mapyaml import parse_map_yaml
from potnav.occupancy import (
    OCCUPIED,
    UNKNOWN,
    OccupancyGrid,
    read_map_yaml,
    read_movingai,
)
from potnav.synthmaps import example_map, map_yaml_text, pgm_bytes, slam_image
from potnav.tracing import trace_free
from tests.strategies import free_masks
from verify.cli import main

YAML = "image: {image}\nresolution: 0.5\norigin: [1.0, 2.0, 0.0]\nnegate: {negate}\n" \
       "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: {mode}\n"


def _boxes(F: np.ndarray):
    i, j = np.nonzero(F)
    H = F.shape[0]
    return shapely.union_all(shapely.box(j, H - i - 1, j + 1, H - i))


@given(free_masks())
def test_trace_is_exactly_the_union_of_free_pixels(F):
    g = trace_free(F)
    assert g.is_valid, shapely.is_valid_reason(g)
    assert g.area == F.sum()
    assert g.symmetric_difference(_boxes(F)).area == 0
    parts = len(g.geoms) if g.geom_type == "MultiPolygon" else 1
    assert parts == ndimage.label(F)[1]  # one polygon per 4-connected component: corners do not join
    xy = shapely.get_coordinates(g)
    assert np.array_equal(xy, np.round(xy))  # every vertex is a pixel corner


def test_topology_holes_passages_and_diagonals():
    ring = np.ones((3, 3), bool)
    ring[1, 1] = False
    g = trace_free(ring)
    assert (g.geom_type, len(g.interiors), g.area) == ("Polygon", 1, 8.0)
    rooms = np.zeros((5, 7), bool)
    rooms[:, :3] = rooms[:, 4:] = True
    rooms[:, 3] = False
    rooms[2, 3] = True  # a 1-pixel passage
    g = trace_free(rooms)
    assert g.geom_type == "Polygon" and g.area == 31
    assert g.contains(shapely.Point(3.5, 2.5))
    diag = np.array([[True, False], [False, True]])
    g = trace_free(diag)
    assert g.geom_type == "MultiPolygon" and len(g.geoms) == 2  # no zero-width passage
    assert shapely.intersection(*g.geoms).area == 0
    # a U whose arms touch at a corner: one component, the pocket a hole touching the shell
    u = np.array([[1, 1, 0, 0], [1, 0, 1, 1], [1, 0, 0, 1], [1, 1, 1, 1]], bool)  # (0,1) touches (1,2)
    g = trace_free(u)
    assert g.geom_type == "Polygon" and g.is_valid and g.area == u.sum() and len(g.interiors) == 1
    assert shapely.intersection(shapely.Polygon(g.interiors[0]).boundary, g.exterior).geom_type == "Point"
    # a diagonal wall of obstacles inside a room: holes that touch at corners, one component
    room = np.ones((6, 6), bool)
    room[np.arange(1, 5), np.arange(1, 5)] = False
    g = trace_free(room)
    assert g.geom_type == "Polygon" and len(g.interiors) == 4 and g.is_valid


def test_every_point_of_a_rotated_map_lies_in_a_free_pixel():
    rng = np.random.default_rng(3)
    cells = np.where(rng.random((30, 40)) < 0.75, 0, 100).astype(np.int8)
    grid = OccupancyGrid(cells, resolution=0.05, origin=(3.0, -2.0, 0.7))
    X = grid.free_space()
    free = grid.free_mask()
    # vertices: on pixel corners, each a corner of a free pixel
    rc = grid.pixel_of(shapely.get_coordinates(X))
    assert np.abs(rc - np.round(rc)).max() < 1e-9
    r, c = np.round(rc).astype(int).T
    corner_free = np.zeros(len(r), bool)
    for dr in (-1, 0):
        for dc in (-1, 0):
            i, j = r + dr, c + dc
            ok = (i >= 0) & (i < 30) & (j >= 0) & (j < 40)
            corner_free[ok] |= free[i[ok], j[ok]]
    assert corner_free.all()
    # sampled points: each in a free pixel
    x0, y0, x1, y1 = X.bounds
    q = rng.uniform([x0, y0], [x1, y1], size=(20000, 2))
    q = q[shapely.contains_xy(X, q[:, 0], q[:, 1])]
    i, j = np.floor(grid.pixel_of(q)).astype(int).T
    assert len(q) > 5000 and free[i, j].all()
    # yaw rotates the yaw-0 map about the origin
    flat = OccupancyGrid(cells, resolution=0.05, origin=(3.0, -2.0, 0.0)).free_space()
    turned = shapely.affinity.rotate(flat, 0.7, origin=(3.0, -2.0), use_radians=True)
    assert X.symmetric_difference(turned).area < 1e-9 * X.area


def _pixels_through_yaml(tmp_path, image_name, mode="trinary", negate=0):
    yaml = tmp_path / "m.yaml"
    yaml.write_text(YAML.format(image=image_name, mode=mode, negate=negate))
    return read_map_yaml(yaml).cells.tolist()


def test_map_server_thresholds_on_hand_computed_pixels(tmp_path):
    # p = (255 - v) / 255: 0 -> 1 occupied; 100 -> 0.608 unknown; 205 -> 0.19608 unknown (not < 0.196);
    # 206 -> 0.1922 free; 254 -> free; 89 -> 0.651 occupied
    values = [0, 89, 100, 205, 206, 254]
    (tmp_path / "a.pgm").write_bytes(pgm_bytes(np.array([values], dtype=np.uint8)))
    assert _pixels_through_yaml(tmp_path, "a.pgm") == [[OCCUPIED, OCCUPIED, UNKNOWN, UNKNOWN, 0, 0]]
    # negate: p = v / 255 (89 -> 0.349 unknown, 205 -> 0.804 occupied)
    assert _pixels_through_yaml(tmp_path, "a.pgm", negate=1) == [[0, UNKNOWN, UNKNOWN, OCCUPIED, OCCUPIED, OCCUPIED]]
    # scale: between the thresholds, round(100 (p - 0.196) / (0.65 - 0.196)); 100 -> p 0.6078 -> 91
    assert _pixels_through_yaml(tmp_path, "a.pgm", mode="scale")[0][2] == round(100 * (155 / 255 - 0.196) / 0.454)
    # raw: n = value; 0 free, 1..100 not free, > 100 unknown
    (tmp_path / "r.pgm").write_bytes(pgm_bytes(np.array([[0, 1, 100, 101, 255]], dtype=np.uint8)))
    assert _pixels_through_yaml(tmp_path, "r.pgm", mode="raw") == [[0, 1, 100, UNKNOWN, UNKNOWN]]
    # plain P2 and 16-bit P5 give the same shades
    (tmp_path / "p2.pgm").write_text("P2\n6 1\n255\n" + " ".join(map(str, values)) + "\n")
    assert _pixels_through_yaml(tmp_path, "p2.pgm") == _pixels_through_yaml(tmp_path, "a.pgm")
    wide = (np.array(values, dtype=">u2") * 257).tobytes()
    (tmp_path / "w.pgm").write_bytes(b"P5\n6 1\n65535\n" + wide)
    assert _pixels_through_yaml(tmp_path, "w.pgm") == _pixels_through_yaml(tmp_path, "a.pgm")


def test_png_channels_and_alpha(tmp_path):
    Image.fromarray(np.array([[0, 254, 205]], dtype=np.uint8)).save(tmp_path / "g.png")
    assert _pixels_through_yaml(tmp_path, "g.png") == [[OCCUPIED, 0, UNKNOWN]]
    Image.fromarray(np.array([[0, 254 * 257, 205 * 257]], dtype=np.uint16)).save(tmp_path / "g16.png")
    assert _pixels_through_yaml(tmp_path, "g16.png") == [[OCCUPIED, 0, UNKNOWN]]
    # RGB: the mean of the channels; (255, 0, 0) -> 85 -> p 0.667 occupied; (254, 254, 250) -> 252.67 free
    rgb = np.array([[[255, 0, 0], [254, 254, 250]]], dtype=np.uint8)
    Image.fromarray(rgb).save(tmp_path / "c.png")
    assert _pixels_through_yaml(tmp_path, "c.png") == [[OCCUPIED, 0]]
    # RGBA: trinary averages alpha in ((254*3 + 0) / 4 = 190.5 -> p 0.253 unknown); scale: transparent is unknown
    rgba = np.array([[[254, 254, 254, 0], [254, 254, 254, 255], [0, 0, 0, 128]]], dtype=np.uint8)
    Image.fromarray(rgba, mode="RGBA").save(tmp_path / "a.png")
    assert _pixels_through_yaml(tmp_path, "a.png") == [[UNKNOWN, 0, OCCUPIED]]
    assert _pixels_through_yaml(tmp_path, "a.png", mode="scale") == [[UNKNOWN, 0, UNKNOWN]]


def test_movingai_characters_and_axes(tmp_path):
    p = tmp_path / "m.map"
    p.write_text("type octile\nheight 3\nwidth 4\nmap\n.GS@\nOTW.\n....\n")
    g = read_movingai(p)
    assert g.cells.tolist() == [[0, 0, 0, 100], [100, 100, 100, 0], [0, 0, 0, 0]]
    X = FreeSpace.load(p)
    # x is the column, y the row (downwards): cell (x=3, y=0) is '@', cell (3, 1) is '.'
    assert X.contains([[3.5, 0.5], [3.5, 1.5], [0.5, 0.5]]).tolist() == [False, True, True]
    assert X.area == 8.0
    for text, message in [("type octile\nheight 2\nwidth 4\nmap\n....\n", "1 grid rows"),
                          ("type octile\nheight 1\nwidth 4\nmap\n...\n", "has 3 cells"),
                          ("type octile\nheight 1\nwidth 2\nmap\n.x\n", "holds 'x'"),
                          ("type octile\nwidth 2\nmap\n..\n", "height must be")]:
        p.write_text(text)
        with pytest.raises(FormatError, match=message):
            read_movingai(p)


@pytest.mark.parametrize("text, message", [
    ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\noccupied_thresh: 0.65\n", "lacks free_thresh"),
    ("image: m.pgm\nresolution: 0\norigin: [0, 0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.2\n", "must be > 0"),
    ("image: m.pgm\nresolution: 1\norigin: [0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.2\n", "3 numbers"),
    ("image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\noccupied_thresh: 0.6\nfree_thresh: 0.7\n", "exceeds"),
    ("image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\noccupied_thresh: 0.6\nfree_thresh: -1\n", "outside"),
    ("image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\noccupied_thresh: 0.6\nfree_thresh: 0.1\nfoo: 1\n",
     "unknown key 'foo'"),
    ("image: m.pgm\nresolution: 1\nresolution: 2\n", "repeated key"),
    ("image: m.pgm\nresolution: __import__('os')\norigin: [0, 0, 0]\noccupied_thresh: 0.6\nfree_thresh: 0.1\n",
     "must be a number"),
    ("image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\noccupied_thresh: 0.6\nfree_thresh: 0.1\nmode: fancy\n",
     "not one of"),
])
def test_bad_map_yaml(text, message):
    with pytest.raises(FormatError, match=message):
        parse_map_yaml(text)


def test_simplify_only_removes_free_space():
    grid = OccupancyGrid(np.where(slam_image(200, seed=2) == 254, 0, 100), resolution=0.1)
    exact = grid.free_space()
    n_exact = len(shapely.get_coordinates(exact))
    for tol, fewer in ((0.05, 1.0), (0.2, 0.8), (0.5, 0.6)):  # below the 0.1 pixel size little changes
        simple = simplify_inside(exact, tol)
        assert simple.is_valid and exact.covers(simple)
        assert len(shapely.get_coordinates(simple)) <= fewer * n_exact
        assert simple.area > exact.area * (1 - 20 * tol / math.sqrt(exact.area))


@given(free_masks(), st.floats(0.1, 2.0))
def test_simplify_is_inside_on_random_grids(F, tol):
    exact = trace_free(F)
    try:
        simple = simplify_inside(exact, tol)
    except GeometryError:
        return
    assert exact.covers(simple)


def test_shipped_example_map_and_from_occupancy():
    path = example_map()
    assert path.with_name("map.pgm").read_bytes() == pgm_bytes(slam_image(200, seed=0))
    assert path.read_text() == map_yaml_text("map.pgm", resolution=0.1)
    X = FreeSpace.from_occupancy(path)
    assert X.bounds[0] >= -10.0 and X.bounds[2] <= 10.0 and "200 x 200 cells" in X.source
    assert FreeSpace.load(path).geometry.equals(X.geometry)
    loose = FreeSpace.from_occupancy(path, unknown="free")
    assert loose.area > X.area and loose.geometry.covers(X.geometry)


@pytest.mark.slow
def test_cli_certifies_a_grid_and_records_radius_and_files(tmp_path, monkeypatch, capsys):
    img = np.full((24, 40), 254, dtype=np.uint8)
    img[:, 19:21] = 0
    img[10:14, 19:21] = 254  # a doorway
    (tmp_path / "m.pgm").write_bytes(pgm_bytes(img))
    (tmp_path / "m.yaml").write_text(map_yaml_text("m.pgm", resolution=0.1, origin=(0.0, 0.0, 0.0)))
    monkeypatch.chdir(tmp_path)
    rc = main(["certify", "m.yaml", "--goal", "3.5,1.2", "--robot-radius", "0.1", "--out", "out", "--jobs", "1"])
    assert rc == 0, capsys.readouterr()
    doc = json.loads((tmp_path / "out" / "certificate.json").read_text())
    m = doc["inputs"]["map"]
    assert m["robot_radius"] == 0.1 and m["erosion"]["components_after"] == 1
    assert [f["path"] for f in m["files"]] == ["m.yaml", "m.pgm"] and all(len(f["sha256"]) == 64 for f in m["files"])
    assert m["grid"] == {"rows": 24, "cols": 40, "resolution": 0.1, "origin": [0.0, 0.0, 0.0], "y_down": False,
                         "unknown": "obstacle"}
    # the goal must lie in the eroded free space: 0.05 from a wall is out for a 0.1 robot
    assert main(["simulate", "m.yaml", "--goal", "0.05,1.2", "--start", "0.5,0.5", "--robot-radius", "0.1"]) == 2
    assert "outside the free space" in capsys.readouterr().err
