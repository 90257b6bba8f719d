"""The reference optimum: hand-computed lengths, the measured clearance never below the one asked
for, and agreement with an unpruned visibility graph (every vertex pair tested) in networkx."""

import math
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
import shapely
from brute_force import dense_shortest_path
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import navopt
from navopt import Scenario, ScenarioError
from navopt.algorithms.termination import StopRule
from navopt.geometry import mesh_search
from navopt.geometry.optimum import (
    INFLATION,
    QUAD_SEGS,
    NoPathError,
    against_optimum,
    buffer_pairs,
    optimal_length,
    shortest_path,
)

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
DATA = Path(__file__).resolve().parent / "data"
SQUARE = [[15, 15], [25, 15], [25, 25], [15, 25]]


def scenario(obstacles, start=(5, 5), goal=(35, 35), bounds=(0, 0, 40, 40), tolerance=0.5):
    return Scenario.from_dict(
        {
            "name": "t",
            "bounds": list(bounds),
            "start": list(start),
            "goal": list(goal),
            "obstacles": obstacles,
            "tolerance": tolerance,
        }
    )


def around_square(c):
    """Start (5, 5) to goal (35, 35) around the corner (15, 25) of SQUARE kept c away: two tangents
    of length √(500 − c²) and the arc between their tangent points on the circle of radius c."""
    half_chord = math.acos(c / math.sqrt(500))
    arc = math.pi + math.atan(2) - math.atan(0.5) - 2 * half_chord
    return 2 * math.sqrt(500 - c * c) + c * arc


def over_wall(c):
    """Start (5, 5) to goal (35, 5) over the wall [19, 21] × [0, 30] kept c away: each tangent
    leaves at angle atan2(25, 14) + asin(c / d) and turns back to horizontal on each arc."""
    d = math.hypot(14, 25)
    turn = math.atan2(25, 14) + math.asin(c / d)
    return 2 * math.sqrt(d * d - c * c) + 2 + 2 * c * turn


WALL = [[19, 0], [21, 0], [21, 30], [19, 30]]
ENCLOSED = [  # a room around (20, 20)
    [[10, 10], [30, 10], [30, 12], [10, 12]],
    [[10, 28], [30, 28], [30, 30], [10, 30]],
    [[10, 11], [12, 11], [12, 29], [10, 29]],
    [[28, 11], [30, 11], [30, 29], [28, 29]],
]


def test_empty_workspace_is_a_straight_line():
    s = scenario([], start=(3, 4), goal=(30, 37))
    for c in (0.0, 2.0):
        result = shortest_path(s, c)
        assert result.length == pytest.approx(math.hypot(27, 33), abs=1e-12)
        assert result.points.tolist() == [[3, 4], [30, 37]]
        assert result.clearance == math.inf


def test_square_goes_round_a_corner():
    result = shortest_path(scenario([SQUARE]))
    assert result.length == pytest.approx(2 * math.sqrt(500), abs=1e-12)
    assert result.points[1].tolist() in ([15, 25], [25, 15])
    assert result.clearance == 0.0


@pytest.mark.parametrize("c", [0.25, 1.0, 3.0])
def test_square_with_clearance_follows_the_arc(c):
    """The buffered outline lies between the offset curves at c and c·INFLATION, so the result is
    bracketed by the exact arc paths at those two radii."""
    result = shortest_path(scenario([SQUARE]), c)
    assert around_square(c) - 1e-9 <= result.length <= around_square(c * INFLATION) + 1e-9
    assert c - 1e-9 <= result.clearance <= c * INFLATION


def test_wall_forces_a_detour():
    result = shortest_path(scenario([WALL], goal=(35, 5)))
    assert result.length == pytest.approx(2 * math.hypot(14, 25) + 2, abs=1e-12)
    assert result.points.tolist() == [[5, 5], [19, 30], [21, 30], [35, 5]]


@pytest.mark.parametrize("c", [0.5, 2.0])
def test_wall_with_clearance(c):
    result = shortest_path(scenario([WALL], goal=(35, 5)), c)
    assert over_wall(c) - 1e-9 <= result.length <= over_wall(c * INFLATION) + 1e-9
    assert result.clearance >= c - 1e-9


def test_clearance_holds_where_a_corner_gets_one_wide_chord():
    """GEOS rounds a corner's arc to round(angle / quantum) chords: a turn of 1.45 quanta becomes a
    single chord spanning 1.45 quanta, the widest there is. The path runs along that chord."""
    turn = 1.45 * math.pi / (2 * QUAD_SEGS)
    dx, dy = 10 * math.cos(turn / 2), 10 * math.sin(turn / 2)
    roof = [[20 - dx, 25 - dy], [20, 25], [20 + dx, 25 - dy], [20, 5]]
    result = shortest_path(scenario([roof], start=(5, 24), goal=(35, 24)), 1.0)
    assert result.clearance >= 1.0 - 1e-9
    assert result.clearance == pytest.approx(INFLATION * math.cos(turn / 2), rel=1e-9)


def test_clearance_holds_round_concave_and_acute_obstacles():
    obstacles = [
        [[10, 10], [20, 10], [20, 15], [10, 15]],
        [[25, 20], [32, 22], [28, 30]],
        [[5, 20], [15, 20], [15, 22], [7, 22], [7, 35], [5, 35]],
        [[20, 30], [26, 36], [18, 34]],
    ]
    for start, goal in [((2, 2), (38, 38)), ((2, 38), (38, 2)), ((10, 28), (38, 10))]:
        for c in (0.7, 1.5):
            assert shortest_path(scenario(obstacles, start, goal), c).clearance >= c - 1e-9
    s = scenario(obstacles, (2, 2), (38, 38))
    assert optimal_length(s, 0.7) == pytest.approx(unpruned_length(s, 0.7), rel=1e-12)


def test_clearance_keeps_off_the_walls():
    """A wall that leaves a 2-wide gap below the top bound: clearance 0.9 still fits through, and
    the path stays 0.9 from the top bound, not only from the obstacle."""
    s = scenario([[[19, 0], [21, 0], [21, 38], [19, 38]]], goal=(35, 5))
    result = shortest_path(s, 0.9)
    assert result.points[:, 1].max() <= 40 - 0.9 + 1e-9
    assert result.clearance >= 0.9 - 1e-9
    with pytest.raises(NoPathError, match="no path"):
        shortest_path(s, 1.01)


def test_gap_closes_with_clearance():
    wall = [[[19, 0], [21, 0], [21, 20], [19, 20]], [[19, 21], [21, 21], [21, 40], [19, 40]]]
    s = scenario(wall, start=(5, 20.5), goal=(35, 20.5))
    assert optimal_length(s) == pytest.approx(30, abs=1e-12)
    assert optimal_length(s, 0.4) == pytest.approx(30, abs=1e-12)
    with pytest.raises(NoPathError):
        shortest_path(s, 0.6)


def test_enclosed_start_has_no_path():
    with pytest.raises(NoPathError, match="no path from start"):
        shortest_path(scenario(ENCLOSED, start=(20, 20), goal=(35, 35)))


def test_compare_measures_a_path_against_both_references():
    s = scenario([SQUARE])
    path = np.array([[5, 5], [5, 30], [35, 35]], dtype=float)
    length = 25 + math.hypot(30, 5)
    out = against_optimum(s, path, d_min=3.0, arrived=True)
    assert out["optimal_length"] == pytest.approx(around_square(0), abs=1e-12)
    assert out["goal_gap"] == 0.0 and out["goal_gap_same_clearance"] == 0.0
    assert out["length_ratio"] == pytest.approx(length / around_square(0), rel=1e-12)
    c = out["reference_clearance"]
    assert c == pytest.approx(3.0 / INFLATION, rel=1e-8) and c < 3.0 / INFLATION  # path keeps 3
    same = shortest_path(s, c)
    assert out["optimal_length_same_clearance"] == same.length
    assert out["length_ratio_same_clearance"] == pytest.approx(length / same.length, rel=1e-12)
    assert out["optimal_path_same_clearance"] == same.points.tolist()
    # The path and the goal are 5 from the walls: a larger clearance is capped there...
    assert against_optimum(s, path, d_min=7.0, arrived=True)[
        "reference_clearance"
    ] == pytest.approx(5.0 / INFLATION, rel=1e-8)
    # ...and so it is when the path itself passes nearer a wall than its ends do.
    hugging = np.array([[5, 5], [2, 20], [5, 30], [35, 35]], dtype=float)
    assert against_optimum(s, hugging, d_min=3.0, arrived=True)[
        "reference_clearance"
    ] == pytest.approx(2.0 / INFLATION, rel=1e-8)


