"""The closed-form field (eqs. 1–8) against numerical quadrature, and the field's structure:
per-obstacle D1/D2 gating, superposition, and equivariance under rigid motions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import build, params, quad_edge, quad_polygon, rel_err, rotation
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

import navopt
from navopt.models.base import edge_integral

TOL = 1e-9

# Exact unit vectors for the axis directions, so "vertical" really is vertical.
EXACT = {0: (1.0, 0.0), 90: (0.0, 1.0), 180: (-1.0, 0.0), 270: (0.0, -1.0)}
ANGLES = [0, 7, 30, 45, 60, 89.999, 90, 90.001, 120, 135, 150, 180, 200, 225, 270, 300, 330, 359]


def direction(deg):
    if deg in EXACT:
        return np.array(EXACT[deg])
    t = math.radians(deg)
    return np.array([math.cos(t), math.sin(t)])


def one_edge(a, b):
    """Edge a→b as the kernel's packed row (ax, ay, ux, uy, length), built by hand."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    length = math.hypot(*(b - a))
    u = (b - a) / length
    return np.array([[a[0], a[1], u[0], u[1], length]])


def closed_form(r, a, b, d1):
    seg = one_edge(a, b)
    return np.array(edge_integral(float(r[0]), float(r[1]), seg, 0, d1 * d1))


def point_in_frame(a, u, along, perp):
    """The point `along` units along the edge from a and `perp` units to its left."""
    n = np.array([-u[1], u[0]])
    return a + along * u + perp * n


def _seg_dist(r, a, b):
    r, a, b = (np.asarray(v, dtype=float) for v in (r, a, b))
    ab = b - a
    t = min(1.0, max(0.0, float(np.dot(r - a, ab) / np.dot(ab, ab))))
    return float(np.linalg.norm(r - (a + t * ab)))


# ---------------------------------------------------------------------------------------------
# edge_integral against quad


def test_vertical_edge_both_directions():
    a, b = np.array([3.0, -2.0]), np.array([3.0, 5.0])
    d1 = 0.8
    for r in [(5.0, 1.0), (1.0, -4.0), (3.0, 7.5), (0.5, 9.0), (3.9, 1.5), (-10.0, 20.0)]:
        want = quad_edge(r, a, b, d1)
        assert rel_err(closed_form(r, a, b, d1), want) <= TOL
        assert rel_err(closed_form(r, b, a, d1), want) <= TOL


def test_horizontal_edge_both_directions():
    a, b = np.array([-4.0, 1.0]), np.array([2.0, 1.0])
    d1 = 1.3
    for r in [(0.0, 3.0), (0.0, -1.0), (-6.0, 1.0), (4.0, 1.2), (2.5, -3.0), (50.0, 40.0)]:
        want = quad_edge(r, a, b, d1)
        assert rel_err(closed_form(r, a, b, d1), want) <= TOL
        assert rel_err(closed_form(r, b, a, d1), want) <= TOL


def test_point_straight_above_midpoint_has_no_along_component():
    # By symmetry the field of a horizontal edge at a point above its midpoint is vertical,
    # and for the infinite-line limit it tends to 2p/(p^2 - D1^2) (hand-worked).
    a, b = np.array([-1e4, 0.0]), np.array([1e4, 0.0])
    e = closed_form((0.0, 2.0), a, b, 1.0)
    assert abs(e[0]) <= 1e-12 * abs(e[1])
    assert e[1] == pytest.approx(2 * 2.0 / (4.0 - 1.0), rel=1e-7)


@pytest.mark.parametrize("deg", ANGLES)
@pytest.mark.parametrize("reverse", [False, True], ids=["forward", "reverse"])
def test_oblique_edges_sweep(deg, reverse):
    u = direction(deg)
    length = 4.0
    a = np.array([1.5, -0.5])
    b = a + length * u
    d1 = 0.7
    frame = [
        (-2.0, 1.5),
        (0.3 * length, 1.2),
        (0.5 * length, -2.5),
        (length + 1.5, 0.4),
        (length + 5.0, -6.0),
        (-0.5, -0.9),
        (2.0, 10.0),
    ]
    for along, perp in frame:
        r = point_in_frame(a, u, along, perp)
        assert _seg_dist(r, a, b) > d1
        want = quad_edge(r, a, b, d1)
        got = closed_form(r, b, a, d1) if reverse else closed_form(r, a, b, d1)
        assert rel_err(got, want) <= TOL, (deg, along, perp)


