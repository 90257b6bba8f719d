"""The spatial index (navopt.geometry.spatial) against brute-force scans, and the indexed metrics
against
the brute-force kernels they replaced (tests/brute_force.py), to the bit."""

from __future__ import annotations

import dataclasses
import math

import brute_force
import numpy as np
import pytest
import shapely
from conftest import SCENARIO_DIR, build
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, box

from navopt import Scenario
from navopt.evaluation.metrics import clearance_inputs, measure, polyline_clearance
from navopt.evaluation.navigator import Path
from navopt.geometry.spatial import (
    build_grid,
    edges_in_box,
    edges_within,
    inside_any_obstacle,
    nearest_edge_dist_sq,
)
from navopt.geometry.workspace import Edges, pack_edges, point_edge_dist_sq, point_in_obstacle
from navopt.models.guided import guided_repulsion_at


def segment_edges(coords) -> Edges:
    """Free segments (x1, y1, x2, y2) as one 'obstacle' of Edges (for index queries only)."""
    c = np.asarray(coords, dtype=float).reshape(-1, 4)
    a, b = c[:, :2], c[:, 2:]
    length = np.hypot(*(b - a).T)
    seg = np.column_stack([a, (b - a) / length[:, None], length, b])
    lo, hi = np.minimum(a, b).min(axis=0), np.maximum(a, b).max(axis=0)
    return Edges(
        segments=np.ascontiguousarray(seg),
        offsets=np.array([0, len(c)], dtype=np.int64),
        boxes=np.array([[*lo, *hi]]),
    )


coordinate = st.floats(-50.0, 50.0, allow_nan=False, width=64)
segment = st.tuples(coordinate, coordinate, coordinate, coordinate).filter(
    lambda s: math.hypot(s[2] - s[0], s[3] - s[1]) > 1e-6
)


@settings(max_examples=150, deadline=None)
@given(
    segments=st.lists(segment, min_size=1, max_size=40),
    cell=st.floats(0.3, 30.0),
    point=st.tuples(st.floats(-120.0, 120.0), st.floats(-120.0, 120.0)),
    radius=st.floats(0.0, 80.0),
)
def test_index_finds_exactly_the_edges_within_r(segments, cell, point, radius):
    edges = segment_edges(segments)
    grid = build_grid(edges, cell).arrays
    seg = edges.segments
    x, y = point
    out = np.empty(len(seg), dtype=np.int64)
    m = edges_within(grid, seg, x, y, radius, out)
    want = {j for j in range(len(seg)) if point_edge_dist_sq(x, y, seg, j) <= radius * radius}
    assert sorted(out[:m].tolist()) == sorted(want)
    assert m == len(want)  # each once

    nearest = nearest_edge_dist_sq(grid, seg, x, y, radius, out)
    assert nearest == min(point_edge_dist_sq(x, y, seg, j) for j in range(len(seg)))


@settings(max_examples=150, deadline=None)
@given(
    segments=st.lists(segment, min_size=1, max_size=40),
    cell=st.floats(0.3, 30.0),
    corners=st.tuples(coordinate, coordinate, coordinate, coordinate),
)
def test_box_query_lists_every_edge_whose_box_meets_it_once(segments, cell, corners):
    edges = segment_edges(segments)
    grid = build_grid(edges, cell).arrays
    xlo, xhi = sorted(corners[::2])
    ylo, yhi = sorted(corners[1::2])
    out = np.empty(len(segments), dtype=np.int64)
    m = edges_in_box(grid, xlo, ylo, xhi, yhi, out)
    got = out[:m].tolist()
    assert len(set(got)) == m
    query = box(xlo, ylo, xhi, yhi)
    for j, (x1, y1, x2, y2) in enumerate(segments):
        if box(min(x1, x2), min(y1, y2), max(x1, x2), max(y1, y2)).intersects(query):
            assert j in got


def test_long_edges_span_many_cells_and_come_once():
    # Two edges across the whole map, cells a thousandth of it: each is in ~1,000 cells.
    edges = segment_edges([[0, 0, 100, 100], [0, 100, 100, 0.5]])
    index = build_grid(edges, 0.1)
    assert np.diff(index.start).max() >= 1 and len(index.items) > 1000
    out = np.empty(2, dtype=np.int64)
    assert edges_in_box(index.arrays, -10, -10, 110, 110, out) == 2
    assert edges_within(index.arrays, edges.segments, 50.0, 50.2, 0.25, out) == 2