def test_the_clearance_is_waived_within_the_arrival_radius_of_the_goal():
    # The goal is 0.5 from the square's east side: no path keeps 1.2 all the way to it, but one
    # that keeps 1.2 until it is within 1 of the goal does, straight in from the east.
    s = scenario([SQUARE], start=(35, 20), goal=(25.5, 20))
    with pytest.raises(ValueError, match="within clearance"):
        shortest_path(s, 1.2)
    assert optimal_length(s) == pytest.approx(9.5, abs=1e-12)
    assert shortest_path(s, 1.2, arrival=1.0).length == pytest.approx(9.5, abs=1e-12)
    # From the west the path must go round the square: at 1.2 outside the arrival disc.
    west = scenario([SQUARE], start=(5, 20), goal=(25.5, 20))
    around = shortest_path(west, 1.2, arrival=1.0)
    assert around.length > optimal_length(west) + 1
    outside = shapely.LineString(around.points).difference(
        shapely.Point(west.goal).buffer(1.0 * INFLATION, quad_segs=64)
    )
    assert shapely.distance(outside, west.obstacles[0]) >= 1.2 * (1 - 1e-9)


def test_the_way_into_an_arrival_disc_by_a_wall_bends_at_its_corner():
    # The goal is 0.15 from the east wall, so at clearance 1 it is reachable only through the
    # part of its arrival disc (radius 1) that bulges past the line x = 39: the shortest path
    # runs up to where the disc's circle crosses that line, then turns into the disc.
    s = scenario([SQUARE], start=(38, 5), goal=(39.85, 20), tolerance=1.0)
    path = shortest_path(s, 1.0, arrival=1.0)
    corner = (39, 20 - math.sqrt(1 - 0.85**2))
    assert len(path.points) == 3 and path.points[1] == pytest.approx(corner, abs=5e-3)
    exact = math.dist(s.start, corner) + math.dist(corner, s.goal)
    assert exact * (1 - 1e-3) < path.length <= exact  # the polygonal disc circumscribes the circle


@pytest.mark.parametrize("name", ["env1", "env2", "env3"])
def test_the_arrival_waiver_leaves_the_paper_workspaces_references_as_they_were(name):
    """docs/model.md says env1-env3's ratios did not change: their goals are farther from every
    obstacle than c + Tol at the clearances their paths keep, so the waived disc meets no
    buffered obstacle and the reference is the same path, to the bit."""
    s = Scenario.load(SCENARIOS / f"{name}.json")
    goal_clearance = min(shapely.distance(shapely.Point(s.goal), p) for p in s.obstacles)
    for c in (0.5, 1.0, 1.7):  # the best HGSA paths keep 1.00-1.62 here (docs/results.md)
        assert goal_clearance > (c + s.tolerance) * INFLATION
        waived = shortest_path(s, c, arrival=s.tolerance)
        assert np.array_equal(waived.points, shortest_path(s, c).points)


def test_a_goal_near_an_obstacle_is_compared_at_the_paths_own_clearance():
    # The goal is 0.5 from the square; a path that keeps 1.2 and stops within Tol = 1 of it is
    # compared with the optimum that keeps 1.2 until it too is within Tol, and not below 1.
    s = scenario([SQUARE], goal=(25.5, 20), tolerance=1.0)
    path = np.array([[5, 5], [5, 12], [27.5, 12], [27.5, 20], [26.2, 20]], dtype=float)
    d_min = shapely.distance(shapely.LineString(path), s.obstacles[0])
    assert d_min == pytest.approx(1.2)
    out = against_optimum(s, path, d_min=d_min, arrived=True)
    assert out["reference_clearance"] == pytest.approx(1.2 / INFLATION, rel=1e-8)
    assert out["reference_clearance"] < 1.2 / INFLATION
    same = shortest_path(s, out["reference_clearance"], arrival=1.0)
    assert out["optimal_length_same_clearance"] == same.length
    assert same.length > out["optimal_length"]
    assert 1 <= out["length_ratio_same_clearance"] < out["length_ratio"]


def test_a_path_that_stops_within_tol_counts_its_remaining_gap():
    s = scenario([SQUARE])
    short = np.array([[5, 5], [5, 30], [34.7, 34.6]], dtype=float)
    out = against_optimum(s, short, d_min=3.0, arrived=True)
    gap = math.hypot(0.3, 0.4)
    assert out["goal_gap"] == pytest.approx(gap, rel=1e-12)
    assert out["goal_gap_same_clearance"] == pytest.approx(gap, rel=1e-12)
    length = 25 + math.hypot(29.7, 4.6)
    assert out["length_ratio"] == pytest.approx((length + gap) / around_square(0), rel=1e-12)
    # The optimum itself stopped 0.5 short of the goal: without the gap its ratio was below 1.
    optimum = shortest_path(s, 1.0).points
    back = optimum[-2] - optimum[-1]
    end = optimum[-1] + 0.5 * back / np.linalg.norm(back)
    stopped = np.vstack([optimum[:-1], end])
    d_min = shapely.distance(shapely.LineString(stopped), s.obstacles[0])
    out = against_optimum(s, stopped, d_min=d_min, arrived=True)
    assert out["length_ratio"] >= 1 and out["length_ratio_same_clearance"] >= 1
    assert out["length_ratio_same_clearance"] == pytest.approx(1, abs=1e-3)


def test_compare_leaves_out_what_does_not_apply():
    s = scenario([SQUARE])
    path = np.array([[5, 5], [35, 35]], dtype=float)
    colliding = against_optimum(s, path, d_min=0.0, arrived=False)
    assert colliding["optimal_length"] == pytest.approx(around_square(0))
    assert colliding["length_ratio"] is None and colliding["goal_gap"] is None
    assert colliding["reference_clearance"] is None
    assert colliding["optimal_length_same_clearance"] is None
    # A path that stops far from the goal without colliding: references, but no ratio.
    failed = against_optimum(s, np.array([[5, 5], [5, 30]], dtype=float), d_min=5.0, arrived=False)
    assert failed["optimal_length"] and failed["optimal_length_same_clearance"]
    assert failed["length_ratio"] is None and failed["length_ratio_same_clearance"] is None
    gap = [[[19, 0], [21, 0], [21, 20], [19, 20]], [[19, 21], [21, 21], [21, 40], [19, 40]]]
    closed = against_optimum(
        scenario(gap, start=(5, 20.5), goal=(35, 20.5)),
        np.array([[5, 20.5], [35, 20.5]]),
        d_min=0.6 * INFLATION,
        arrived=True,
    )
    assert closed["optimal_length"] == pytest.approx(30) and closed["length_ratio"] == 1.0
    assert closed["optimal_length_same_clearance"] is None
    assert closed["length_ratio_same_clearance"] is None
    walled_off = against_optimum(scenario(ENCLOSED, start=(20, 20)), path, d_min=1.0, arrived=True)
    assert set(walled_off.values()) == {None}


def test_a_solve_with_no_reference_path_still_returns_its_result():
    result = navopt.solve(
        scenario(ENCLOSED, start=(20, 20)), "ga", seed=0, stop=StopRule(max_evals=100)
    )
    out = result.to_dict()
    assert not out["reached"] and out["optimal_length"] is None and out["length_ratio"] is None


def test_start_too_close_is_refused():
    s = scenario([SQUARE], start=(14.5, 14.5))
    assert optimal_length(s) == pytest.approx(math.hypot(10.5, 0.5) + math.hypot(10, 20))
    with pytest.raises(ValueError, match="start .* from an obstacle"):
        shortest_path(s, 1.0)
    with pytest.raises(ValueError, match="goal .* bounds walls"):
        shortest_path(scenario([], goal=(39.5, 20)), 1.0)
    with pytest.raises(ValueError, match="clearance must be"):
        shortest_path(s, -1.0)
    for known in ({"within": math.nan}, {"likely": -1.0}):
        with pytest.raises(ValueError, match=r"(within|likely) must be >= 0 \(inf if unknown\)"):
            shortest_path(s, 0.5, **known)


