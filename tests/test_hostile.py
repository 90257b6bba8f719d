"""Hostile and degenerate input through the real CLI: each scenario, ROS and MovingAI file of
tests/data/hostile, files made here (a FIFO, nesting 10^5 deep), and random mutations of good
scenarios and maps (hypothesis) end in exit 0 or 2 with one line naming the file, never 1, never
a traceback, within seconds; a refused import leaves --out uncreated. Also the grid reader's
exactness and its edge count. SVG, GeoJSON and WKT: tests/test_hostile_vector.py."""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
import shapely
from conftest import (
    FAST,
    HOSTILE,
    assert_clean,
    assert_refused,
    mutated,
    run_input,
    truncated,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from navopt.evaluation.metrics import weighted_fitness
from navopt.geometry.overlay import disjoint
from navopt.importers import MapError, base, import_map
from navopt.importers import grid as grid_reader
from navopt.models.base import D_MIN_FLOOR, paper_terms
from navopt.scenario import Scenario, ScenarioError

ROOT = Path(__file__).resolve().parents[1]
MAPS = Path(__file__).resolve().parent / "data" / "maps"
GOOD = json.loads((ROOT / "scenarios" / "env1.json").read_text())

# Each input of the corpus and what its one line must say (images are the maps' helpers).
CORPUS = {
    "big_integer.json": "an integer: 5,000 digits, over the limit of 20",
    "bounds_1e308.json": "bounds[0]",
    "bounds_zero.json": "bounds: a side of 1e-300 is too small",
    "max_steps_huge.json": "max_steps",
    "nan_start.json": "start[0]: must be a finite number",
    "not_object.json": "top level must be a JSON object",
    "param_bounds_1e308.json": "param_bounds.d2[1]",
    "truncated.json": "invalid JSON at line 1",
    "weights_overflow.json": "weights: a path's fitness (eq. 12) could reach inf",
    "alias_bomb.yaml": "YAML aliases (*name) are not accepted",
    "control_chars.yaml": "negate: must be 0 or 1, got '\\x1b[31mred\\nline'",
    "noise_header.yaml": "8000 × 8000 pixels: 64,000,000 cells, over the limit",
    "origin_1e308.yaml": "origin: [1e+308, -2.0, 0.0] lies beyond ±1e+12",
    "pixel_bomb.yaml": "13000 × 13000 pixels: 169,000,000 cells, over the limit",
    "height_superscript.map": "height must be a positive integer, got '²'",
    "rows_mismatch.map": "height is 3 but the map has 2 rows",
    "unknown_cell.map": "line 6 column 3: unknown cell '\\x1b'",
    "width_1e14.map": "a grid of 100000000000000 × 2: 200,000,000,000,000 cells",
    "width_mismatch.map": "line 6: 3 cells, width is 4",
}


def test_the_corpus_is_all_listed():
    inputs = {p.name for p in HOSTILE.iterdir() if p.suffix in (".json", ".yaml", ".map")}
    assert inputs == set(CORPUS)


@pytest.mark.parametrize("name", sorted(CORPUS))
def test_each_hostile_file_is_one_line_and_exit_2(tmp_path, name):
    for file in HOSTILE.iterdir():
        shutil.copy(file, tmp_path / file.name)
    assert_refused(tmp_path / name, tmp_path / "out.json", CORPUS[name])


def test_nesting_100000_deep(tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text('{"name": ' + "[" * 100_000 + "]" * 100_000 + "}")
    assert_refused(deep, tmp_path / "out.json", "nesting depth: 100,001 levels")


@pytest.mark.parametrize("name", ["scenario.json", "grid.map", "world.svg", "room.yaml"])
def test_a_fifo_input_is_refused_at_once(tmp_path, name):
    os.mkfifo(tmp_path / name)
    assert_refused(tmp_path / name, tmp_path / "out.json", "it is a FIFO, not a regular file")


def test_a_fifo_image_is_refused_at_once(tmp_path):
    shutil.copy(MAPS / "room.yaml", tmp_path / "room.yaml")
    os.mkfifo(tmp_path / "room.pgm")
    assert_refused(tmp_path / "room.yaml", tmp_path / "out.json", "room.pgm: cannot read file")


def test_pixel_limit_is_raised_by_its_variable(tmp_path, monkeypatch):
    for name in ("noise_header.yaml", "noise_header.pgm"):
        shutil.copy(HOSTILE / name, tmp_path / name)
    monkeypatch.setenv("NAVOPT_MAX_CELLS", str(8000 * 8000))
    # past navopt's limit the header is read, then the truncated body: still one line, exit 2
    assert_refused(tmp_path / "noise_header.yaml", tmp_path / "out.json", "cannot read")


# -- degenerate numbers in scenarios -------------------------------------------------------------


def test_scenarios_of_the_paper_load_as_written():
    for path in sorted((ROOT / "scenarios").glob("*.json")):
        data = json.loads(path.read_text())
        spec = Scenario.load(path)
        assert list(spec.bounds) == data["bounds"] and list(spec.start) == data["start"]
        assert spec.to_dict()["obstacles"] == Scenario.from_dict(data).to_dict()["obstacles"]


def test_weights_up_to_the_ceiling_keep_every_fitness_finite():
    """The worst path under the largest accepted weights: eq. 12 stays finite."""
    weights = {"length": 1e90, "smoothness": 1e90, "min_distance": 1e90, "safety_distance": 1e90}
    spec = Scenario.from_dict({**GOOD, "weights": weights})
    lo, hi = spec.lower, spec.upper
    terms = paper_terms(
        steps=[spec.max_steps], reached=[False], collision=[True], rd_back=[spec.max_steps],
        d_min=[0.0], step=[hi[0]], d1=[lo[1]], max_steps=spec.max_steps,
    )  # fmt: skip
    terms[:, 0] += 1e6  # the guided model's remaining distance of an unfinished path
    terms[:, 3] = 1 / min(lo[1], D_MIN_FLOOR)  # and its f4, at the least D1 and d_min
    assert math.isfinite(weighted_fitness(terms, spec.weights)[0])
    with pytest.raises(ScenarioError, match="weights: a path's fitness .* over the limit"):
        Scenario.from_dict({**GOOD, "weights": {"length": 1e99}})
    tiny_d1 = {"d1": [1e-101, 1.0]}
    with pytest.raises(ScenarioError, match="param_bounds.d1's low bound"):
        Scenario.from_dict({**GOOD, "param_bounds": tiny_d1})
    assert D_MIN_FLOOR > 0


@pytest.mark.parametrize(
    "change, fragment",
    [
        ({"bounds": [0, 0, 40, 40 + 1e-12]}, None),  # fine: a side needs only 1e-6
        ({"bounds": [1e11, 0, 1e11 + 1e-3, 40]}, "bounds: a side of 0.001"),
        ({"bounds": [0, 0, 5e-324, 40]}, "bounds: a side of 4.94e-324"),
        ({"tolerance": 1e13}, "tolerance"),
        ({"start": [2, 1e300]}, "start[1]"),
        ({"obstacles": [[[1, 1], [1e13, 1], [1, 2]]]}, "obstacles[0][1][0]"),
        ({"param_bounds": {"k1": [1e-300, 1e12]}}, None),
    ],
)
def test_degenerate_numbers_name_the_field(change, fragment):
    if fragment is None:
        Scenario.from_dict({**GOOD, **change})
        return
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict({**GOOD, **change}, source="s.json")
    assert str(info.value).startswith("s.json: ") and fragment in str(info.value), info.value


def test_vertex_limit_is_checked_before_validation(monkeypatch):
    monkeypatch.setenv("NAVOPT_MAX_VERTICES", "15")
    with pytest.raises(ScenarioError, match="obstacles: 16 vertices, over the limit of 15"):
        Scenario.from_dict(GOOD, source="s.json")


# -- grid maps: exact, counted before they are built ----------------------------------------------


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 14), st.integers(1, 14), st.floats(0, 1), st.integers(0, 2**32 - 1))
def test_grid_outline_is_the_union_of_its_cells_and_counted_exactly(rows, cols, density, seed):
    blocked = np.random.default_rng(seed).random((rows, cols)) < density
    identity = (1.0, 0.0, 0.0, 1.0, 0.0, 0.0)
    shapes = grid_reader.grid_shapes(blocked, identity)  # one overlay
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(grid_reader, "OVERLAY_PARTS", 0)  # group by group, as for a noise map
        by_group = grid_reader.grid_shapes(blocked, identity)
    assert sorted(shapely.normalize(p).wkt for p in by_group) == sorted(
        shapely.normalize(p).wkt for p in shapes
    )
    r, c = np.nonzero(blocked)
    cells = shapely.union_all(shapely.box(c, -r - 1.0, c + 1.0, -r * 1.0))
    found = shapely.union_all(shapes) if shapes else shapely.Polygon()
    # the joints add at most 2·PINCH² per diagonal corner; everything else is the cells exactly
    assert found.symmetric_difference(cells).area <= 2 * grid_reader.PINCH**2 * blocked.size
    assert cells.difference(found).area == 0
    assert all(p.is_valid for p in shapes) and disjoint(np.array(shapes, dtype=object))
    edges = sum(shapely.get_num_coordinates(p) - 1 - len(p.interiors) for p in shapes)
    assert edges == grid_reader.outline_edges(blocked)