@pytest.mark.parametrize("deg", [0, 37, 90, 143, 180, 251, 270])
@pytest.mark.parametrize("end", ["before_a", "after_b"])
@pytest.mark.parametrize("rel", [1e-6, -1e-6, 1e-9, -1e-9, 1e-12, 0.0])
@pytest.mark.parametrize("gap", [0.01, 0.3, 1.0])
def test_foot_just_off_the_edge_with_p_near_d1(deg, end, rel, gap):
    """|p| ≈ D1 with the foot of the perpendicular just off the segment: the textbook I0 form
    is 0/0 there (c = |p|² − D1² ≈ 0), yet the point is in range (endpoint distance > D1)."""
    d1 = 1.0
    length = 3.0
    u = direction(deg)
    a = np.array([1.0, 2.0])
    b = a + length * u
    along = -gap if end == "before_a" else length + gap
    r = point_in_frame(a, u, along, d1 * (1.0 + rel))
    assert _seg_dist(r, a, b) > d1
    want = quad_edge(r, a, b, d1)
    assert rel_err(closed_form(r, a, b, d1), want) <= TOL
    assert rel_err(closed_form(r, b, a, d1), want) <= TOL


@pytest.mark.parametrize("deg", [0, 37, 90, 200, 270])
@pytest.mark.parametrize("perp", [0.5, 0.05, 1e-4, 1e-8, 0.0])
def test_inside_d1_laterally_but_out_of_range_by_endpoint(deg, perp):
    """|p| < D1 while the endpoint distance exceeds D1 (c < 0), up to points on the edge's
    extension line (p = 0)."""
    d1 = 1.0
    length = 2.5
    u = direction(deg)
    a = np.array([-3.0, 4.0])
    b = a + length * u
    for along in (-1.05, -1.5, -3.0, length + 1.2, length + 7.0):
        r = point_in_frame(a, u, along, perp)
        if _seg_dist(r, a, b) <= d1:
            continue
        want = quad_edge(r, a, b, d1)
        assert rel_err(closed_form(r, a, b, d1), want) <= TOL, along
        assert rel_err(closed_form(r, b, a, d1), want) <= TOL, along


@pytest.mark.parametrize("deg", [0, 37, 90, 200])
def test_foot_on_edge_close_to_d1(deg):
    d1 = 1.0
    length = 3.0
    u = direction(deg)
    a = np.array([0.0, 0.0]) if deg in EXACT else np.array([1.0, 2.0])
    b = a + length * u
    for rel in (1e-6, 1e-4, 1e-2):
        for along in (0.0, 1.0, 1.5, length):
            r = point_in_frame(a, u, along, d1 * (1.0 + rel))
            want = quad_edge(r, a, b, d1)
            assert rel_err(closed_form(r, a, b, d1), want) <= TOL, (rel, along)


@pytest.mark.parametrize("far", [1e2, 1e3, 1e4, 1e5])
@pytest.mark.parametrize("deg", [0, 45, 90, 160, 270, 300])
def test_very_far_points(far, deg):
    a, b = np.array([1.0, 1.0]), np.array([3.0, 2.5])
    d1 = 0.9
    u = direction(deg)
    r = a + far * u
    want = quad_edge(r, a, b, d1)
    assert rel_err(closed_form(r, a, b, d1), want) <= TOL
    assert rel_err(closed_form(r, b, a, d1), want) <= TOL


# ---------------------------------------------------------------------------------------------
# The full field: gating, superposition, attraction

PENTAGON = [[0.0, 0.0], [4.0, -1.0], [6.0, 2.0], [3.0, 5.5], [-0.5, 3.0]]