def test_reversing_start_and_goal_gives_the_same_length():
    env2 = Scenario.load(SCENARIOS / "env2.json")
    flipped = scenario(env2.to_dict()["obstacles"], start=env2.goal, goal=env2.start)
    for c in (0.0, 1.0):
        forward, backward = shortest_path(env2, c), shortest_path(flipped, c)
        assert backward.length == pytest.approx(forward.length, rel=1e-12)


def test_obstacle_order_does_not_matter():
    obstacles = Scenario.load(SCENARIOS / "env2.json").to_dict()["obstacles"]
    a, b = scenario(obstacles, (2, 2), (38, 38)), scenario(obstacles[::-1], (2, 2), (38, 38))
    assert optimal_length(a, 1.0) == pytest.approx(optimal_length(b, 1.0), rel=1e-12)


def test_cached_result_cannot_be_altered():
    result = shortest_path(scenario([SQUARE]))
    assert shortest_path(scenario([SQUARE])) is result
    with pytest.raises(ValueError, match="read-only"):
        result.points[0, 0] = 1.0


def unpruned_length(s: Scenario, c: float) -> float:
    """Every pair of outline vertices tested for visibility, no tangent pruning: the reference."""
    xmin, ymin, xmax, ymax = s.bounds
    room = shapely.box(xmin + c, ymin + c, xmax - c, ymax - c)
    blocked = shapely.union_all(s.obstacles)
    if c > 0:
        blocked = shapely.buffer(blocked, c * INFLATION, quad_segs=QUAD_SEGS)
    free = room.difference(blocked)
    nodes = np.vstack(
        [s.start, s.goal, shapely.get_coordinates(shapely.get_rings(shapely.get_parts(blocked)))]
    )
    nodes = nodes[shapely.covers(room, shapely.points(nodes))]
    first, second = np.triu_indices(len(nodes), k=1)
    visible = shapely.covers(free, shapely.linestrings(np.stack([nodes[first], nodes[second]], 1)))
    graph = nx.Graph()
    graph.add_nodes_from(range(len(nodes)))
    for i, j in zip(first[visible], second[visible], strict=True):
        graph.add_edge(i, j, weight=math.dist(nodes[i], nodes[j]))
    return nx.shortest_path_length(graph, 0, 1, weight="weight")


def test_env2_matches_the_unpruned_graph():
    env2 = Scenario.load(SCENARIOS / "env2.json")
    assert optimal_length(env2) == pytest.approx(unpruned_length(env2, 0.0), rel=1e-12)


coordinate = st.integers(2, 76).map(lambda k: k / 2)
side = st.integers(1, 16).map(lambda k: k / 2)


@st.composite
def rectangles_scenario(draw, most=5):
    rects = []
    for _ in range(draw(st.integers(0, most))):
        x, y, w, h = draw(coordinate), draw(coordinate), draw(side), draw(side)
        rects.append([[x, y], [x + w, y], [x + w, y + h], [x, y + h]])
    start = (draw(coordinate), draw(coordinate))
    goal = (draw(coordinate), draw(coordinate))
    try:
        return scenario(rects, start, goal)
    except ScenarioError:  # start or goal inside an obstacle
        assume(False)


def solved_or_skipped(s: Scenario, c: float):
    try:
        return shortest_path(s, c)
    except ValueError:  # no path, or start or goal within c of an obstacle or wall
        assume(False)


@settings(max_examples=70, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(rectangles_scenario(), st.sampled_from([0.0, 0.3, 1.0, 1.7]))
def test_random_rectangles(s, c):
    result = solved_or_skipped(s, c)
    line = shapely.LineString(result.points)
    assert result.points[0].tolist() == list(s.start)
    assert result.points[-1].tolist() == list(s.goal)
    assert result.length >= math.dist(s.start, s.goal) - 1e-9
    assert result.length == pytest.approx(line.length, rel=1e-12)
    for poly in s.obstacles:
        assert not shapely.relate_pattern(poly, line, "T********")  # interiors never meet
        assert shapely.distance(poly, line) >= c - 1e-9
    assert result.clearance >= c - 1e-9
    xmin, ymin, xmax, ymax = s.bounds
    assert np.all(result.points >= np.array([xmin, ymin]) + c - 1e-9)
    assert np.all(result.points <= np.array([xmax, ymax]) - c + 1e-9)
    if c > 0:  # a path that keeps c is a candidate at clearance 0
        assert result.length >= optimal_length(s) - 1e-9


@st.composite
def triangles_scenario(draw):
    """Triangles have arbitrary corner angles, which rectangles never exercise: GEOS gives each
    corner its own number of chords, and the widest chord sets the clearance."""
    triangles = []
    for _ in range(draw(st.integers(1, 4))):
        corners = [(draw(coordinate), draw(coordinate)) for _ in range(3)]
        assume(shapely.Polygon(corners).area >= 2)
        triangles.append(corners)
    try:
        return scenario(
            triangles, (draw(coordinate), draw(coordinate)), (draw(coordinate), draw(coordinate))
        )
    except ScenarioError:
        assume(False)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(triangles_scenario(), st.sampled_from([0.4, 1.0]))
def test_random_triangles_keep_the_clearance(s, c):
    result = solved_or_skipped(s, c)
    assert result.clearance >= c - 1e-9
    assert shapely.distance(shapely.union_all(s.obstacles), shapely.LineString(result.points)) >= (
        c - 1e-9
    )


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(rectangles_scenario())
def test_random_rectangles_match_the_unpruned_graph(s):
    assert_matches_the_unpruned_graph(s)


def assert_matches_the_unpruned_graph(s: Scenario) -> None:
    """The optimum at clearance 0 is the unpruned graph's, or neither has a path."""
    try:
        expected = unpruned_length(s, 0.0)
    except nx.NetworkXNoPath:
        with pytest.raises(NoPathError):
            shortest_path(s)
        return
    assert optimal_length(s) == pytest.approx(expected, rel=1e-12)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(rectangles_scenario(most=2))
def test_random_rectangles_with_clearance_match_the_unpruned_graph(s):
    try:
        result = shortest_path(s, 0.8)
    except NoPathError:
        with pytest.raises(nx.NetworkXNoPath):
            unpruned_length(s, 0.8)
        return
    except ValueError:  # start or goal within the clearance
        assume(False)
    assert result.length == pytest.approx(unpruned_length(s, 0.8), rel=1e-9)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    rectangles_scenario(most=8),
    st.sampled_from([0.3, 1.0]),
    st.sampled_from([0.0, 0.5]),
    st.floats(0.5, 3.0),
    st.floats(0.5, 3.0),
)
def test_a_known_path_length_changes_no_optimum(s, c, arrival, factor, likely_factor):
    """`within` leaves out the obstacles no path of that length comes near, and the optimum is
    the whole region's: from the start, from a point on the way (a path's last point), and for
    a `within` below the optimum (a wrong one, found out and searched again in full). So does a
    `likely` length tried before it, right or wrong."""
    try:
        whole = shortest_path(s, c, arrival=arrival)
    except ValueError:
        assume(False)
    within = whole.length * factor
    known = {"within": within, "likely": whole.length * likely_factor}
    for lengths in ({"within": within}, known):
        informed = shortest_path(s, c, arrival=arrival, **lengths)
        assert informed.length == pytest.approx(whole.length, rel=1e-12)
    if len(whole.points) > 2:
        on_the_way = tuple((whole.points[1] + whole.points[2]) / 2)
        try:
            rest = shortest_path(s, c, on_the_way, arrival=arrival)
        except ValueError:  # a chord's midpoint, rounded into the outline
            with pytest.raises(ValueError):
                shortest_path(s, c, on_the_way, arrival=arrival, **known)
            return
        informed = shortest_path(s, c, on_the_way, arrival=arrival, **known)
        assert informed.length == pytest.approx(rest.length, rel=1e-12)


def test_judging_a_path_searches_each_optimum_once(monkeypatch):
    """The optimum at clearance 0 that guides the search at the path's clearance is the one
    judging found before, from the cache, not searched again."""
    from navopt.geometry import optimum

    searched = []
    real = mesh_search.shortest_path

    def counted(mesh, start, goal):
        searched.append((id(mesh), tuple(start), tuple(goal)))
        return real(mesh, start, goal)

    monkeypatch.setattr(mesh_search, "shortest_path", counted)
    s = Scenario.load(SCENARIOS / "env2.json")
    path = shortest_path(s, 1.0).points
    optimum._solve.cache_clear()
    searched.clear()
    out = against_optimum(s, path, 1.0, arrived=True)
    assert 1 <= out["length_ratio_same_clearance"] < 1.001
    assert searched and len(set(searched)) == len(searched)