def test_a_noise_grid_over_the_edge_limit_is_refused_before_building(tmp_path):
    blocked = np.random.default_rng(0).random((1024, 1024)) < 0.3
    begin = time.perf_counter()
    limit = r"outline: \d[\d,]+ edges, over the limit of 1,000 \(raise with NAVOPT_MAX_EDGES"
    with pytest.MonkeyPatch.context() as mp, pytest.raises(MapError, match=limit):
        mp.setenv("NAVOPT_MAX_EDGES", "1000")
        grid_reader.grid_shapes(blocked, (1.0, 0.0, 0.0, 1.0, 0.0, 0.0), "noise.map")
    assert time.perf_counter() - begin < 2


def test_ros_resolution_rescales_the_origin_too():
    at_file = import_map(MAPS / "room.yaml", (-0.75, -0.25), (2.75, 0.25))
    doubled = import_map(MAPS / "room.yaml", (-1.5, -0.5), (5.5, 0.5), resolution=1.0)
    assert at_file["bounds"] == [-1.0, -2.0, 3.0, 0.5]
    assert doubled["bounds"] == [2 * b for b in at_file["bounds"]]
    assert at_file["name"] == "room"  # named after its YAML file


@pytest.mark.parametrize("resolution, fragment", [(1e-300, "too small"), (1e300, "beyond")])
def test_a_resolution_that_collapses_or_overflows_the_map_is_refused(resolution, fragment):
    for path in (MAPS / "room.yaml", MAPS / "grid.map"):
        with pytest.raises(MapError, match=f"--resolution: .*{fragment}"):
            import_map(path, (0.5, -0.5), (1.5, -1.5), resolution=resolution)


