"""The guided model (navopt.models.guided): a guide with no local minimum, the solves it makes
possible,
the fitness of unfinished paths, and the paper model's results unchanged to the bit."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import shapely
from conftest import SCENARIO_DIR, build, params
from paper_golden import GOLDEN, records

from navopt import FieldParams, Scenario
from navopt.algorithms.termination import StopRule
from navopt.evaluation.navigator import navigate, navigate_batch
from navopt.evaluation.problem import evaluate
from navopt.geometry.optimum import shortest_path
from navopt.geometry.spatial import build_grid
from navopt.geometry.workspace import Edges
from navopt.models.guided import (
    BLOCKED,
    CONE,
    DEAD_BAND,
    GUIDE_CELLS,
    MARGIN_LEVELS,
    MARGIN_PER_D2,
    guide_direction,
    guide_of,
    guided_repulsion_at,
    margin_level,
    sample,
    within_cone,
)
from navopt.models.paper import repulsion_at
from navopt.solver import solve

GUIDED = ("trap_u_guided", "trap_wall_guided", "maze")


def _guided(name: str) -> Scenario:
    scenario = Scenario.load(SCENARIO_DIR / f"{name}.json")
    assert scenario.model == "guided" and not scenario.escape
    return scenario


def test_model_key_defaults_to_the_paper_and_is_written_only_when_guided():
    paper = Scenario.load(SCENARIO_DIR / "trap_u.json")
    assert paper.model == "paper" and "model" not in paper.to_dict()
    guided = _guided("trap_u_guided")
    assert guided.to_dict()["model"] == "guided"
    assert Scenario.from_dict(guided.to_dict()).model == "guided"
    with pytest.raises(ValueError, match=r"^bad\.json: model: "):
        Scenario.from_dict({**paper.to_dict(), "model": "vortex"}, source="bad.json")


@pytest.mark.parametrize("level", [0, MARGIN_LEVELS - 1])
@pytest.mark.parametrize("name", GUIDED)
def test_the_guide_alone_reaches_the_goal_from_every_free_point(name, level):
    """Following g alone (for the least and the largest margin), in steps of 0.25, from every
    free grid point 0.5 clear of the walls and obstacles: each path reaches the goal without
    entering an obstacle, and T falls."""
    scenario = _guided(name)
    guide = guide_of(scenario)
    times, (x0, y0), (hx, hy) = guide.times, guide.origin, guide.spacing
    time = times[level]
    blocked = shapely.union_all(scenario.obstacles)
    xmin, ymin, xmax, ymax = scenario.bounds
    xs, ys = np.meshgrid(np.arange(xmin + 1, xmax, 3.0), np.arange(ymin + 1, ymax, 3.0))
    starts = np.column_stack([xs.ravel(), ys.ravel()])
    starts = starts[shapely.distance(blocked, shapely.points(starts)) >= 0.5]
    assert len(starts) > 100
    goal = np.asarray(scenario.goal)
    for start in starts:
        x, y = start
        path = [start]
        t_prev = sample(time, x, y, x0, y0, hx, hy)
        for _ in range(1000):
            if math.hypot(x - goal[0], y - goal[1]) < scenario.tolerance:
                break
            ux, uy = guide_direction(x, y, time, x0, y0, hx, hy)
            x, y = x + 0.25 * ux, y + 0.25 * uy
            t = sample(time, x, y, x0, y0, hx, hy)
            assert t < t_prev, f"T rose from {start} at ({x:.3f}, {y:.3f})"
            t_prev = t
            path.append((x, y))
        assert math.hypot(x - goal[0], y - goal[1]) < scenario.tolerance, (
            f"not reached from {start}"
        )
        assert not shapely.LineString(path).intersects(blocked), f"collision from {start}"


@pytest.mark.parametrize("algo", ["ga", "sa", "hgsa"])
@pytest.mark.parametrize("name", GUIDED)
def test_guided_solves_reach_the_goal_collision_free_on_ten_seeds(name, algo):
    scenario = _guided(name)
    for seed in range(10):
        result = solve(scenario, algo, seed=seed, stop=StopRule(max_evals=100))
        assert result.reached and not result.collision, f"{name} {algo} seed {seed}"


def test_the_paper_model_stalls_where_the_guided_one_does_not():
    """The same parameters on the maze: the paper's field stops at the first wall."""
    maze = _guided("maze")
    p = params(k1=5.0, d1=0.5, d2=2.0, step=0.5)
    assert navigate(maze, p).reached
    assert not navigate(dataclasses.replace(maze, model="paper"), p).reached