def test_a_known_path_length_that_is_wrong_is_found_out():
    """A `within` far below the optimum keeps only the wall across the way, so the search
    without the bars beyond its ends finds a path round the wall alone, shorter than `within`
    allows: the whole region is then searched, and the optimum is the one round the bars."""
    wall = [[19, 10], [21, 10], [21, 30], [19, 30]]
    bars = [[[15, 30.2], [25, 30.2], [25, 32], [15, 32]], [[15, 8], [25, 8], [25, 9.8], [15, 9.8]]]
    s = scenario([wall, *bars], start=(5, 20), goal=(35, 20))
    whole = shortest_path(s, 0.3, arrival=0.5)
    assert whole.length > 2 * math.hypot(10, 12) + 10  # round a bar, not the wall alone
    informed = shortest_path(s, 0.3, arrival=0.5, within=whole.length / 2)
    assert informed.length == pytest.approx(whole.length, rel=1e-12)


def test_a_likely_length_that_is_wrong_falls_back_on_the_known_one(monkeypatch):
    """On the wall with bars beyond its ends: a `likely` length below the optimum is found out
    as a wrong `within` is, and the search goes on in the known length's ellipse, not the whole
    region; a right one is the only region searched at the clearance."""
    from navopt.geometry import optimum

    wall = [[19, 10], [21, 10], [21, 30], [19, 30]]
    bars = [[[15, 30.2], [25, 30.2], [25, 32], [15, 32]], [[15, 8], [25, 8], [25, 9.8], [15, 9.8]]]
    s = scenario([wall, *bars], start=(5, 20), goal=(35, 20))
    whole = shortest_path(s, 0.3, arrival=0.5)
    within, wrong, right = whole.length * 1.5, whole.length / 2, whole.length * 1.001
    lengths = []  # of the ellipses of the regions built at clearance 0.3 (None: no ellipse)
    real = optimum._region.__wrapped__

    def built(bounds, goal, obstacles_wkb, clearance, arrival, ellipse):
        if clearance > 0:
            lengths.append(ellipse and ellipse.length)
        return real(bounds, goal, obstacles_wkb, clearance, arrival, ellipse)

    monkeypatch.setattr(optimum, "_region", built)
    for likely, searched in ((wrong, [wrong, within]), (right, [right])):
        optimum._solve.cache_clear()
        lengths.clear()
        informed = shortest_path(s, 0.3, arrival=0.5, within=within, likely=likely)
        assert informed.length == pytest.approx(whole.length, rel=1e-12)
        assert lengths == searched


def test_a_known_path_length_leaves_out_and_cuts_the_obstacles_far_from_it(monkeypatch):
    """A short query beside a large round obstacle (401 vertices) and a far square: the square
    is left out of what is buffered, the round one cut to the ellipse, and the optimum is the
    same."""
    from navopt.geometry import optimum

    buffered = []
    real = optimum.grown
    monkeypatch.setattr(optimum, "grown", lambda o, d, *a: buffered.append(o) or real(o, d, *a))
    disc = shapely.Point(10, 14).buffer(5, quad_segs=100).exterior.coords[:-1]
    s = scenario(
        [
            [[9, 3], [11, 3], [11, 7], [9, 7]],
            [list(p) for p in disc],
            [[30, 30], [32, 30], [32, 32]],
        ],
        start=(5, 5),
        goal=(15, 5),
    )
    whole = shortest_path(s, 0.5, arrival=0.5)
    informed = shortest_path(s, 0.5, arrival=0.5, within=whole.length * 1.1)
    assert informed.length == pytest.approx(whole.length, rel=1e-12)
    kept = shapely.get_parts(buffered[-1])
    assert len(kept) == 2  # the square on the way and a piece of the disc
    assert shapely.get_num_coordinates(kept).max() < 100
    assert not shapely.intersects(kept, shapely.box(29, 29, 33, 33)).any()


TOL = 0.5  # the navigator's default: a path "reaches" the goal within this distance


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    rectangles_scenario(),
    st.sampled_from([0.2, 0.5, 1.0]),
    st.floats(0.0, 0.49),
    st.one_of(st.none(), st.tuples(coordinate, coordinate)),
)
def test_a_path_that_reaches_within_tol_is_never_shorter_than_the_optimum(s, c0, short, detour):
    """The tightest honest paths: the optimum at clearance c0 itself, possibly through a detour
    waypoint, stopping up to Tol short of the goal. Both ratios stay at or above 1."""
    assume(s.start != s.goal)  # then there is no ratio (None)
    points = solved_or_skipped(s, c0).points
    if detour is not None:  # start → detour → goal, each leg an optimum at c0
        try:
            via = scenario(s.to_dict()["obstacles"], start=s.start, goal=detour)
            back = scenario(s.to_dict()["obstacles"], start=detour, goal=s.goal)
        except ScenarioError:  # the detour lies in an obstacle
            assume(False)
        points = np.vstack([solved_or_skipped(via, c0).points, solved_or_skipped(back, c0).points])
    line = shapely.LineString(points)
    cut = shapely.line_interpolate_point(line, max(line.length - short, 0.0)).coords[0]
    keep = np.hypot(*np.diff(points, axis=0).T).cumsum() < line.length - short
    path = np.vstack([points[:1], points[1:][keep], cut])
    assume(math.dist(path[-1], s.goal) < TOL)
    obstacles = shapely.union_all(s.obstacles)
    d_min = shapely.distance(shapely.LineString(path), obstacles) if s.obstacles else math.inf
    assume(d_min > 0)
    out = against_optimum(s, path, d_min=min(d_min, 1e9), arrived=True)
    assert out["length_ratio"] is not None and out["length_ratio"] >= 1 - 1e-12
    if out["length_ratio_same_clearance"] is not None:
        assert out["length_ratio_same_clearance"] >= 1 - 1e-12


def star(rng, centre, low, high, count, arms=None):
    """A star-shaped ring round `centre`: `count` corners, one in each of `count` equal sectors
    (so no gap reaches 180° and the ring is simple), radii in [low, high], or every other one in
    `arms`: non-convex, so reflex corners are pruned and convex ones kept."""
    angles = (np.arange(count) + rng.uniform(0.3, 0.7, count)) * (2 * np.pi / count)
    radii = rng.uniform(low, high, count)
    if arms is not None:  # every other corner further out: the ring's inner corners are reflex
        radii[::2] = rng.uniform(*arms, len(radii[::2]))
    ring = np.column_stack([np.cos(angles), np.sin(angles)]) * radii[:, None] + centre
    return np.round(ring, 3).tolist()


def holed_workspace(seed):
    """A block with a star-shaped courtyard that holds a small obstacle of its own (the
    courtyard's inner corners are convex corners of the block, where paths bend), and star
    obstacles beside the block. Start and goal lie in two neighbouring arms of the courtyard
    (seed % 3 == 0), on either side of the obstacles beside the block (1), or one in each (2: no
    path)."""
    rng = np.random.default_rng(seed)
    block = {
        "shell": [[4, 4], [36, 4], [36, 36], [4, 36]],
        "holes": [star(rng, (20, 20), 4.5, 6.5, 2 * int(rng.integers(3, 6)), arms=(10, 13))],
    }
    obstacles = [block, star(rng, (20, 20), 1.5, 3.5, int(rng.integers(3, 7)))]
    obstacles += [
        star(rng, (rng.uniform(43, 55), rng.uniform(6, 34)), 2, 6, int(rng.integers(3, 8)))
        for _ in range(3)
    ]
    court = shapely.Polygon(block["holes"][0])
    blocked = shapely.union_all(
        [shapely.Polygon(block["shell"], block["holes"])]
        + [shapely.Polygon(o) for o in obstacles[1:]]
    )

    tips = np.array(block["holes"][0][::2])  # the courtyard's arms
    arm = int(rng.integers(len(tips)))

    def draw(inside, side):
        while True:
            if inside:  # well into an arm, the start's or the next one
                tip = tips[(arm + side) % len(tips)]
                xy = tuple(20 + rng.uniform(0.65, 0.9) * (tip - 20))
            else:
                xy = (38.5 if side == 0 else 58.5, rng.uniform(2, 38))
            point = shapely.Point(xy)
            if (not inside or court.contains(point)) and blocked.distance(point) > 1.0:
                return xy

    start = draw(seed % 3 != 1, 0)
    goal = draw(seed % 3 == 0, 1)
    return scenario(obstacles, start, goal, bounds=(0, 0, 60, 40))


