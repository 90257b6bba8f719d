"""The guided model's query path: a guide solved lazily (one level of T for one parameter row,
the distance only near the goal) navigates exactly as the whole guide does, and the model's
grid size (`model_options`) is checked, kept and carried by a tuned field."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIO_DIR

from navopt import FieldParams, Scenario
from navopt.algorithms.termination import StopRule
from navopt.evaluation.navigator import navigate, navigate_batch
from navopt.evaluation.problem import evaluate, evaluate_queries
from navopt.models import guided
from navopt.models.guided import UNKNOWN, GuidedModel, guide_of
from navopt.params import DEFAULT_PARAMS
from navopt.scenario import ScenarioError
from navopt.tuning import TunedField, fingerprint, read_tuned, tune
from navopt.tuning.queries import draw_queries


def _maze(cells: int | None = None) -> Scenario:
    maze = Scenario.load(SCENARIO_DIR / "maze.json")
    return maze if cells is None else maze.with_model_options({"cells": cells})


def _rows(scenario: Scenario, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return scenario.lower + rng.random((n, 7)) * (scenario.upper - scenario.lower)


def _fresh(scenario: Scenario, start, goal) -> Scenario:
    """A query whose guide has not been built in this process (the cache is per geometry)."""
    guided._build.cache_clear()
    return scenario.with_query(start, goal)


def _solve_whole(guide) -> None:
    """Solve every level of T and the whole distance, as a population's evaluation does."""
    assert guide.times.shape == (len(guide.levels), *guide.distance.shape)
    assert "distance" in guide.solved


@pytest.mark.parametrize("cells", [64, 128])
def test_a_lazy_guide_navigates_as_the_whole_guide_does(cells):
    maze = _maze(cells)
    for k, (start, goal) in enumerate(draw_queries(maze, 3, seed=cells)):
        case = _fresh(maze, start, goal)
        rows = _rows(case, 3, k)
        lazy = [navigate(case, FieldParams.from_array(row)) for row in rows]
        guide = case.precomputed
        assert "distance" not in guide.solved and "times" not in guide.solved  # it stayed lazy
        _solve_whole(guide)
        for row, path in zip(rows, lazy, strict=True):
            again = navigate(case, FieldParams.from_array(row))
            assert np.array_equal(path.points, again.points) and path.reached == again.reached


def test_a_population_on_a_lazy_guide_equals_it_on_the_whole_guide():
    maze = _maze(128)
    case = _fresh(maze, (3.0, 3.0), (36.0, 36.0))
    X = _rows(case, 12, 7)  # a parallel batch (more than PARALLEL_ROWS rows)
    lazy = navigate_batch(case, X)
    _solve_whole(case.precomputed)
    whole = navigate_batch(case, X)
    assert np.array_equal(lazy.steps, whole.steps) and np.array_equal(lazy.reached, whole.reached)
    for k, steps in enumerate(whole.steps):
        assert np.array_equal(lazy.points[k, : steps + 1], whole.points[k, : steps + 1])


def test_the_distance_near_the_goal_is_the_whole_distance_within_its_band():
    maze = _maze(256)
    for start, goal in draw_queries(maze, 6, seed=3):
        guide = guide_of(_fresh(maze, start, goal))
        near = guide.near_goal.copy()
        whole = guide.distance
        known = near < UNKNOWN
        assert known.sum() > 20
        assert np.array_equal(near[known], whole[known])
        gx, gy = np.meshgrid(
            guide.origin[0] + guide.spacing[0] * np.arange(whole.shape[1]),
            guide.origin[1] + guide.spacing[1] * np.arange(whole.shape[0]),
        )
        # every node within the band's reach of the goal is known (or blocked, spread as whole)
        inside = np.hypot(gx - guide.goal[0], gy - guide.goal[1]) < guide.near / 2
        assert known[inside].all()


def test_a_path_that_reads_beyond_the_band_is_navigated_again_on_the_whole_distance(
    monkeypatch,
):
    maze = _maze(128)
    case = _fresh(maze, (3.0, 3.0), (36.0, 36.0))
    X = np.clip(DEFAULT_PARAMS.to_array(), case.lower, case.upper)[None]
    guide = case.precomputed
    band = guided.inputs(case, X)
    paths = guided._navigate(case, X, band)
    assert paths[2].all() and not guided.read_unknown(paths[0], paths[1], X, band).any()
    blank = np.full_like(guide.near_goal, UNKNOWN)  # a band that knows nothing
    monkeypatch.setattr(type(guide), "near_goal", property(lambda self: blank))
    blind = guided.inputs(case, X)
    # a path that reaches the goal tests its line of sight a step before: it reads the band
    assert guided.read_unknown(*guided._navigate(case, X, blind)[:2], X, blind).all()
    rerun = navigate(case, FieldParams.from_array(X[0]))
    monkeypatch.undo()
    _solve_whole(guide)
    whole = navigate(case, FieldParams.from_array(X[0]))
    assert whole.reached and np.array_equal(rerun.points, whole.points)