def indexed(segments):
    """guided_repulsion_at's index arguments for these edges: their grid and scratch room."""
    edges = Edges(segments, np.array([0, len(segments)]), np.zeros((1, 4)))
    return build_grid(edges, 1.0).arrays, np.empty(len(segments), dtype=np.int64)


def test_walls_repel_and_edges_are_cut_off_at_d2_one_by_one():
    # A thin bar y in [0, 0.1]; at (0, 1.5) its top edge is 1.4 away, its bottom edge 1.5.
    bar = build([[(-20, 0), (20, 0), (20, 0.1), (-20, 0.1)]], start=(0, 5), goal=(0, 50))
    e = bar.edges
    no_walls = np.zeros((0, 7))
    top = guided_repulsion_at(0.0, 1.5, 1.0, 0.5, 1.45, e.segments, no_walls, *indexed(e.segments))
    whole = repulsion_at(0.0, 1.5, 1.0, 0.5, 1.45, e.segments, e.offsets, e.boxes)
    top_only = bar.edges.segments[
        [k for k in range(4) if e.segments[k, 1] == 0.1 == e.segments[k, 6]]
    ]
    assert top == guided_repulsion_at(
        0.0, 1.5, 1.0, 0.5, 1.45, top_only, no_walls, *indexed(top_only)
    )
    assert top[1] > 0 and top != whole  # the paper's gate takes all four edges
    far = guided_repulsion_at(0.0, 1.5, 1.0, 0.5, 1.35, e.segments, no_walls, *indexed(e.segments))
    assert far == (0.0, 0.0)
    # The bounds' walls push the robot back into the workspace, obstacle or not.
    walls = guide_of(bar).walls
    rx, ry = guided_repulsion_at(-999.0, 0.0, 1.0, 0.5, 3.0, no_walls, walls, *indexed(no_walls))
    assert rx > 0 and abs(ry) < 1e-9 * rx


def test_a_step_turns_at_most_the_cone_from_the_guide():
    gx, gy = math.cos(0.3), math.sin(0.3)
    assert within_cone(gx, gy, gx, gy) == pytest.approx(0.3)
    assert within_cone(-gx, -gy - 1e-9, gx, gy) == pytest.approx(0.3 - CONE)
    assert within_cone(-gx, -gy + 1e-9, gx, gy) == pytest.approx(0.3 + CONE)
    assert within_cone(gx + 100 * -gy, gy + 100 * gx, gx, gy) == pytest.approx(0.3 + CONE)
    assert within_cone(0.0, 0.0, gx, gy) == pytest.approx(0.3)


def test_an_unfinished_guided_path_scores_by_the_distance_it_has_left():
    maze = _guided("maze")
    X = np.array([params(k1=5.0, d1=0.5, d2=2.0, step=0.5).to_array()] * 2)
    X[0, 6] = 0.3  # the shorter step gets less far in max_steps
    short = dataclasses.replace(maze, max_steps=120)
    ev = evaluate(short, X)
    assert not ev.paths.reached.any()
    left = guide_of(short).remaining(ev.paths.points[[0, 1], ev.paths.steps])
    assert left[0] > left[1] > 0
    eq11 = 2.5 * short.max_steps * X[:, 6]
    np.testing.assert_allclose(ev.terms[:, 0], eq11 + left)
    # The paper model keeps eq. 11 alone.
    paper = evaluate(dataclasses.replace(short, model="paper"), X)
    np.testing.assert_array_equal(paper.terms[~paper.paths.reached, 0], eq11[~paper.paths.reached])


