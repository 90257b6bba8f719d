"""The navigator of section 3.1 (eq. 10): fixed steps along the field from the start until the
goal is within Tol or max_steps steps are taken."""

from __future__ import annotations

import math

import brute_force
import numpy as np
import pytest
from conftest import SCENARIO_DIR, build, params, step_lengths

import navopt
from navopt import FieldParams, navigate, navigate_batch


def random_X(scenario, n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(scenario.lower, scenario.upper, size=(n, len(navopt.PARAM_NAMES)))


def goal_dist(points, goal):
    return np.hypot(*(np.asarray(points) - np.asarray(goal)).T)


# A long thin wall right across the line from start to goal, symmetric about that line: with a
# repulsion that beats the attraction as soon as the robot enters D2, the robot is trapped in
# front of the wall (a local minimum) and never reaches the goal.
WALL = [[9.9, -30.0], [10.1, -30.0], [10.1, 30.0], [9.9, 30.0]]


def walled(max_steps):
    return build(
        [WALL], start=(0.0, 0.0), goal=(20.0, 0.0), bounds=[-50, -50, 50, 50], max_steps=max_steps
    )


TRAP = FieldParams(q_goal=1.0, k1=1.0, q_obstacle=1.0, k2=10.0, d1=0.5, d2=5.0, step=0.3)


def test_path_starts_at_start_and_steps_are_exactly_s_w(env2):
    X = random_X(env2, 40, seed=3)
    for row in X:
        p = FieldParams.from_array(row)
        path = navigate(env2, p)
        assert tuple(path.points[0]) == env2.start
        assert len(path.points) == path.steps + 1
        np.testing.assert_allclose(step_lengths(path.points), p.step, rtol=0, atol=1e-12)


def test_stops_as_soon_as_the_goal_is_within_tolerance(env2):
    X = random_X(env2, 60, seed=4)
    reached = 0
    for row in X:
        path = navigate(env2, FieldParams.from_array(row))
        d = goal_dist(path.points, env2.goal)
        if path.reached:
            reached += 1
            assert d[-1] < env2.tolerance
            assert np.all(d[:-1] >= env2.tolerance)
            assert path.steps <= env2.max_steps
        else:
            assert path.steps == env2.max_steps
            assert np.all(d >= env2.tolerance)
    assert reached >= 5  # the sample must exercise the stopping rule


@pytest.mark.parametrize("max_steps", [1, 37, 200])
def test_max_steps_respected_in_a_local_minimum(max_steps):
    sc = walled(max_steps)
    path = navigate(sc, TRAP)
    assert not path.reached
    assert path.steps == max_steps
    assert len(path.points) == max_steps + 1
    assert np.all(goal_dist(path.points, sc.goal) >= sc.tolerance)
    # trapped in front of the wall, not through it
    assert np.all(path.points[:, 0] < 9.9)
    assert not path.collision
    np.testing.assert_allclose(step_lengths(path.points), TRAP.step, rtol=0, atol=1e-12)
    batch = navigate_batch(sc, TRAP.to_array()[None, :])
    assert batch.steps[0] == max_steps
    assert not batch.reached[0]


def test_huge_repulsion_never_reaches():
    sc = walled(120)
    path = navigate(sc, FieldParams(1.0, 1.0, 50.0, 50.0, 0.3, 8.0, 0.5))
    assert not path.reached
    assert path.steps == 120


def test_start_already_at_goal_takes_no_step():
    # A scenario file may not say so (its tolerance would reach the start); a query may.
    sc = build([], start=(4.0, 4.0), goal=(1.2, 1.1), bounds=[0, 0, 5, 5])
    sc = sc.with_query((1.0, 1.0), (1.2, 1.1))
    path = navigate(sc, params())
    assert path.reached
    assert path.steps == 0
    np.testing.assert_array_equal(path.points, [[1.0, 1.0]])


@pytest.mark.parametrize("step", [0.2, 0.37, 0.7, 1.0])
def test_empty_workspace_gives_the_straight_line(empty, step):
    # start (0, 0), goal (30, 40): distance 50 along (0.6, 0.8)
    path = navigate(empty, params(step=step))
    assert path.reached
    assert not path.collision
    # hand-worked: the first k with 50 − k·S_w < Tol = 0.5 (49.5/S_w is never an integer here)
    k_expected = math.floor(49.5 / step) + 1
    assert path.steps == k_expected
    k = np.arange(path.steps + 1)[:, None]
    want = k * step * np.array([0.6, 0.8])
    np.testing.assert_allclose(path.points, want, rtol=0, atol=1e-11)


def test_obstacles_beyond_d2_leave_the_line_straight():
    far = [[20.0, -10.0], [25.0, -10.0], [25.0, -5.0]]  # ≥ 10 away from the segment y = 0
    sc = build([far], start=(0.0, 0.0), goal=(40.0, 0.0), bounds=[-5, -20, 45, 20])
    path = navigate(sc, params(d2=3.0, step=0.5))
    assert path.reached
    np.testing.assert_allclose(path.points[:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.diff(path.points[:, 0]), 0.5, atol=1e-12)


def test_no_repulsion_drives_through_an_obstacle(env2):
    # Without repulsion the robot goes straight along the diagonal, through the obstacle
    # [16, 21] × [14, 18]: it reaches the goal with a collision.
    path = navigate(env2, FieldParams(1.0, 1.0, 1.0, 0.0, 0.5, 3.0, 0.5))
    assert path.reached
    assert path.collision
    np.testing.assert_allclose(path.points[:, 0], path.points[:, 1], atol=1e-12)


def test_collision_flag_agrees_with_the_brute_force_clearance(env2):
    e = env2.edges
    bounds = np.asarray(env2.bounds, dtype=float)
    for row in random_X(env2, 30, seed=8):
        path = navigate(env2, FieldParams.from_array(row))
        hits, _ = brute_force.polyline_clearance(
            path.points, len(path.points), e.segments, e.offsets, e.boxes, bounds, False
        )
        assert path.collision == (hits > 0)


def test_navigate_and_navigate_batch_are_bit_identical(env2):
    X = random_X(env2, 50, seed=9)
    X[0] = TRAP.to_array()  # include an unfinished path
    batch = navigate_batch(env2, X)
    assert batch.points.shape == (50, env2.max_steps + 1, 2)
    for k, row in enumerate(X):
        path = navigate(env2, FieldParams.from_array(row))
        assert batch.steps[k] == path.steps
        assert bool(batch.reached[k]) == path.reached
        np.testing.assert_array_equal(batch.points[k, : path.steps + 1], path.points)


def test_batch_rows_are_independent(env2):
    X = random_X(env2, 40, seed=10)
    perm = np.random.default_rng(1).permutation(len(X))
    a = navigate_batch(env2, X)
    b = navigate_batch(env2, X[perm])
    np.testing.assert_array_equal(b.steps, a.steps[perm])
    np.testing.assert_array_equal(b.reached, a.reached[perm])
    for k in range(len(X)):
        n = b.steps[k] + 1
        np.testing.assert_array_equal(b.points[k, :n], a.points[perm[k], :n])
    # a row's path does not depend on the other rows at all
    single = navigate_batch(env2, X[7:8])
    np.testing.assert_array_equal(single.points[0, : a.steps[7] + 1], a.points[7, : a.steps[7] + 1])


def test_batch_rejects_wrong_width(env2):
    with pytest.raises(ValueError):
        navigate_batch(env2, np.ones((3, 6)))


def test_path_length_property(empty):
    path = navigate(empty, params(step=0.5))
    assert path.length == pytest.approx(0.5 * path.steps, rel=1e-12)


@pytest.mark.parametrize("name", ["env2", "maze"])
def test_small_batches_run_serially_and_give_the_rows_a_large_batch_gives(name):
    """Below PARALLEL_ROWS a batch runs on the calling thread (navigation and metrics); every
    row's path and metrics are those it gets in a parallel batch, to the bit."""
    from navopt.evaluation.problem import evaluate
    from navopt.models.base import PARALLEL_ROWS

    scenario = navopt.Scenario.load(SCENARIO_DIR / f"{name}.json")
    rng = np.random.default_rng(3)
    X = scenario.lower + rng.random((2 * PARALLEL_ROWS, 7)) * (scenario.upper - scenario.lower)
    whole = evaluate(scenario, X)
    for lo in range(0, len(X), PARALLEL_ROWS // 2):
        part = evaluate(scenario, X[lo : lo + PARALLEL_ROWS // 2])
        np.testing.assert_array_equal(
            part.paths.steps, whole.paths.steps[lo : lo + len(part.fitness)]
        )
        for k, steps in enumerate(part.paths.steps):
            np.testing.assert_array_equal(
                part.paths.points[k, : steps + 1], whole.paths.points[lo + k, : steps + 1]
            )
        for key, values in part.metrics.items():
            np.testing.assert_array_equal(values, whole.metrics[key][lo : lo + len(values)])