# -- random and mutated files through the CLI ------------------------------------------------------


@st.composite
def scenario_texts(draw) -> str:
    data = mutated(draw, {**GOOD, "weights": {"length": 1.0}, "param_bounds": {"d2": [1, 20]}})
    return truncated(draw, json.dumps(data))


ROS_KEYS = {
    "image": "room.pgm",
    "resolution": 0.5,
    "origin": [-1.0, -2.0, 0.0],
    "negate": 0,
    "occupied_thresh": 0.65,
    "free_thresh": 0.196,
    "mode": "trinary",
}


@st.composite
def map_files(draw) -> tuple[str, bytes]:
    if draw(st.booleans()):
        data = mutated(draw, ROS_KEYS)
        return "m.yaml", truncated(draw, json.dumps(data)).encode()  # JSON is YAML
    rows, cols = draw(st.integers(1, 6)), draw(st.integers(1, 6))
    cells = draw(st.lists(st.sampled_from(".@TSx\t"), min_size=rows * cols, max_size=rows * cols))
    header = [
        "type octile",
        f"height {draw(st.sampled_from([rows, rows + 1, 0, -rows, 10**15, '²', 'x']))}",
        f"width {draw(st.sampled_from([cols, cols - 1, 10**14, '1e3', '']))}",
        "map",
    ]
    body = ["".join(cells[r * cols : (r + 1) * cols]) for r in range(rows)]
    return "m.map", truncated(draw, "\n".join(header + body)).encode()