def test_the_guided_fitness_credits_d1_only_as_far_as_the_path_keeps_it():
    """The guide may carry a path inside D1 (a start nearer an obstacle than D1, or a step the
    cone holds to the guide), so the guided f4 is 1 / min(D1, d_min); the paper's stays 1 / D1."""
    wall = _guided("trap_wall_guided")
    near = Scenario.from_dict({**wall.to_dict(), "start": [12, 18.7]})  # 0.3 below the wall
    X = np.array([params(k1=5.0, d1=d1, d2=2.0, step=0.3).to_array() for d1 in (0.01, 0.25, 1.0)])
    guided = evaluate(near, X)
    d_min = guided.metrics["d_min"]
    assert d_min[0] > X[0, 4] and (d_min[1:] < X[1:, 4]).all(), d_min
    np.testing.assert_array_equal(guided.terms[:, 3], 1 / np.minimum(X[:, 4], d_min))
    paper = evaluate(dataclasses.replace(near, model="paper"), X)
    np.testing.assert_array_equal(paper.terms[:, 3], 1 / X[:, 4])


def test_the_guided_kernel_ignores_escape_and_batch_equals_single():
    maze = _guided("maze")
    rng = np.random.default_rng(5)
    X = maze.lower + rng.random((6, 7)) * (maze.upper - maze.lower)
    batch = navigate_batch(maze, X)
    escaping = navigate_batch(maze, X, escape=True)
    np.testing.assert_array_equal(batch.steps, escaping.steps)
    for k in range(len(X)):
        path = batch.points[k, : batch.steps[k] + 1]
        np.testing.assert_array_equal(path, escaping.points[k, : batch.steps[k] + 1])
        np.testing.assert_array_equal(navigate(maze, FieldParams.from_array(X[k])).points, path)


def test_scenarios_without_the_key_give_the_results_they_gave_before():
    """Solves and a navigated population of the paper model, to the bit, against the golden
    values that `python tests/paper_golden.py` wrote before the guided model existed."""
    golden = json.loads(GOLDEN.read_text(encoding="utf-8"))
    now = records()
    assert now["solves"] == golden["solves"]
    assert now["batches"] == golden["batches"]


def test_solve_model_option_overrides_the_scenario_and_is_recorded(tmp_path):
    from typer.testing import CliRunner

    from navopt.cli import app

    runner = CliRunner()
    maze = str(SCENARIO_DIR / "maze.json")
    fast = ("--algo", "sa", "--max-evals", "60", "--json")
    guided = json.loads(runner.invoke(app, ["solve", maze, *fast]).stdout)
    paper = json.loads(runner.invoke(app, ["solve", maze, *fast, "--model", "paper"]).stdout)
    assert guided["scenario_spec"]["model"] == "guided"
    assert guided["reached"] and not guided["collision"]
    assert "model" not in paper["scenario_spec"]
    assert paper["collision"] or not paper["reached"]
    bad = runner.invoke(app, ["solve", maze, "--model", "vortex"])
    assert bad.exit_code == 2