def test_polygon_field_is_the_quad_sum_over_its_edges():
    sc = build([PENTAGON], start=(-20.0, -20.0), goal=(30.0, 30.0))
    p = params(k1=0.0, k2=1.7, q_obstacle=0.6, d1=0.8, d2=4.0)
    poly = Polygon(PENTAGON)
    pts = np.array([[-1.5, -1.0], [7.5, 2.0], [3.0, 7.0], [2.0, -2.5], [-2.5, 4.5], [6.5, 5.0]])
    got = navopt.field(sc, p, pts)
    for r, e in zip(pts, got, strict=True):
        assert p.d1 < poly.exterior.distance(Point(r)) <= p.d2
        want = p.k2 * p.q_obstacle * quad_polygon(r, PENTAGON, p.d1)
        assert rel_err(e, want) <= TOL


def test_obstacle_contributes_all_of_its_edges_even_the_far_ones():
    # A long thin rectangle: a point near its left end is within D2 of the left edge only,
    # yet the far right edge (21.5 away) and the long edges must contribute as well.
    rect = [[0.0, 0.0], [20.0, 0.0], [20.0, 1.0], [0.0, 1.0]]
    sc = build([rect])
    p = params(k1=0.0, d1=0.5, d2=3.0)
    r = np.array([-1.5, 0.5])
    got = navopt.field(sc, p, r)[0]
    full = quad_polygon(r, rect, p.d1)
    near_only = quad_edge(r, rect[3], rect[0], p.d1)
    assert rel_err(got, full) <= TOL
    assert rel_err(got, near_only) > 1e-3


def test_no_edge_contributes_when_the_least_distance_is_inside_d1():
    # Distance 0.5 to the top edge (≤ D1 = 0.6) but 1.0 to the bottom edge (inside (D1, D2]):
    # the obstacle contributes nothing, the field is the pure attraction.
    rect = [[0.0, 0.0], [4.0, 0.0], [4.0, 0.5], [0.0, 0.5]]
    goal = (10.0, 7.0)
    sc = build([rect], goal=goal)
    p = params(q_goal=2.0, k1=1.5, k2=5.0, d1=0.6, d2=3.0)
    r = np.array([2.0, 1.0])
    e = navopt.field(sc, p, r)[0]
    assert_pure_attraction(e, r, goal, p)


def assert_pure_attraction(e, r, goal, p):
    to_goal = np.asarray(goal, dtype=float) - r
    want = p.k1 * p.q_goal * to_goal / np.linalg.norm(to_goal)
    assert np.linalg.norm(e) == pytest.approx(p.k1 * p.q_goal, rel=1e-14)
    np.testing.assert_allclose(e, want, rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize(
    ("r", "feels_obstacle"),
    [
        ((11.0, 5.0), False),  # distance exactly D1 = 1: excluded (needs d > D1)
        ((10.5, 5.0), False),  # inside D1
        ((10.0, 5.0), False),  # on the edge
        ((5.0, 5.0), False),  # inside the obstacle
        ((11.0 + 1e-6, 5.0), True),  # just beyond D1
        ((12.0, 5.0), True),  # distance exactly D2 = 2: included (d ≤ D2)
        ((12.0 + 1e-9, 5.0), False),  # just beyond D2
        ((12.0, 12.0), False),  # corner distance 2√2 > D2
        ((11.0, 11.0), True),  # corner distance √2 in (D1, D2]
        ((40.0, -30.0), False),  # far away
    ],
)
def test_d1_d2_gating(r, feels_obstacle):
    square = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]
    goal = (-20.0, 30.0)
    sc = build([square], goal=goal)
    p = params(q_goal=0.7, k1=3.0, k2=2.0, q_obstacle=1.5, d1=1.0, d2=2.0)
    r = np.array(r, dtype=float)
    e = navopt.field(sc, p, r)[0]
    if feels_obstacle:
        to_goal = np.asarray(goal) - r
        attraction = p.k1 * p.q_goal * to_goal / np.linalg.norm(to_goal)
        want = attraction + p.k2 * p.q_obstacle * quad_polygon(r, square, p.d1)
        assert rel_err(e, want) <= TOL
        assert np.linalg.norm(e - attraction) > 1e-3
    else:
        assert_pure_attraction(e, r, goal, p)