@pytest.mark.parametrize("seed", range(15))
def test_holed_workspaces_match_the_dense_graph(seed):
    """The lazy A* over convex corners equals the dense graph over every outline vertex (the
    optimum before it scaled: tests/brute_force.py) in length, at clearance 0 and above."""
    s = holed_workspace(seed)
    for c in (0.0, 0.4, 0.9):
        expected = dense_shortest_path(s, c)
        try:
            result = shortest_path(s, c)
        except NoPathError:
            assert expected is None
            continue
        except ValueError:  # start or goal within c of an obstacle: the dense graph has no check
            continue
        assert expected is not None
        assert result.length == pytest.approx(expected[1], rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    st.floats(36.0, 39.95),
    st.floats(2.0, 38.0),
    st.floats(0.3, 1.5),
    st.floats(0.2, 1.5),
)
def test_an_optimum_that_stops_on_arrival_is_compared_at_ratio_one(gx, gy, tol, c):
    """The optimum at clearance c into a goal by the east wall, cut where it comes within Tol:
    that path is feasible for compare's reference at its own clearance, so its ratio is 1 up to
    the buffer's overshoot, and never below. This checks compare's clearance, gap and ratio
    against shortest_path; the path comes from shortest_path itself, so an error in the graph
    that both share (a missing bend) is left to the exact test above."""
    s = scenario([SQUARE], start=(5, 5), goal=(gx, gy), tolerance=tol)
    try:
        optimum = shortest_path(s, c, arrival=tol).points
    except ValueError:  # the disc does not reach past the walls' margin: no such path
        assume(False)
    far = np.hypot(*(optimum - s.goal).T) >= 0.99 * tol
    k = int(np.argmin(far))  # the first point within 0.99·Tol: cut the segment before it
    a, b = optimum[k - 1], optimum[k]
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if math.dist(a + mid * (b - a), s.goal) >= 0.99 * tol else (lo, mid)
    cut = np.vstack([optimum[:k], a + hi * (b - a)])
    line = shapely.LineString(cut)
    d_min = min(line.distance(s.obstacles[0]), line.distance(shapely.box(0, 0, 40, 40).exterior))
    ratio = against_optimum(s, cut, d_min, arrived=True)["length_ratio_same_clearance"]
    assert ratio is not None and 1 - 1e-12 <= ratio < 1.01  # 1e-12: rounding of the sums


# Lengths the search gave before its outline verdicts (`_visibility`) and its point grid
# (`_point_cells`) replaced most shapely.covers calls (benchmarks/reference_speed.py --save).
BEFORE = {
    "env1": (53.41873349119982, 53.50172318372849, 53.921407911245225),
    "env2": (51.63408885778715, 51.68870747170509, 51.92555490314941),
    "env3": (53.167317934921556, 53.308165276226624, 53.903281984416985),
    "maze": (99.84111277508889, 100.60613683743051, 103.63340337221615),
}
DEPOT = Path(__file__).resolve().parent.parent / "benchmarks" / "data" / "depot.yaml"


@pytest.mark.parametrize("name", sorted(BEFORE))
def test_the_faster_search_gives_the_lengths_it_gave_before(name):
    s = Scenario.load(SCENARIOS / f"{name}.json")
    for c, before in zip((0.0, 0.1, 0.49), BEFORE[name], strict=True):
        assert shortest_path(s, c, arrival=s.tolerance).length == pytest.approx(before, abs=1e-9)


def test_the_faster_search_gives_an_imported_maps_lengths_as_before():
    """navigation2's depot (4,288 edges, walls one pixel thick: many touching, collinear edges),
    benchmarks/real_maps.py's first pair of seed 0."""
    from navopt.importers import import_map

    spec = import_map(
        DEPOT, (19.236242957107923, 4.14122605627541), (1.2374004228730797, 0.2536992053629216)
    )
    # The arrival radius these lengths were found with: the tolerance fitted before stop 27's
    # raster saw the depot's one-pixel walls (bottleneck 0.73 then, 0.26 now; exactly 0.27).
    s = Scenario.from_dict({**spec, "tolerance": 0.365})
    for c, before in ((0.0, 18.486375811973986), (0.1, 18.51145002819744)):
        assert shortest_path(s, c, arrival=s.tolerance).length == pytest.approx(before, abs=1e-9)


def _depot() -> Scenario:
    from navopt.importers import import_map

    return Scenario.from_dict(
        import_map(
            DEPOT, (19.236242957107923, 4.14122605627541), (1.2374004228730797, 0.2536992053629216)
        )
    )


def _region_of(s: Scenario, c: float):
    from navopt.geometry import optimum

    return optimum._region(
        tuple(map(float, s.bounds)),
        tuple(map(float, s.goal)) if c > 0 else None,
        tuple(shapely.to_wkb(s.obstacles)),
        c,
        s.tolerance if c > 0 else 0.0,
        None,
    )


def assert_tiles_the_region(mesh: mesh_search.Mesh, region) -> None:
    """The triangles cover the region exactly once, each meets its neighbours edge to edge (the
    same two vertices, the other way round), and the edges with no neighbour are the outline."""
    corners = mesh.xy[mesh.triangles]
    u, w = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    turn = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    assert np.all(turn > 0)  # counterclockwise, none flat
    assert turn.sum() / 2 == pytest.approx(region.area, rel=1e-9)
    t, j = np.nonzero(mesh.across >= 0)
    q, k = mesh.across[t, j], mesh.entry[t, j]
    assert np.array_equal(mesh.across[q, k], t) and np.array_equal(mesh.entry[q, k], j)
    assert np.array_equal(mesh.triangles[q, k], mesh.triangles[t, (j + 1) % 3])
    assert np.array_equal(mesh.triangles[q, (k + 1) % 3], mesh.triangles[t, j])
    t, j = np.nonzero(mesh.across < 0)
    ends = mesh.xy[mesh.triangles[t, j]], mesh.xy[mesh.triangles[t, (j + 1) % 3]]
    assert np.hypot(*(ends[1] - ends[0]).T).sum() == pytest.approx(region.boundary.length, 1e-9)
    middles = (ends[0] + ends[1]) / 2
    assert np.all(shapely.dwithin(region.boundary, shapely.points(middles), 1e-9))


@pytest.mark.parametrize("c", [0.0, 0.1, 0.3])
def test_the_triangulation_tiles_the_free_region(c):
    """On env2 (one piece) and navigation2's depot (cut into pieces: 4,288 edges, walls one pixel
    thick, so collinear vertices and touching cells everywhere)."""
    for s in (Scenario.load(SCENARIOS / "env2.json"), _depot()):
        region = _region_of(s, c)
        assert_tiles_the_region(mesh_search.triangulate(region.free), region.free)
        # The pieces, cut or not, are the region: noding the depot's walls with the cut lines
        # snaps some vertices, and then the region goes uncut.
        pieces = mesh_search._pieces(region.free)
        assert shapely.area(pieces).sum() == pytest.approx(region.free.area, rel=1e-9)


def test_the_pieces_give_the_optima_of_one_piece(monkeypatch):
    """A region cut into pieces of about 30 vertices (however few its holes), or not cut at all,
    gives the same optima as the default cut, on the paper's maps and the depot."""
    from navopt.geometry import optimum

    cases = [(Scenario.load(SCENARIOS / f"{n}.json"), c) for n in sorted(BEFORE) for c in (0, 0.1)]
    cases += [(_depot(), 0.0), (_depot(), 0.1)]
    expected = [shortest_path(s, c, arrival=s.tolerance).length for s, c in cases]
    monkeypatch.setattr(mesh_search, "_FEW_HOLES", 0)  # cut the paper's maps too
    for piece in (30, 10**9):
        optimum._solve.cache_clear()
        optimum._region.cache_clear()
        monkeypatch.setattr(mesh_search, "_PIECE_VERTICES", piece)
        if piece == 30:  # the paper's regions are cut, not left whole for their area
            free = _region_of(cases[2][0], 0.0).free
            assert len(mesh_search._pieces(free)) > len(shapely.get_parts(free))
        lengths = [shortest_path(s, c, arrival=s.tolerance).length for s, c in cases]
        assert lengths == pytest.approx(expected, abs=1e-9)
    region = _region_of(*cases[-1])
    assert_tiles_the_region(mesh_search.triangulate(region.free), region.free)