def test_remaining_distance_is_geodesic_and_finite_in_walls_and_pockets():
    maze = _guided("maze")
    guide = guide_of(maze)
    # Along the optimum it is the optimum's remaining length (fast marching: within 1 %).
    best = shortest_path(maze).points
    legs = np.hypot(*np.diff(best, axis=0).T)
    left = np.concatenate([np.cumsum(legs[::-1])[::-1], [0.0]])
    np.testing.assert_allclose(guide.remaining(best), left, rtol=0.01, atol=0.2)
    # Just inside a wall it takes the value beside the wall's nearer face.
    inside, beside = guide.remaining([[15.0, 10.2], [15.0, 9.6]])
    assert abs(inside - beside) < 2.5
    # A pocket cut off from the goal (a hole inside an obstacle) gets a finite value too.
    shell = [[10, 10], [30, 10], [30, 30], [10, 30]]
    pocket = Scenario.from_dict(
        {
            "name": "pocket",
            "bounds": [0, 0, 40, 40],
            "start": [20, 20],
            "goal": [35, 35],
            "obstacles": [{"shell": shell, "holes": [[[15, 15], [25, 15], [25, 25], [15, 25]]]}],
            "model": "guided",
        }
    )
    assert np.isfinite(guide_of(pocket).remaining([pocket.start])).all()


def test_each_path_follows_the_guide_whose_margin_is_nearest_a_quarter_of_its_d2():
    """The margins are geometric over a quarter of the D2 bounds, a margin picks the nearest
    level in ratio, the levels' travel times differ, and a path's level follows its D2."""
    scenario = _guided("trap_wall_guided")
    guide = guide_of(scenario)
    lo, hi = (MARGIN_PER_D2 * v for v in scenario.param_bounds["d2"])
    assert guide.margins[0] == pytest.approx(lo) and guide.margins[-1] == pytest.approx(hi)
    assert len(guide.margins) == MARGIN_LEVELS == len(guide.times)
    for k, m in enumerate(guide.margins):
        assert margin_level(m, guide.margins) == k
        assert margin_level(m * 1.01, guide.margins) == k
    assert margin_level(lo / 10, guide.margins) == 0
    assert margin_level(hi * 10, guide.margins) == MARGIN_LEVELS - 1
    assert not np.array_equal(guide.times[0], guide.times[-1])
    # Attraction at its largest and repulsion at its least, so the guide steers: D2 within one
    # level leaves the path as it is, D2 at the other end of its bounds changes it.
    row = scenario.lower.copy()
    row[:2] = scenario.upper[:2]
    rows = np.tile(row, (3, 1))
    rows[:, 5] = lo / MARGIN_PER_D2, 1.01 * lo / MARGIN_PER_D2, hi / MARGIN_PER_D2
    batch = navigate_batch(scenario, rows)
    n = batch.steps.min() + 1
    assert np.abs(batch.points[0, :n] - batch.points[1, :n]).max() < 1e-6
    assert np.abs(batch.points[0, :n] - batch.points[2, :n]).max() > 1.0


def test_a_wall_thinner_than_a_guide_cell_still_blocks_the_guide():
    """A ROS map's walls are one pixel thick, thinner than the guide's grid spacing (40 / 511 here
    against 0.02): the grid nodes that straddle such a wall must not let the fast marching
    through it. The guide's distance at the start is the geodesic one round the wall's end,
    not the straight 20 through it."""
    wall = [(0, 20.0), (38, 20.0), (38, 20.02), (0, 20.02)]
    thin = build([wall], start=(10, 10), goal=(10, 30), bounds=(0, 0, 40, 40), model="guided")
    geodesic = shortest_path(thin).length
    assert geodesic > 55
    assert thin.precomputed.remaining([thin.start])[0] == pytest.approx(geodesic, rel=0.02)
    for time in thin.precomputed.times:
        x, y = thin.start
        for _ in range(400):  # follow the guide alone: it must go round, not through
            ux, uy = guide_direction(
                x, y, time, *thin.precomputed.origin, *thin.precomputed.spacing
            )
            x, y = x + 0.25 * ux, y + 0.25 * uy
            assert not (x <= 38 and 19.9 <= y <= 20.1), f"through the wall at {x, y}"