def test_the_grid_size_is_a_checked_model_option():
    maze = _maze()
    assert guide_of(maze).times.shape[1:] == (512, 512)
    assert guide_of(_maze(128)).times.shape[1:] == (128, 128)
    data = {**maze.to_dict(), "model_options": {"cells": 128}}
    assert Scenario.from_dict(data).to_dict()["model_options"] == {"cells": 128}
    explicit = _maze(512)  # kept when said, though it is the default
    assert explicit.model_options == {"cells": 512}
    row = FieldParams.from_array(np.clip(DEFAULT_PARAMS.to_array(), maze.lower, maze.upper))
    assert np.array_equal(navigate(explicit, row).points, navigate(maze, row).points)
    for options, message in (
        ({"cells": 10}, "cells: must be an integer from 32 to 512"),
        ({"cells": 100.5}, "cells: must be an integer"),
        ({"cells": True}, "cells: must be an integer"),
        ({"grid": 3}, "unknown option 'grid'"),
    ):
        with pytest.raises(ScenarioError, match=rf"^m\.json: model_options: .*{message}"):
            Scenario.from_dict({**maze.to_dict(), "model_options": options}, source="m.json")
    paper = Scenario.load(SCENARIO_DIR / "env2.json")
    with pytest.raises(ScenarioError, match=r"model_options: model 'paper' takes no options"):
        paper.with_model_options({"cells": 128})


def test_a_tuned_field_carries_its_model_options_to_its_queries(tmp_path):
    maze = _maze()
    tuned = TunedField(
        params=FieldParams.from_array(np.clip(DEFAULT_PARAMS.to_array(), maze.lower, maze.upper)),
        model=maze.model,
        fingerprint=fingerprint(maze),
        scenario=maze.name,
        model_options={"cells": 128},
    )
    assert fingerprint(_maze(128)) == tuned.fingerprint  # the options are not the map's
    bound = tuned.on(maze)
    assert bound.scenario.model_options == {"cells": 128}
    result = bound.go((3.0, 3.0), (36.0, 36.0))
    expected = navigate(_maze(128).with_query((3.0, 3.0), (36.0, 36.0)), tuned.params)
    assert np.array_equal(np.array(result["path"]), expected.points)
    tuned.write(tmp_path / "t.json")
    assert read_tuned(tmp_path / "t.json").model_options == {"cells": 128}


@pytest.mark.parametrize("name", ["env2", "maze"])
@pytest.mark.parametrize("rows", [1, 9])
def test_queries_times_rows_in_one_batch_equal_a_batch_per_query(name, rows):
    scenario = Scenario.load(SCENARIO_DIR / f"{name}.json")
    if scenario.model == "guided":
        scenario = scenario.with_model_options({"cells": 64})
    cases = [scenario.with_query(s, g) for s, g in draw_queries(scenario, 5, seed=11)]
    X = _rows(scenario, rows, 5)
    together = evaluate_queries(cases, X)
    for case, ev in zip(cases, together, strict=True):
        alone = evaluate(case, X)
        assert np.array_equal(ev.fitness, alone.fitness)
        assert np.array_equal(ev.paths.steps, alone.paths.steps)
        for k, steps in enumerate(alone.paths.steps):
            assert np.array_equal(
                ev.paths.points[k, : steps + 1], alone.paths.points[k, : steps + 1]
            )


def test_a_batch_of_queries_is_split_to_bound_the_memory_of_its_paths(monkeypatch):
    from navopt.models import base

    env2 = Scenario.load(SCENARIO_DIR / "env2.json")
    cases = [env2.with_query(s, g) for s, g in draw_queries(env2, 7, seed=2)]
    X = _rows(env2, 4, 1)
    per_query = len(X) * (env2.max_steps + 1) * 16
    monkeypatch.setattr(base, "QUERY_BATCH_BYTES", 3 * per_query)
    assert [len(cases[c]) for c in base.query_chunks(cases, X)] == [3, 3, 1]
    split = evaluate_queries(cases, X)
    assert [ev.fitness.tolist() for ev in split] == [evaluate(c, X).fitness.tolist() for c in cases]