@pytest.mark.parametrize("across", [2, 3, 4])
def test_no_cut_runs_along_a_regions_centre_lines(across):
    """A pixel map of an even width has its centre line as a grid line, so a cut there runs
    along its walls, an ulp beside them after rounding, and noding leaves vertices that far
    apart, whose slivers the search does not pass (a Willow Garage optimum 0.7 % too long).
    Cut into 2-4 pieces a side, no cut comes near either centre line."""
    holes = [
        shapely.Point(x, y).buffer(0.3, quad_segs=40)
        for x in range(2, 20, 3)
        for y in (3, 8, 13, 18)
    ]
    region = shapely.box(0, 0, 20, 20).difference(shapely.union_all(holes))
    vertices = shapely.get_num_coordinates(region)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(mesh_search, "_PIECE_VERTICES", vertices // across**2 + 1)
        pieces = mesh_search._pieces(region)
    assert len(pieces) >= across**2
    added = shapely.get_coordinates(pieces)
    added = added[~shapely.intersects_xy(region.boundary.buffer(1e-9), added[:, 0], added[:, 1])]
    assert len(added) and np.abs(added - 10).min() > 0.1


def test_vertices_within_the_tolerance_become_one_and_the_search_passes_between_them():
    """Triangles of Willow Garage's region as stop 28's centre-line cut left them (tests/data/
    meshes/willow_sliver.json): two vertices 4e-15 apart, with a sliver and an outline edge of
    that length between them, across the straight way from start to goal. The mesh moves them
    onto one point and the search goes straight; without that it found no path at all."""
    import json

    data = json.loads((DATA / "meshes" / "willow_sliver.json").read_text())
    corners = np.array(data["corners"])
    mesh = mesh_search._mesh(corners)
    assert len(mesh.xy) < len(np.unique(corners.reshape(-1, 2), axis=0))
    path = mesh_search.shortest_path(mesh, data["start"], data["goal"])
    assert path is not None and len(path) == 2


def test_pieces_that_do_not_meet_edge_to_edge_are_triangulated_whole(monkeypatch):
    """If the pieces' triangles leave a crack (here: a piece left out), the whole region is
    triangulated at once instead, so the search never meets a wall that is not there."""
    region = _region_of(_depot(), 0.0).free
    monkeypatch.setattr(mesh_search, "_PIECE_VERTICES", 200)
    pieces = mesh_search._pieces(region)
    assert len(pieces) > 4
    monkeypatch.setattr(mesh_search, "_pieces", lambda r: pieces[1:])
    assert not mesh_search._outline_matches(
        mesh_search._mesh(np.concatenate([mesh_search._triangles(p) for p in pieces[1:]])), region
    )
    assert_tiles_the_region(mesh_search.triangulate(region), region)


def test_a_vertex_inside_a_neighbours_edge_is_split_in():
    """Earcut may drop a vertex on one side of an edge only (its hole bridges line it up with
    its neighbours): the triangle above spans (0, 0)–(4, 0), the two below meet at (2, 0). The
    split makes every inner edge shared, and the search goes straight across."""
    above = [[0, 0], [4, 0], [2, 2]]
    below = [[0, 0], [1, -1], [2, 0]], [[2, 0], [3, -1], [4, 0]], [[1, -1], [3, -1], [2, 0]]
    corners = np.array([above, *below], dtype=float)
    region = shapely.union_all(shapely.polygons(corners))
    cracked = mesh_search._mesh(corners)
    assert not mesh_search._outline_matches(cracked, region)
    # The crack is a wall: the path goes round by the corner the triangles share.
    assert np.array_equal(mesh_search.shortest_path(cracked, (2, 1), (2, -0.5))[1], [4, 0])
    mended = mesh_search._mesh(mesh_search._split_at_junctions(cracked, region))
    assert_tiles_the_region(mended, region)
    path = mesh_search.shortest_path(mended, (2, 1), (2, -0.5))
    assert np.array_equal(path, [[2, 1], [2, -0.5]])
    assert mesh_search._split_at_junctions(mended, region) is None


def test_an_empty_region_and_separate_parts():
    """A clearance can close every passage: the mesh of nothing has no triangles, and no point
    lies in it. Two parts that do not touch have no path between them, and one within a part."""
    empty = mesh_search.triangulate(shapely.Polygon())
    assert len(empty.triangles) == 0
    with pytest.raises(ValueError, match="must lie in the meshed region"):
        mesh_search.shortest_path(empty, (0, 0), (1, 1))
    parts = mesh_search.triangulate(shapely.box(0, 0, 1, 1).union(shapely.box(2, 2, 3, 3)))
    assert mesh_search.shortest_path(parts, (0.5, 0.5), (2.5, 2.5)) is None
    assert np.array_equal(mesh_search.shortest_path(parts, (0.2, 0.5), (0.7, 0.9)),
                          [[0.2, 0.5], [0.7, 0.9]])  # fmt: skip


def test_a_search_that_outgrows_its_first_arrays_gives_the_same_path(monkeypatch):
    """The search's node and heap arrays start with room for _FIRST_ROOM entries and double:
    from room for one entry they grow many times, to the same path."""
    s = Scenario.load(SCENARIOS / "maze.json")
    mesh = mesh_search.triangulate(_region_of(s, 0.1).free)
    roomy = mesh_search.shortest_path(mesh, s.start, s.goal)
    monkeypatch.setattr(mesh_search, "_FIRST_ROOM", 1)
    assert np.array_equal(mesh_search.shortest_path(mesh, s.start, s.goal), roomy)


@st.composite
def pixel_maps(draw):
    """Obstacles of unit cells on a small integer grid, so that corners line up along rows,
    columns and diagonals, and a start and goal at cell centres (on integers GEOS is exact)."""
    side = draw(st.integers(4, 9))
    cells = draw(st.lists(st.tuples(st.integers(0, side - 1), st.integers(0, side - 1)),
                          min_size=1, max_size=side * side // 2))  # fmt: skip
    blocked = shapely.union_all([shapely.box(x, y, x + 1, y + 1) for x, y in set(cells)])
    free = [(x + 0.5, y + 0.5) for x in range(side) for y in range(side) if (x, y) not in cells]
    assume(len(free) >= 2)
    start, goal = draw(st.sampled_from(free)), draw(st.sampled_from(free))
    assume(start != goal)
    obstacles = [[list(p) for p in shapely.get_coordinates(part.exterior)[:-1]]
                 for part in shapely.get_parts(blocked)]  # fmt: skip
    holes = [len(part.interiors) for part in shapely.get_parts(blocked)]
    assume(not any(holes))  # the scenario format takes simple polygons
    return scenario(obstacles, start, goal, bounds=(0, 0, side, side), tolerance=0.1)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(pixel_maps())
def test_pixel_maps_match_the_unpruned_graph(s):
    """On pixel maps paths run along walls, through other corners and through points where two
    cells touch: the triangulation tiles the free region and the optimum is the unpruned
    graph's."""
    region = _region_of(s, 0.0)
    assert_tiles_the_region(region.searched, region.free)
    assert_matches_the_unpruned_graph(s)


def test_a_path_that_is_its_start_alone_has_no_reference_at_its_clearance(monkeypatch):
    """A planner that found nothing returns its start: its "d_min" is the start's clearance,
    not a path's, so only the clearance-0 optimum is given (and only that one is searched)."""
    s = Scenario.load(SCENARIOS / "env2.json")
    asked = []
    real = shortest_path

    def counted(scenario, clearance=0.0, start=None, **kwargs):
        asked.append(clearance)
        return real(scenario, clearance, start, **kwargs)

    monkeypatch.setattr("navopt.geometry.optimum.shortest_path", counted)
    out = against_optimum(s, np.array([s.start]), 1.5, arrived=False)
    assert asked == [0.0] and out["optimal_length"] == pytest.approx(51.63408885778715)
    assert out["optimal_length_same_clearance"] is None and out["reference_clearance"] is None
    moved = against_optimum(s, np.array([s.start, (3.0, 2.5)]), 1.5, arrived=False)
    assert moved["reference_clearance"] is not None  # a real path that failed keeps its own


def _full_length(region, start, goal) -> float | None:
    """The optimum of a region's full outline, searched on its own triangulation (no arcs left
    out): what navopt.geometry.arcs must give."""
    path = mesh_search.shortest_path(mesh_search.triangulate(region.free), start, goal)
    return None if path is None else float(np.hypot(*np.diff(path, axis=0).T).sum())


def _free_points(region, rng, count):
    x0, y0, x1, y1 = region.free.bounds
    points = rng.uniform((x0, y0), (x1, y1), size=(20 * count, 2))
    inside = shapely.contains_xy(region.free, points[:, 0], points[:, 1])
    return [tuple(p) for p in points[inside][:count]]


@pytest.mark.parametrize("c", [0.05, 0.1, 0.3])
def test_the_coarse_outline_holds_the_region_and_gives_its_optima(c):
    """With most of each buffered corner's vertices left out, the outline is valid, holds the
    free region and has far fewer vertices; its search, with the arcs put back where the path
    needs them, gives the full outline's optima from random starts to random goals."""
    from navopt.geometry import arcs

    rng = np.random.default_rng(7)
    for s in [Scenario.load(SCENARIOS / f"{n}.json") for n in ("env1", "env2", "maze")] + [
        _depot()
    ]:
        region = _region_of(s, c)
        searched = region.searched
        assert isinstance(searched, arcs.CoarseArcs)
        coarse = searched._outline(np.zeros(searched._chunks, dtype=bool))
        assert shapely.is_valid(coarse) and coarse.covers(region.free)
        assert shapely.get_num_coordinates(coarse) < 0.5 * shapely.get_num_coordinates(region.free)
        points = _free_points(region, rng, 8)
        for start, goal in zip(points[::2], points[1::2], strict=True):
            path = searched.shortest_path(start, goal)
            expected = _full_length(region, start, goal)
            if expected is None:
                assert path is None
            else:
                length = np.hypot(*np.diff(path, axis=0).T).sum()
                assert length == pytest.approx(expected, abs=1e-9)


def test_arcs_come_back_where_the_coarse_path_cuts_them():
    """Round the maze's corners the coarse outline's own optimum is shorter than the true one (it
    cuts the chords), so the search must put arcs back, and then gives the true length; with a
    guide (the optimum without clearance) it needs fewer rounds."""
    s = Scenario.load(SCENARIOS / "maze.json")
    region = _region_of(s, 0.3)
    searched = region.searched
    nothing_back = np.zeros(searched._chunks, dtype=bool)
    cut = mesh_search.shortest_path(searched._mesh(nothing_back), s.start, s.goal)
    expected = _full_length(region, s.start, s.goal)
    assert np.hypot(*np.diff(cut, axis=0).T).sum() < expected - 1e-6
    for guide in (None, shortest_path(s, 0.0).points):
        path = searched.shortest_path(s.start, s.goal, guide)
        assert np.hypot(*np.diff(path, axis=0).T).sum() == pytest.approx(expected, abs=1e-9)


def test_the_coarse_search_falls_back_to_the_full_outline(monkeypatch):
    """If the coarse outline is not valid, or the rounds run out, the full outline is searched:
    the same optimum either way."""
    s = Scenario.load(SCENARIOS / "maze.json")
    expected = _full_length(_region_of(s, 0.3), s.start, s.goal)
    from navopt.geometry import arcs, optimum

    for patch in ((arcs, "_ROUNDS", 0), (arcs.CoarseArcs, "_valid", lambda self: False)):
        optimum._region.cache_clear()
        with monkeypatch.context() as m:
            m.setattr(*patch)
            searched = _region_of(s, 0.3).searched
            path = searched.shortest_path(s.start, s.goal)
            assert np.hypot(*np.diff(path, axis=0).T).sum() == pytest.approx(expected, abs=1e-9)
            assert searched._full is not None  # it was the full outline's mesh
    optimum._region.cache_clear()


def test_a_query_does_not_depend_on_the_queries_before(monkeypatch):
    """Each query starts from the coarse outline, whatever arcs earlier ones put back: the same
    query asks for the same outlines (the arcs put back, round by round) and gives the same
    path, to the bit, before and after others (a pool's workers see other queries than one
    process does)."""
    from navopt.geometry import arcs, optimum

    asked = []
    real = arcs.CoarseArcs._mesh
    monkeypatch.setattr(
        arcs.CoarseArcs, "_mesh", lambda self, back: asked.append(back.copy()) or real(self, back)
    )
    s = Scenario.load(SCENARIOS / "maze.json")
    region = _region_of(s, 0.1)
    first = region.searched.shortest_path(s.start, s.goal)
    rounds, asked[:] = list(asked), []
    points = _free_points(region, np.random.default_rng(3), 10)
    for start, goal in zip(points[::2], points[1::2], strict=True):
        region.searched.shortest_path(start, goal)
    assert any(back.any() for back in asked)  # the others put arcs back
    asked.clear()
    assert np.array_equal(region.searched.shortest_path(s.start, s.goal), first)
    assert len(asked) == len(rounds) and all(map(np.array_equal, asked, rounds))
    optimum._region.cache_clear()


def test_queries_on_one_map_share_its_triangulation(monkeypatch):
    """Without clearance nothing of a region is the goal's, so queries with other starts and
    goals on one map (a tuning's training queries) triangulate it once, and each still gets its
    own optimum."""
    from navopt.geometry import optimum

    meshed = []
    real = mesh_search.triangulate
    monkeypatch.setattr(mesh_search, "triangulate", lambda r: meshed.append(1) or real(r))
    optimum._solve.cache_clear()
    optimum._region.cache_clear()
    goals = [(35, 35), (35, 5), (5, 35)]
    lengths = [optimal_length(scenario([WALL], goal=g)) for g in goals]
    assert len(meshed) == 1
    assert lengths[1] == pytest.approx(over_wall(0))
    assert lengths[2] == pytest.approx(30)
    assert lengths[0] == pytest.approx(math.hypot(14, 25) + math.hypot(16, 5))


def test_a_goal_in_sight_needs_no_mesh(monkeypatch):
    """A path's last point near the goal (the gap `against_optimum` measures) sees it: the
    straight segment is the answer, and nothing is triangulated for it."""
    s = Scenario.load(SCENARIOS / "env2.json")
    region = _region_of(s, 0.1)
    near = (s.goal[0] - 0.2, s.goal[1] - 0.1)
    monkeypatch.setattr(mesh_search, "triangulate", lambda region: pytest.fail("triangulated"))
    assert np.array_equal(region.searched.shortest_path(near, s.goal), [near, s.goal])


def test_obstacles_grown_group_by_group_are_the_buffer_of_them_all():
    """Buffering each group of obstacles that lie within twice the distance of each other on its
    own gives GEOS's buffer of their union: on the depot, whose walls merge from 0.05 m."""
    from navopt.geometry import optimum

    s = _depot()
    union = optimum._union(tuple(shapely.to_wkb(s.obstacles)))
    # Both ways of buffering a group: as one (below the vertex spacing) and part by part.
    assert 0.06 < optimum._spacing(union) < 0.3
    for d in (0.02, 0.06, 0.3):
        grown = optimum.grown(union, d)
        whole = shapely.buffer(union, d, quad_segs=QUAD_SEGS)
        assert shapely.is_valid(grown)
        assert shapely.symmetric_difference(grown, whole).area < 1e-9 * whole.area


def test_a_wall_with_pockets_grows_as_geos_buffers_it():
    """A polygon with holes (a pixel map's wall round pockets) grown by its shell and shrunk by
    its holes is GEOS's buffer of it: the same region and vertices, for a distance below half a
    pixel (where GEOS is slowest), above it, and one that closes the smallest pocket."""
    from navopt.geometry import optimum

    wall = shapely.box(0, 0, 6, 4)
    pockets = [
        shapely.box(x, 1, x + w, 1 + h) for x, w, h in ((0.5, 0.1, 0.1), (1, 2, 2), (4, 1.5, 0.5))
    ]
    wall = wall.difference(shapely.union_all(pockets))
    for d in (0.02, 0.07, 0.3):
        grown = optimum._dilated(wall, d)
        whole = shapely.buffer(wall, d, quad_segs=QUAD_SEGS)
        assert shapely.is_valid(grown)
        assert shapely.get_num_interior_rings(grown) == shapely.get_num_interior_rings(whole)
        assert shapely.get_num_coordinates(grown) == shapely.get_num_coordinates(whole)
        assert shapely.symmetric_difference(grown, whole).area < 1e-12


def test_parts_near_each_other_are_paired_whether_large_or_small():
    """The grouping's pairs (optimum._near: large parts queried, small ones in the tree) are
    exactly those GEOS finds within the distance, between large and small parts alike."""
    from navopt.geometry import optimum

    rng = np.random.default_rng(3)
    small = [shapely.box(x, y, x + 0.5, y + 0.5) for x, y in rng.uniform(0, 20, (60, 2))]
    large = [shapely.Point(x, y).buffer(1.5, quad_segs=100) for x, y in rng.uniform(0, 20, (4, 2))]
    parts = np.array(small + large, dtype=object)
    assert (shapely.get_num_coordinates(parts) > optimum._LARGE_PART).sum() == 4
    for distance in (0.1, 1.0, 3.0):
        first, second = optimum._near(parts, distance)
        found = set(zip(first.tolist(), second.tolist(), strict=True))
        i, j = np.meshgrid(range(len(parts)), range(len(parts)), indexing="ij")
        near = shapely.dwithin(parts[i.ravel()], parts[j.ravel()], distance)
        pairs = zip(i.ravel()[near].tolist(), j.ravel()[near].tolist(), strict=True)
        assert found == set(pairs)


def test_separate_obstacles_are_their_own_union():
    """Valid obstacles that do not touch are united without GEOS's overlay, to the same region;
    two that touch are united by it into one."""
    from navopt.geometry import optimum

    apart = [shapely.box(0, 0, 1, 1), shapely.box(2, 0, 3, 1), shapely.box(0, 2, 1, 3)]
    united = optimum._union(tuple(shapely.to_wkb(apart)))
    assert len(shapely.get_parts(united)) == 3 and united.equals(shapely.union_all(apart))
    touching = [*apart, shapely.box(1, 0, 2, 1)]
    assert len(shapely.get_parts(optimum._union(tuple(shapely.to_wkb(touching))))) == 2


@st.composite
def rooms_and_blocks(draw):
    """A room and boxes on a coarse grid: some cross the room's outline, some are frames with
    a hole, some touch each other or a frame, some lie inside a frame's hole."""
    room = shapely.box(0, 0, 12, 12)
    boxes = draw(st.lists(st.tuples(st.integers(-2, 12), st.integers(-2, 12),
                                    st.integers(1, 5), st.integers(1, 5), st.booleans()),
                          min_size=1, max_size=8))  # fmt: skip
    shapes = []
    for x, y, w, h, frame in boxes:
        box = shapely.box(x, y, x + w, y + h)
        if frame and w > 2 and h > 2:
            box = box.difference(shapely.box(x + 1, y + 1, x + w - 1, y + h - 1))
        shapes.append(box)
    return room, shapely.union_all(shapes)


@settings(max_examples=80, deadline=None)
@given(rooms_and_blocks())
def test_the_free_region_is_the_rooms_overlay_with_what_blocks_it(case):
    """free_region builds from rings what GEOS's overlay of the room with the blocked parts
    gives, wherever the parts lie: the same region, valid."""
    from navopt.geometry.optimum import free_region

    room, blocked = case
    free = free_region(room, blocked)
    assert shapely.is_valid(free)
    assert shapely.symmetric_difference(free, room.difference(blocked)).area < 1e-9


def test_a_part_narrower_than_the_tolerance_is_left_out_of_the_mesh(monkeypatch):
    """Float noise between a wall and the bounds (60.8 against 60.800000000000004) makes a part
    with no width: it is left out, and earcut's triangles of the rest are kept, not redone by
    GEOS for a crack that is not there."""
    sliver = shapely.Polygon([(0, 60.8), (56.6, 60.8), (56.6, 60.800000000000004),
                              (0, 60.800000000000004)])  # fmt: skip
    rest = shapely.box(0, 0, 56.6, 60).difference(shapely.box(10, 10, 20, 20))
    called = []
    real = mesh_search._triangles
    monkeypatch.setattr(
        mesh_search, "_triangles", lambda p, earcut=True: called.append(earcut) or real(p, earcut)
    )
    mesh = mesh_search.triangulate(shapely.multipolygons([rest, sliver]))
    assert all(called)  # earcut only
    assert_tiles_the_region(mesh, rest)


def test_a_clearance_that_closes_every_passage_leaves_nothing_to_coarsen():
    """The free region of a clearance wider than every passage is empty: it has no arcs, and no
    point lies in it."""
    from navopt.geometry import arcs

    nothing = arcs.CoarseArcs(shapely.Polygon(), 0.1, 0.01)
    assert nothing._chunks == 0
    with pytest.raises(ValueError, match="must lie in the meshed region"):
        nothing.shortest_path((0, 0), (1, 1))


@pytest.mark.parametrize("c", [1.1796383242363007, 0.5, 2.0])
def test_a_start_on_a_triangle_edge_searches_both_triangles(c):
    """The start (5, 5) lies on the diagonal through the room's corner (c, c) and the arc vertex
    at 45° round SQUARE's corner (15, 15): on an edge of the triangulation, or an ulp beside it.
    The search must go on through the triangle beyond. It did not where a float cross product
    rounded to 0 while the exact test put the start in one triangle only (found by
    test_an_optimum_that_stops_on_arrival_is_compared_at_ratio_one): at c = 1.17963... the
    optimum went round the other side of the square, 47.778 against 47.303."""
    s = scenario([SQUARE], start=(5, 5), goal=(36.0, 37.0), tolerance=1.0)
    assert shortest_path(s, c).length == pytest.approx(unpruned_length(s, c), abs=1e-9)


def spiky_star(spikes: int) -> list:
    """A star of `spikes` spikes between radii 8 and 10 around (20, 20): GEOS's buffer of it grows
    with the square of its vertices (benchmarks/hostile_inputs.py's 99,000-vertex one)."""
    angles = np.linspace(0, 2 * np.pi, 2 * spikes, endpoint=False)
    radii = np.where(np.arange(2 * spikes) % 2, 8.0, 10.0)
    return np.column_stack([20 + radii * np.cos(angles), 20 + radii * np.sin(angles)]).tolist()


def test_a_reference_over_the_buffer_limit_is_skipped_and_says_why(monkeypatch):
    star = scenario([spiky_star(400)], start=(2, 2), goal=(38, 38))
    disc = Scenario.from_dict({**star.to_dict(), "robot_radius": 0.5})
    path = np.array([[2, 2], [2, 38], [38, 38]])
    monkeypatch.setenv("NAVOPT_MAX_BUFFER_PAIRS", "1000")
    over = against_optimum(star, path, 2.0, arrived=True)
    assert over["length_ratio"] > 1  # clearance 0 needs no buffer
    assert over["optimal_length_same_clearance"] is None
    assert over["length_ratio_same_clearance"] is None
    assert "the reference at clearance 1.99" in over["reference_skipped"]
    why = over["reference_skipped"]
    assert "over the limit of 1,000 (raise with NAVOPT_MAX_BUFFER_PAIRS=N)" in why
    skipped = against_optimum(disc, path, 1.0, arrived=True)
    assert skipped["optimal_length"] is None and skipped["length_ratio"] is None
    assert "the disc's reference (robot_radius 0.5)" in skipped["reference_skipped"]
    monkeypatch.delenv("NAVOPT_MAX_BUFFER_PAIRS")  # failures are not cached: now computed
    within = against_optimum(star, path, 2.0, arrived=True)
    assert within["reference_skipped"] is None and within["length_ratio_same_clearance"] > 1
    assert within["length_ratio"] == over["length_ratio"]
    assert against_optimum(disc, path, 1.0, arrived=True)["length_ratio"] > 1


def test_the_buffer_estimate_grows_as_the_square_of_the_spikes():
    def pairs(spikes):
        return buffer_pairs(shapely.Polygon(spiky_star(spikes)), 0.05)

    assert 12 < pairs(8000) / pairs(2000) < 20  # four times the spikes, four times closer