def test_a_door_narrower_than_a_guide_cell_refines_the_grid_until_it_opens():
    """A passage the exact free region has but the grid closes (a ROS map's one-pixel door, 0.05
    wide here against a cell of 40 / 511): the guide halves its cell until the start joins the
    goal, and then leads through the door. Where the exact region is cut, the cell stays."""

    def walled(*parts):
        return build(parts, start=(10, 5), goal=(30, 5), bounds=(0, 0, 40, 10), model="guided")

    door = walled([(20, 0), (20.1, 0), (20.1, 4.975), (20, 4.975)],
                  [(20, 5.025), (20.1, 5.025), (20.1, 10), (20, 10)])  # fmt: skip
    opened = guide_of(door)
    assert opened.spacing[0] == pytest.approx(40 / (2 * GUIDE_CELLS - 1))
    assert opened.remaining([door.start])[0] == pytest.approx(20, rel=0.01)
    x, y = door.start
    for _ in range(3000):  # the guide alone, in steps smaller than the door
        ux, uy = guide_direction(x, y, opened.times[0], *opened.origin, *opened.spacing)
        x, y = x + 0.01 * ux, y + 0.01 * uy
        assert not (20 <= x <= 20.1 and abs(y - 5) >= 0.025), f"through the wall at {x, y}"
    assert math.dist((x, y), door.goal) < 0.05
    kept = guide_of(walled([(20, 0), (20.1, 0), (20.1, 10), (20, 10)]))  # the door shut
    assert kept.spacing[0] == pytest.approx(40 / (GUIDE_CELLS - 1))
    assert sample(kept.times[0], *door.start, *kept.origin, *kept.spacing) >= BLOCKED


def test_the_margins_stop_at_the_clearance_a_path_can_keep():
    """No path keeps more clearance than its start has, or than a point within Tol of the goal:
    the margins stop there, the largest margin that can still pay in d_min."""
    wide = _guided("trap_wall_guided")
    lo, hi = (MARGIN_PER_D2 * v for v in wide.param_bounds["d2"])
    near = Scenario.from_dict({**wide.to_dict(), "start": [12, 18.2]})  # 0.8 below the wall
    margins = guide_of(near).margins
    assert margins[0] == pytest.approx(lo) and margins[-1] == pytest.approx(0.8)
    assert np.allclose(np.diff(np.log(margins)), np.log(0.8 / lo) / (MARGIN_LEVELS - 1))
    goal_side = Scenario.from_dict({**wide.to_dict(), "goal": [12, 21.1]})  # 0.1 above it
    assert guide_of(goal_side).margins[-1] == pytest.approx(0.1 + goal_side.tolerance)
    assert guide_of(wide).margins[-1] == pytest.approx(hi)  # the start is 6 from the walls
    # A reach below the least margin leaves one level, solved once.
    hugging = Scenario.from_dict({**wide.to_dict(), "start": [12, 18.99]})
    guide = guide_of(hugging)
    assert np.allclose(guide.margins, lo)
    assert all(np.array_equal(t, guide.times[0]) for t in guide.times)


@pytest.mark.parametrize("name", GUIDED)
def test_a_guided_path_takes_no_turn_below_the_dead_band(name):
    """Sub-degree dithering would count as reversals in eq. 12 (rd_back): a guided step either
    keeps the last heading or turns by at least DEAD_BAND (the straight last step aside)."""
    assert math.isclose(DEAD_BAND, math.radians(1.0))
    scenario = _guided(name)
    rng = np.random.default_rng(7)
    X = scenario.lower + rng.random((40, 7)) * (scenario.upper - scenario.lower)
    batch = navigate_batch(scenario, X)
    small = 0
    for k in range(len(X)):
        points = batch.points[k, : batch.steps[k] + 1]
        heading = np.arctan2(*np.diff(points, axis=0).T[::-1])
        turns = np.abs(np.angle(np.exp(1j * np.diff(heading))))[:-1]  # not the last step
        small += int(np.sum((turns > 1e-9) & (turns < DEAD_BAND * (1 - 1e-9))))
        assert np.any(turns > 0) or len(turns) < 2
    assert small == 0