@FAST
@given(text=scenario_texts())
def test_mutated_scenarios_validate_or_exit_2(tmp_path, text):
    path = tmp_path / "s.json"
    path.write_text(text)
    assert_clean(*run_input(path, tmp_path / "unused.json"), path, tmp_path / "unused.json")


@FAST
@given(case=map_files())
def test_mutated_maps_import_or_exit_2(tmp_path, case):
    name, content = case
    shutil.copy(MAPS / "room.pgm", tmp_path / "room.pgm")
    path, out = tmp_path / name, tmp_path / "out.json"
    out.unlink(missing_ok=True)
    path.write_bytes(content)
    assert_clean(*run_input(path, out), path, out)


@pytest.mark.parametrize("spread", [3.0, 0.5])  # disjoint squares; overlapping ones
def test_clean_polygons_skips_the_overlay_only_for_disjoint_shapes(spread, monkeypatch):
    rng = np.random.default_rng(7)
    corners = rng.integers(0, 40, (60, 2)) * spread
    squares = list(shapely.box(corners[:, 0], corners[:, 1], corners[:, 0] + 1, corners[:, 1] + 1))
    bounds = (-1.0, -1.0, 200.0, 200.0)
    overlaid = base.clean_polygons(squares, bounds, "t")
    monkeypatch.setattr(base, "OVERLAY_PARTS", 0)
    fast = base.clean_polygons(squares, bounds, "t")
    assert sorted(p.wkt for p in map(shapely.normalize, fast)) == sorted(
        p.wkt for p in map(shapely.normalize, overlaid)
    )
    assert shapely.union_all(fast).equals(shapely.union_all(squares))
    if spread == 3.0:
        assert len(fast) == 60 and disjoint(np.array(fast, dtype=object))
    else:
        assert len(fast) < 60  # the overlapping squares were merged


@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
@pytest.mark.parametrize("negate", [0, 1])
def test_ros_pixels_are_read_as_map_server_reads_them(tmp_path, monkeypatch, mode, negate):
    """The per-sum lookup gives, pixel by pixel, map_server's rule computed directly."""
    from PIL import Image

    from navopt.importers import ros

    pixels = np.random.default_rng(3).integers(0, 256, (6, 7, 4)).astype(np.uint8)
    pixels[0] = 0
    pixels[1, :, :3] = [[1, 0, 0], [1, 1, 0], [1, 1, 1], [2, 0, 0], [0, 0, 0], [3, 0, 0], [0, 2, 1]]
    pixels[2, :, :3] = 255 - pixels[1, :, :3]
    Image.fromarray(pixels, "RGBA").save(tmp_path / "m.png")
    (tmp_path / "m.yaml").write_text(
        f"image: m.png\nresolution: 1.0\norigin: [0.0, 0.0, 0.0]\nnegate: {negate}\n"
        f"occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: {mode}\n"
    )
    seen = {}
    monkeypatch.setattr(ros, "grid_shapes", lambda blocked, *_: seen.setdefault("b", blocked))
    ros.read(tmp_path / "m.yaml", None)
    for (row, col), blocked in np.ndenumerate(seen["b"]):
        values = [float(v) for v in pixels[row, col]][: 4 if mode == "trinary" else 3]
        mean = sum(values) / len(values)
        mean = 255 - mean if negate else mean
        occupancy = (255 - mean) / 255.0
        free = occupancy < 0.196 and not occupancy > 0.65
        assert blocked == (math.floor(mean) != 0 if mode == "raw" else not free), (row, col)
