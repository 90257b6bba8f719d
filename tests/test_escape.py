"""Stuck detection and the local-minimum escape on the shipped trap scenarios."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import navopt
from navopt.models.base import STUCK_PROGRESS, STUCK_WINDOW

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def load(name: str) -> navopt.Scenario:
    return navopt.Scenario.load(SCENARIOS / f"{name}.json")


def test_escape_is_off_by_default_and_set_by_the_scenario():
    assert load("env2").escape is False
    assert load("trap_u").escape is False
    assert load("trap_u_escape").escape is True


def test_a_free_run_to_the_goal_is_never_stuck():
    empty = navopt.Scenario.from_dict(
        {
            "name": "empty",
            "bounds": [0, 0, 40, 40],
            "start": [2, 2],
            "goal": [38, 38],
            "obstacles": [],
        }
    )
    path = navopt.navigate(empty, navopt.FieldParams(1, 1, 1, 1, 0.5, 3, 0.5), escape=True)
    assert path.reached and not path.stuck and path.stuck_at == -1


@pytest.mark.parametrize("trap", ["trap_u", "trap_wall"])
def test_stuck_is_detected_where_the_robot_stops_making_progress(trap):
    s = load(trap)
    X = s.lower + np.random.default_rng(7).random((300, 7)) * (s.upper - s.lower)
    ev = navopt.evaluate(s, X)
    batch = ev.paths
    assert not (batch.reached & ~ev.collision).any(), "no plain field path escapes these traps"
    stuck = batch.stuck_at >= 0
    assert stuck.mean() > 0.5
    for k in np.flatnonzero(stuck)[:50]:
        at, step = batch.stuck_at[k], X[k, 6]
        moved = np.hypot(*(batch.points[k, at] - batch.points[k, at - STUCK_WINDOW]))
        assert moved < STUCK_PROGRESS * STUCK_WINDOW * step
        # ... and it is the first such step: every earlier window made progress
        for j in range(STUCK_WINDOW, at):
            assert np.hypot(*(batch.points[k, j] - batch.points[k, j - STUCK_WINDOW])) >= (
                STUCK_PROGRESS * STUCK_WINDOW * step
            )


@pytest.mark.parametrize("trap", ["trap_u", "trap_wall"])
def test_escape_frees_a_trapped_robot(trap):
    """The parameters HGSA finds with escape on reach the goal collision-free through a
    detected trap; the same parameters without escape stay stuck."""
    result = navopt.solve(load(f"{trap}_escape"), "hgsa", seed=0)
    assert result.reached and not result.collision and result.stuck
    plain = navopt.navigate(load(trap), result.params)
    assert plain.stuck and not plain.reached


@pytest.mark.parametrize("algo", ["ga", "sa", "hgsa"])
def test_escape_changes_how_often_each_algorithm_succeeds(algo):
    for trap in ("trap_u", "trap_wall"):
        without = [navopt.solve(load(trap), algo, seed=k) for k in range(2)]
        with_escape = [navopt.solve(load(f"{trap}_escape"), algo, seed=k) for k in range(2)]
        assert not any(r.reached and not r.collision for r in without)
        assert all(r.reached and not r.collision for r in with_escape)


def test_escape_leaves_paths_without_a_trap_unchanged():
    """Escape only acts after a detected stall, so a path that never stalls is bit-identical."""
    s = load("env3")
    X = s.lower + np.random.default_rng(3).random((200, 7)) * (s.upper - s.lower)
    plain = navopt.navigate_batch(s, X, escape=False)
    escaping = navopt.navigate_batch(s, X, escape=True)
    never = plain.stuck_at < 0
    assert never.sum() > 20
    for k in np.flatnonzero(never):
        n = plain.steps[k] + 1
        assert escaping.steps[k] == plain.steps[k]
        np.testing.assert_array_equal(escaping.points[k, :n], plain.points[k, :n])