def test_a_tuning_uses_the_models_query_options_unless_the_scenario_sets_them():
    maze = _maze()
    queries = draw_queries(maze, 1, seed=4)
    stop = StopRule(max_evals=10, stall_generations=1000, max_generations=2)
    tuned = tune(maze, queries, "random", seed=1, stop=stop, options={"pop_size": 5}).field
    assert tuned.attempts[0]["model_options"] == GuidedModel.query_options == {"cells": 128}
    kept = tune(_maze(64), queries, "random", seed=1, stop=stop, options={"pop_size": 5}).field
    assert kept.model_options == {"cells": 64} and len(kept.attempts) == 1
    env2 = Scenario.load(SCENARIO_DIR / "env2.json")  # a model without options
    plain = tune(env2, draw_queries(env2, 1, seed=4), "random", seed=1, stop=stop,
                 options={"pop_size": 5}).field  # fmt: skip
    assert plain.model_options == {}


def test_a_tuned_field_is_refused_for_the_map_with_another_robot_radius():
    env2 = Scenario.load(SCENARIO_DIR / "env2.json")
    body = Scenario.from_dict({**env2.to_dict(), "robot_radius": 0.1})
    assert fingerprint(env2) != fingerprint(body)
    assert fingerprint(env2) == fingerprint(Scenario.from_dict(env2.to_dict()))


def test_a_goal_no_grid_node_reaches_gives_a_blocked_guide_not_an_error():
    """A goal deep in a slot narrower than the finest guide cell: no free node inside its front
    circle, so the marching has no zero contour; the guide is BLOCKED and the robot heads for
    the goal as off the grid, instead of skfmm raising."""
    slot = Scenario.from_dict(
        {
            "name": "slot",
            "bounds": [0, 0, 10, 10],
            "start": [2, 5],
            "goal": [7, 5],
            "tolerance": 0.05,
            "model": "guided",
            "model_options": {"cells": 32},
            "obstacles": [
                [[6, 4], [9, 4], [9, 4.9985], [6, 4.9985]],
                [[6, 5.0015], [9, 5.0015], [9, 6], [6, 6]],
            ],
        }
    )
    guide = guide_of(slot)
    assert guide.times.shape[1:] == (2048, 2048)  # refined from 32 to the default's finest
    assert (guide.times >= 1e11).all()
    path = navigate(slot, FieldParams.from_array(np.clip(DEFAULT_PARAMS.to_array(),
                                                         slot.lower, slot.upper)))  # fmt: skip
    assert path.steps > 0


@pytest.mark.parametrize(
    ("reached_on", "tried", "kept"),
    [
        ({128, 256, 512}, [128], 128),  # the first grid reaches every training query
        ({256, 512}, [128, 256], 256),
        ({512}, [128, 256], 128),  # 256 gains nothing over 128: no third run
        (set(), [128, 256], 128),  # none does: the first of the best
    ],
)
def test_a_tuning_doubles_the_guide_while_a_training_query_is_missed(
    monkeypatch, reached_on, tried, kept
):
    """Where the field tuned on the 128-node guide misses a training query, the tuning runs
    again on 256 and then 512 nodes while a finer grid reaches more, and keeps the first run of
    the best training success (here each run's training answers are marked missed unless its
    grid is in `reached_on`)."""
    from navopt.tuning import tuned as tuned_module

    real = tuned_module._tuned_on

    def marked(scenario, *args):
        run = real(scenario, *args)
        hit = scenario.model_options["cells"] in reached_on
        rows = [{**row, "reached": hit, "collision": False} for row in run.training]
        return tuned_module._Run(run.scenario, run.run, run.params, rows)

    monkeypatch.setattr(tuned_module, "_tuned_on", marked)
    maze = _maze()
    queries = draw_queries(maze, 2, seed=4)
    stop = StopRule(max_evals=10, stall_generations=1000, max_generations=2)
    field = tune(maze, queries, "random", seed=1, stop=stop, options={"pop_size": 5}).field
    assert [a["model_options"]["cells"] for a in field.attempts] == tried
    assert field.model_options == {"cells": kept}
    assert [a["training_success"] for a in field.attempts] == [
        float(c in reached_on) for c in tried
    ]
    set_by_user = tune(maze, queries, "random", seed=1, stop=stop, options={"pop_size": 5},
                       model_options={"cells": 128}).field  # fmt: skip
    assert len(set_by_user.attempts) == 1  # a grid the caller chose is never changed