def test_points_far_outside_the_grid_and_empty_maps():
    edges = segment_edges([[0, 0, 1, 0]])
    grid = build_grid(edges, 0.5).arrays
    out = np.empty(1, dtype=np.int64)
    assert edges_within(grid, edges.segments, 1e6, -1e6, 1.0, out) == 0
    assert nearest_edge_dist_sq(grid, edges.segments, 1e6, 0.0, 0.0, out) == (1e6 - 1) ** 2
    assert nearest_edge_dist_sq(grid, edges.segments, 0.5, 3.0, math.inf, out) == 9.0
    assert edges_in_box(grid, math.nan, 0.0, 1.0, 1.0, out) == 0
    # Points at infinity or NaN return at once instead of widening the search for ever.
    assert nearest_edge_dist_sq(grid, edges.segments, math.inf, 0.0, 0.0, out) == math.inf
    assert nearest_edge_dist_sq(grid, edges.segments, 0.0, -math.inf, 0.0, out) == math.inf
    assert math.isnan(nearest_edge_dist_sq(grid, edges.segments, math.nan, 0.0, 0.0, out))
    empty = pack_edges([])
    egrid = build_grid(empty, 1.0).arrays
    assert nearest_edge_dist_sq(egrid, empty.segments, 0.0, 0.0, 0.0, out) == math.inf


def random_blocks(seed, size=40, cells=6) -> Scenario:
    """A many-edge map: random unit cells merged (shapely) into jagged blocks, some with holes."""
    rng = np.random.default_rng(seed)
    blocked = rng.random((size, size)) < 0.42
    blocked[:2, :2] = blocked[-2:, -2:] = False
    squares = [box(c, r, c + 1, r + 1) for r, c in zip(*np.nonzero(blocked), strict=True)]
    merged = shapely.union_all(squares)
    polys = tuple(shapely.normalize(p.simplify(0)) for p in getattr(merged, "geoms", [merged]))
    return Scenario(
        name=f"blocks-{seed}",
        bounds=(0.0, 0.0, float(size), float(size)),
        start=(0.5, 0.5),
        goal=(size - 0.5, size - 0.5),
        obstacles=polys,
        param_bounds={"d2": (0.5, float(cells))},
    )


@pytest.fixture(scope="module")
def blocks() -> Scenario:
    sc = random_blocks(3)
    assert sc.edges.count > 1000 and any(p.interiors for p in sc.obstacles)
    return sc


def test_inside_test_equals_the_per_obstacle_crossing_number(blocks):
    e = blocks.edges
    grid = blocks.edge_grid.arrays
    out = np.empty(e.count, dtype=np.int64)
    parity = np.zeros(len(blocks.obstacles), dtype=np.bool_)
    rng = np.random.default_rng(5)
    # Random points, and points on vertex rows and columns (rays along edges).
    pts = np.vstack([rng.uniform(-2, 42, (400, 2)), rng.integers(0, 41, (200, 2)) + [0.5, 0.0]])
    union = shapely.union_all(blocks.obstacles)
    for x, y in pts:
        want = any(
            b[0] <= x <= b[2]
            and b[1] <= y <= b[3]
            and point_in_obstacle(x, y, e.segments, e.offsets, i)
            for i, b in enumerate(e.boxes)
        )
        assert inside_any_obstacle(grid, e.segments, e.boxes, x, y, out, parity) == want
        assert not parity.any()
        if union.boundary.distance(Point(x, y)) > 1e-9:
            assert want == union.contains(Point(x, y))


