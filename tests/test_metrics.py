"""Collision detection and clearance against Shapely, rd_back on hand-built paths, and the
fitness of eqs. 11–12 branch by branch."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from conftest import CLUTTER_OBSTACLES, build
from shapely.geometry import LineString, Point, Polygon, box

import navopt
from navopt.evaluation.metrics import (
    clearance_inputs,
    polyline_clearance,
    weighted_fitness,
)
from navopt.evaluation.navigator import Path
from navopt.models.base import D_MIN_FLOOR, paper_terms, step_index

POLYS = [Polygon(ring) for ring in CLUTTER_OBSTACLES]
UNION = shapely.union_all(POLYS)
BOUNDARIES = shapely.union_all([p.exterior for p in POLYS])
BOX = box(0, 0, 40, 40)


def as_path(points) -> Path:
    pts = np.ascontiguousarray(points, dtype=np.float64)
    return Path(points=pts, reached=False, collision=False, steps=len(pts) - 1)


def clearance(scenario, points):
    pts = np.ascontiguousarray(points, dtype=np.float64)
    return polyline_clearance(pts, len(pts), *clearance_inputs(scenario))[:2]


def shapely_collides(points) -> bool:
    line = LineString(points)
    return any(line.intersects(p) for p in POLYS) or not BOX.covers(line)


def random_polylines(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        k = int(rng.integers(2, 14))
        start = rng.uniform(-2.0, 42.0, size=2)
        heading = rng.uniform(-math.pi, math.pi)
        turns = rng.normal(0.0, 0.6, size=k - 1)
        lengths = rng.uniform(0.05, 4.0, size=k - 1)
        headings = heading + np.cumsum(turns)
        steps = lengths[:, None] * np.column_stack([np.cos(headings), np.sin(headings)])
        out.append(np.vstack([start, start + np.cumsum(steps, axis=0)]))
    return out


# ---------------------------------------------------------------------------------------------
# Collision and clearance against Shapely


def test_random_polylines_against_shapely(clutter):
    paths = random_polylines(200, seed=2024)
    free = colliding = 0
    for pts in paths:
        want = shapely_collides(pts)
        hits, d_min = clearance(clutter, pts)
        m = navopt.measure(clutter, as_path(pts))
        assert (hits > 0) == want
        assert (m["collisions"] > 0) == want
        assert m["collisions"] == hits
        line = LineString(pts)
        if not any(line.intersects(p) for p in POLYS):
            assert d_min == pytest.approx(line.distance(UNION), abs=1e-9)
            assert m["d_min"] == pytest.approx(line.distance(UNION), abs=1e-9)
        else:
            assert d_min == 0.0
            assert m["d_min"] == 0.0
        mean = np.mean([Point(p).distance(BOUNDARIES) for p in pts])
        assert m["mean_clearance"] == pytest.approx(mean, abs=1e-9)
        assert m["length"] == pytest.approx(line.length, rel=1e-12)
        free += not want
        colliding += want
    assert free >= 30 and colliding >= 30  # both outcomes are well represented


def test_collisions_count_colliding_segments(clutter):
    # Crosses the thin wall (x in [14, 14.08]) twice and leaves the bounds once.
    pts = [[13.0, 10.0], [15.0, 10.0], [15.0, 12.0], [11.0, 12.0], [11.0, 39.0], [11.0, 40.5]]
    hits, d_min = clearance(clutter, pts)
    assert hits == 3
    assert d_min == 0.0


@pytest.mark.parametrize(
    ("pts", "collides"),
    [
        # box obstacle [5, 10] × [5, 9]
        ([[4.0, 7.5], [6.0, 9.5]], True),  # cuts the corner (5, 9), both endpoints outside
        ([[4.0, 8.0], [6.0, 10.0]], True),  # passes exactly through the corner (5, 9)
        ([[4.0, 8.5], [6.0, 10.5]], False),  # misses the corner by 0.5/√2
        ([[11.0, 4.0], [10.0, 5.0]], True),  # ends exactly on the corner (10, 5)
        ([[4.0, 5.0], [11.0, 5.0]], True),  # slides along the bottom edge
        ([[0.5, 5.0], [4.9, 5.0]], False),  # on the bottom edge's extension line
        ([[7.0, 4.5], [7.0, 9.5]], True),  # straight across, endpoints outside
        # thin wall [14, 14.08] × [2, 16]: one step jumps right over it
        ([[13.95, 10.0], [14.2, 10.1]], True),
        ([[13.0, 16.5], [15.0, 16.5]], False),  # just above its top
        ([[13.0, 17.0], [15.0, 15.0]], True),  # over its top-left corner region, crossing it
        # thin sliver (20,20)-(30,22)-(20,20.3): a step across its tip
        ([[29.5, 22.5], [29.5, 21.0]], True),
        ([[30.5, 22.5], [30.5, 21.0]], False),
        # plank [12, 18] × [30, 30.05]
        ([[15.0, 29.0], [15.1, 31.0]], True),
        # bounds [0, 40]²: closed
        ([[39.0, 20.0], [40.0, 20.0]], False),
        ([[39.0, 20.0], [40.5, 20.0]], True),
        ([[1.0, 1.0], [-0.1, 1.0], [1.0, 1.0]], True),
    ],
)
def test_hand_built_steps(clutter, pts, collides):
    assert shapely_collides(pts) == collides  # the expectation itself, checked by Shapely
    hits, d_min = clearance(clutter, pts)
    assert (hits > 0) == collides
    line = LineString(pts)
    if not any(line.intersects(p) for p in POLYS):
        assert d_min == pytest.approx(line.distance(UNION), abs=1e-12)


def test_corner_miss_distance_hand_worked(clutter):
    # the segment y = x + 4.5 passes the corner (5, 9) at |5 − 9 + 4.5|/√2
    _, d_min = clearance(clutter, [[4.0, 8.5], [6.0, 10.5]])
    assert d_min == pytest.approx(0.5 / math.sqrt(2.0), abs=1e-12)


def test_step_jumping_over_a_thin_obstacle_is_caught_though_no_point_is_inside():
    wall = [[5.0, -5.0], [5.01, -5.0], [5.01, 5.0], [5.0, 5.0]]
    sc = build([wall], start=(0.0, 0.0), goal=(10.0, 0.0), bounds=[-20, -20, 20, 20])
    pts = [[0.0, 0.0], [4.9, 0.0], [5.2, 0.0], [10.0, 0.0]]
    assert not any(Polygon(wall).covers(Point(p)) for p in pts)
    hits, d_min = clearance(sc, pts)
    assert hits == 1
    assert d_min == 0.0
    assert navopt.measure(sc, as_path(pts))["collisions"] == 1


def test_polyline_wholly_inside_an_obstacle_collides():
    # No segment meets an edge, but the path is inside the obstacle: a collision all the same.
    square = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]
    sc = build([square], start=(-5.0, -5.0), goal=(20.0, 20.0), bounds=[-50, -50, 50, 50])
    pts = [[2.0, 2.0], [3.0, 4.0], [5.0, 5.0]]
    hits, d_min = clearance(sc, pts)
    m = navopt.measure(sc, as_path(pts))
    assert hits > 0
    assert m["collisions"] > 0
    assert d_min == 0.0
    assert m["d_min"] == 0.0


def test_mean_clearance_hand_worked():
    square = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]
    sc = build([square], start=(-5.0, -5.0), goal=(20.0, 20.0), bounds=[-50, -50, 50, 50])
    m = navopt.measure(sc, as_path([[3.0, 1.0], [3.0, 3.0], [5.0, 6.0]]))
    assert m["mean_clearance"] == pytest.approx((1.0 + math.sqrt(2.0) + 5.0) / 3.0, rel=1e-14)
    assert m["d_min"] == pytest.approx(1.0, rel=1e-14)
    assert m["length"] == pytest.approx(2.0 + math.sqrt(13.0), rel=1e-14)
    assert m["collisions"] == 0


# ---------------------------------------------------------------------------------------------
# rd_back (the paper's f2) on hand-built paths


def from_headings(degrees, step=1.0, origin=(3.0, 4.0)):
    h = np.radians(np.asarray(degrees, dtype=float))
    steps = step * np.column_stack([np.cos(h), np.sin(h)])
    return np.vstack([origin, origin + np.cumsum(steps, axis=0)])


def rd_back(points):
    sc = build([], bounds=[-1000, -1000, 1000, 1000])
    return navopt.measure(sc, as_path(points))["rd_back"]


@pytest.mark.parametrize(
    ("headings", "expected"),
    [
        ([0, 0, 0, 0, 0], 0),  # straight line
        ([37, 37, 37, 37, 37, 37], 0),  # oblique straight line (turns are float noise)
        ([0, 10, 0, 10, 0, 10, 0], 5),  # turns +10 −10 +10 −10 +10 −10: 5 reversals
        ([0, -8, 0, -8], 2),  # turns −8 +8 −8: 2 reversals
        ([0, 0, 45, 45, 45], 1),  # a single 45° turn
        ([0, 0, -45, -45], 1),  # the same, clockwise
        ([0, 5, 10, 15, 20, 25, 30, 35, 40], 0),  # gentle constant-sense curve
        ([90, 85, 80, 75, 70], 0),  # gentle clockwise curve
        ([0, 40, 80, 120, 160], 4),  # same sense but every turn > π/6
        ([0, 10, -30], 1),  # +10 then −40: one point, counted once for both reasons
        ([0, 60, 0, 60], 3),  # big alternating turns: each point counted once
        ([0, 10, 10, 20], 0),  # a zero turn between two turns of the same sense
        ([0, 20, 0], 1),  # +20 then −20: the second is a reversal
        ([0, 31], 1),  # one interior point, a turn of 31° > 30°
        ([0, 29], 0),  # one interior point, a turn of 29° < 30°
    ],
)
def test_rd_back_hand_worked(headings, expected):
    assert rd_back(from_headings(headings)) == expected


def test_rd_back_ignores_float_noise_on_a_straight_line():
    # Points along a straight line computed independently: turns are rounding noise only.
    t = np.linspace(0.0, 1.0, 50)[:, None]
    pts = np.array([1.1, -2.3]) + t * np.array([17.3, 9.1])
    assert rd_back(pts) == 0


def test_rd_back_zero_for_a_single_step_and_turn_metrics():
    assert rd_back([[0.0, 0.0], [1.0, 0.0]]) == 0
    sc = build([], bounds=[-1000, -1000, 1000, 1000])
    m = navopt.measure(sc, as_path(from_headings([0, 90, 90])))  # one right-angle turn
    assert m["cusps"] == 1
    assert m["max_turn"] == pytest.approx(math.pi / 2, rel=1e-12)
    assert m["angle_over_length"] == pytest.approx((math.pi / 2) / 3.0, rel=1e-12)


# ---------------------------------------------------------------------------------------------
# Fitness, eqs. 11–12


def test_step_index_every_branch():
    got = step_index(
        steps=[40, 40, 40, 200, 123],
        reached=[True, True, False, False, True],
        collision=[False, True, False, True, False],
        max_steps=200,
    )
    np.testing.assert_array_equal(got, [40.0, 240.0, 500.0, 500.0, 123.0])
    # a scenario with its own max_steps scales the penalties
    np.testing.assert_array_equal(
        step_index([7, 7, 7], [True, True, False], [False, True, False], 80), [7.0, 87.0, 200.0]
    )


def test_fitness_terms_hand_worked():
    terms = paper_terms(
        steps=[40, 40, 40, 40, 40],
        reached=[True, True, False, True, True],
        collision=[False, True, False, True, False],
        rd_back=[3, 3, 0, 1, 2],
        d_min=[0.25, 0.0, 1.0, 0.005, 0.02],
        step=[0.5, 0.5, 0.4, 0.5, 0.5],
        d1=[0.8, 0.8, 2.0, 0.5, 0.25],
        max_steps=200,
    )
    want = [
        [20.0, 3.0, 4.0, 1.25],  # reached, collision-free: 40 · 0.5
        [120.0, 3.0, 1.0 / D_MIN_FLOOR, 1.25],  # reached with a collision: (200 + 40) · 0.5
        [200.0, 0.0, 1.0, 0.5],  # not reached: 500 · 0.4
        [120.0, 1.0, 1.0 / D_MIN_FLOOR, 2.0],  # f3 capped below D_MIN_FLOOR
        [20.0, 2.0, 50.0, 4.0],  # d_min above the floor is not capped
    ]
    np.testing.assert_allclose(terms, want, rtol=1e-15)
    assert D_MIN_FLOOR == 0.01  # the documented cap: f3 ≤ 100


def test_weighted_fitness_applies_each_weight():
    terms = np.array([[20.0, 3.0, 4.0, 1.25], [1.0, 0.0, 0.0, 0.0]])
    w = {"length": 1.0, "smoothness": 2.0, "min_distance": 10.0, "safety_distance": 0.5}
    np.testing.assert_allclose(weighted_fitness(terms, w), [20 + 6 + 40 + 0.625, 1.0])
    for k, name in enumerate(["length", "smoothness", "min_distance", "safety_distance"]):
        only = dict.fromkeys(w, 0.0) | {name: 3.0}
        np.testing.assert_allclose(weighted_fitness(terms, only), 3.0 * terms[:, k])