def test_attraction_only_in_an_empty_workspace(empty):
    p = params(q_goal=1.7, k1=0.3)
    rng = np.random.default_rng(5)
    pts = rng.uniform(-10, 60, size=(50, 2))
    e = navopt.field(empty, p, pts)
    for r, v in zip(pts, e, strict=True):
        assert_pure_attraction(v, r, empty.goal, p)


def test_superposition_over_obstacles():
    a = PENTAGON
    b = [[9.0, 0.0], [12.0, 0.5], [10.0, 4.0]]
    c = [[2.0, 8.0], [7.0, 8.0], [7.0, 8.3], [2.0, 8.3]]
    goal = (40.0, -25.0)
    p = params(q_goal=1.1, k1=0.9, k2=2.2, q_obstacle=0.8, d1=0.6, d2=5.0)
    pts = np.random.default_rng(11).uniform(-4.0, 14.0, size=(300, 2))
    whole = navopt.field(build([a, b, c], goal=goal), p, pts)
    to_goal = np.asarray(goal) - pts
    attraction = p.k1 * p.q_goal * to_goal / np.linalg.norm(to_goal, axis=1)[:, None]
    parts = sum(navopt.field(build([o], goal=goal), p, pts) - attraction for o in (a, b, c))
    scale = np.linalg.norm(attraction, axis=1) + np.linalg.norm(parts, axis=1)
    err = np.linalg.norm(whole - attraction - parts, axis=1)
    assert np.all(err <= 1e-12 * scale)
    # and the repelled points really feel more than one obstacle somewhere
    felt = [
        np.linalg.norm(navopt.field(build([o], goal=goal), p, pts) - attraction, axis=1) > 0
        for o in (a, b, c)
    ]
    assert np.any(np.sum(felt, axis=0) >= 2)


def test_field_accepts_a_single_point_and_rejects_bad_shapes(env2):
    p = params()
    assert navopt.field(env2, p, (5.0, 5.0)).shape == (1, 2)
    with pytest.raises(ValueError):
        navopt.field(env2, p, np.zeros((3, 3)))


# ---------------------------------------------------------------------------------------------
# Equivariance: a rigid motion of the whole scenario moves the field with it.

BASE = [
    PENTAGON,
    [[9.0, 0.0], [12.0, 0.5], [10.0, 4.0]],
    [[2.0, 8.0], [7.0, 8.0], [7.0, 8.3], [2.0, 8.3]],
]
BASE_GOAL = np.array([15.0, 12.0])
BASE_START = np.array([-6.0, -5.0])


def moved(theta, shift):
    R = rotation(theta)
    obstacles = [[R @ np.asarray(v) + shift for v in ring] for ring in BASE]
    return build(obstacles, start=R @ BASE_START + shift, goal=R @ BASE_GOAL + shift), R


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    theta=st.floats(-math.pi, math.pi),
    shift=st.tuples(st.floats(-200, 200), st.floats(-200, 200)),
    x=st.floats(-4.0, 14.0),
    y=st.floats(-4.0, 12.0),
    d1=st.floats(0.2, 1.5),
    extra=st.floats(0.5, 6.0),
)
def test_rigid_motion_equivariance(theta, shift, x, y, d1, extra):
    p = params(q_goal=1.3, k1=0.8, k2=1.9, q_obstacle=1.1, d1=d1, d2=d1 + extra)
    r = np.array([x, y])
    # Stay away from the gating thresholds and from the singular band where a rounding-level
    # move of the geometry changes the field by more than the tolerance.
    for ring in BASE:
        d = Polygon(ring).exterior.distance(Point(r))
        assume(abs(d - p.d1) > 0.05 and abs(d - p.d2) > 1e-6)
    shift = np.array(shift)
    base = build(BASE, start=BASE_START, goal=BASE_GOAL)
    other, R = moved(theta, shift)
    e = navopt.field(base, p, r)[0]
    e_moved = navopt.field(other, p, R @ r + shift)[0]
    repulsion = navopt.field(base, params(**{**p.to_dict(), "k1": 0.0}), r)[0]
    scale = p.k1 * p.q_goal + np.linalg.norm(repulsion)
    assert np.linalg.norm(e_moved - R @ e) <= 1e-9 * scale