def random_paths(scenario, count, seed, steps=(2, 60)):
    """Random walks of small steps (like navigated paths) from random points of the map."""
    rng = np.random.default_rng(seed)
    xmin, ymin, xmax, ymax = scenario.bounds
    union = shapely.union_all(scenario.obstacles)
    out = []
    for k in range(count):
        n = int(rng.integers(*steps))
        start = rng.uniform((xmin - 1, ymin - 1), (xmax + 1, ymax + 1))
        while k % 2 and union.intersects(Point(start)):  # half start in free space
            start = rng.uniform((xmin, ymin), (xmax, ymax))
        heading = rng.uniform(-math.pi, math.pi) + np.cumsum(rng.normal(0.0, 0.4, n - 1))
        length = rng.uniform(0.05, 0.6, n - 1)[:, None]
        moves = length * np.column_stack([np.cos(heading), np.sin(heading)])
        out.append(np.ascontiguousarray(np.vstack([start, start + np.cumsum(moves, axis=0)])))
    # A single point.
    out.append(np.array([scenario.start], dtype=float))
    return out


MAPS = ["env1", "env2", "env3", "blocks"]


@pytest.mark.parametrize("name", MAPS)
@pytest.mark.parametrize("walls", [False, True])
def test_indexed_metrics_equal_the_brute_force_ones_to_the_bit(name, walls, blocks):
    sc = blocks if name == "blocks" else Scenario.load(SCENARIO_DIR / f"{name}.json")
    e = sc.edges
    seg, boxes, bounds, grid, *_ = clearance_inputs(sc)
    hits = free = 0
    for pts in random_paths(sc, 150, seed=len(name) + walls):
        n = len(pts)
        collisions, d_min, mean = polyline_clearance(pts, n, seg, boxes, bounds, grid, walls)
        want = brute_force.polyline_clearance(pts, n, seg, e.offsets, boxes, bounds, walls)
        assert (collisions, d_min) == want
        assert mean == brute_force.mean_clearance(pts, n, seg, bounds, walls)
        hits += collisions > 0
        free += collisions == 0 and n > 1
    assert hits >= 10 and free >= 10  # colliding and free paths were both tried


def test_the_guided_model_counts_the_walls_for_clearance():
    # One small block far from a path that runs 0.3 from the bottom wall.
    sc = build(
        [[[20, 20], [22, 20], [22, 22], [20, 22]]],
        start=(5, 0.3),
        goal=(15, 0.3),
        bounds=[0, 0, 40, 40],
    )
    path = Path(
        points=np.array([[5.0, 0.3], [10.0, 0.4], [15.0, 0.3]]),
        reached=True,
        collision=False,
        steps=2,
    )
    paper = measure(sc, path)
    guided = measure(dataclasses.replace(sc, model="guided"), path)
    line = LineString(path.points)
    assert paper["d_min"] == pytest.approx(line.distance(sc.obstacles[0]), abs=1e-12)
    assert guided["d_min"] == pytest.approx(0.3, abs=1e-12)
    assert guided["mean_clearance"] == pytest.approx((0.3 + 0.4 + 0.3) / 3, abs=1e-12)
    assert paper["collisions"] == guided["collisions"] == 0
    # Leaving the bounds crosses a wall: a collision in both models, d_min 0 in the guided one.
    out = Path(points=np.array([[5.0, 0.3], [10.0, -0.2]]), reached=False, collision=True, steps=1)
    assert measure(sc, out)["collisions"] == 1 and measure(sc, out)["d_min"] > 0.3
    assert measure(dataclasses.replace(sc, model="guided"), out)["d_min"] == 0.0


def test_guided_repulsion_through_the_index_equals_the_all_edge_loop(blocks):
    walls = pack_edges([box(*blocks.bounds)]).segments
    seg = blocks.edges.segments
    grid = blocks.edge_grid.arrays
    near = np.empty(len(seg), dtype=np.int64)
    rng = np.random.default_rng(11)
    nonzero = 0
    for (x, y), d1, d2 in zip(
        rng.uniform(-1, 41, (300, 2)),
        rng.uniform(0.1, 1.0, 300),
        rng.uniform(1.0, 6.0, 300),
        strict=True,
    ):
        got = guided_repulsion_at(x, y, 1.3, d1, d2, seg, walls, grid, near)
        want = brute_force.guided_repulsion(x, y, 1.3, d1, d2, seg, walls)
        # The same terms, summed in another order.
        scale = 1e-12 * (1.0 + abs(want[0]) + abs(want[1]))
        assert abs(got[0] - want[0]) <= scale and abs(got[1] - want[1]) <= scale
        nonzero += want != (0.0, 0.0)
    assert nonzero > 100
