"""Pareto studies: the front is feasible and non-dominated, its hypervolume is positive and
fixed by the seed, and the front combined over seeds is non-dominated."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import navopt
from navopt.algorithms.termination import StopRule
from navopt.evaluation.problem import OBJECTIVE_NAMES
from navopt.models.base import D_MIN_FLOOR
from navopt.pareto import (
    front_from_json,
    front_to_json,
    hypervolume,
    non_dominated,
    pareto_study,
    reference_point,
    run_pareto,
)
from navopt.registry import PluginError

ENV2 = Path(__file__).resolve().parents[1] / "scenarios" / "env2.json"
SMALL = {"pop_size": 20, "stop": StopRule(max_evals=600)}


@pytest.fixture(scope="module")
def scenario():
    return navopt.Scenario.load(ENV2)


@pytest.fixture(scope="module")
def runs(scenario):
    """Seed 0 twice, seed 1 once."""
    return [run_pareto(scenario, seed, **SMALL) for seed in (0, 0, 1)]


def _dominates(a, b) -> bool:
    return bool(np.all(a <= b) and np.any(a < b))


def test_front_is_feasible_and_non_dominated(scenario, runs):
    result = runs[0]
    assert len(result.front) >= 2
    F = result.objectives
    for i, a in enumerate(F):
        assert not any(_dominates(b, a) for j, b in enumerate(F) if j != i)
    # each member, evaluated afresh, reaches the goal without collision with these objectives
    X = np.array([p.params.to_array() for p in result.front])
    ev = navopt.evaluate(scenario, X)
    assert ev.paths.reached.all() and not ev.collision.any()
    np.testing.assert_array_equal(ev.objectives, F)
    for p in result.front:
        assert p.reached and not p.collision
        assert set(p.objectives) == set(OBJECTIVE_NAMES)
        assert np.allclose(p.path[0], scenario.start)


def test_hypervolume_is_positive_and_fixed_by_the_seed(runs):
    first, again, other = runs
    assert 0.0 < first.hypervolume <= 1.0
    assert again.hypervolume == first.hypervolume
    assert front_to_json(again) | {"time_s": 0} == front_to_json(first) | {"time_s": 0}
    assert other.reference == first.reference  # the reference point is the scenario's


def test_reference_point_bounds_every_feasible_solution(scenario, runs):
    ref = reference_point(scenario)
    step_hi = scenario.param_bounds["step"][1]
    assert ref.tolist() == [scenario.max_steps * step_hi, scenario.max_steps, 1 / D_MIN_FLOOR]
    for r in runs:
        assert np.all(r.objectives < ref)


def test_combined_front_over_seeds_is_non_dominated(scenario, runs):
    study = pareto_study(scenario, [0, 1], **SMALL)
    assert [r.seed for r in study.results] == [0, 1]
    np.testing.assert_array_equal(study.hypervolumes, [runs[0].hypervolume, runs[2].hypervolume])
    assert study.hypervolume_mean == pytest.approx(np.mean(study.hypervolumes))
    assert study.hypervolume_std == pytest.approx(np.std(study.hypervolumes, ddof=1))
    combined = np.array([p.vector for p in study.front])
    np.testing.assert_array_equal(study.objectives, combined)
    assert non_dominated(combined).all()
    seeds_front = np.vstack([r.objectives for r in study.results])
    for a in combined:  # every combined point comes from a seed's front
        assert any(np.array_equal(a, b) for b in seeds_front)
    for b in seeds_front:  # and covers every seed's front
        assert any(np.array_equal(a, b) or _dominates(a, b) for a in combined)
    assert study.hypervolume >= max(study.hypervolumes) - 1e-12


def test_front_json_format(runs, tmp_path):
    data = json.loads(json.dumps(front_to_json(runs[0]), allow_nan=False))
    assert set(data) >= {"front", "hypervolume"}
    assert data["hypervolume"] == runs[0].hypervolume
    assert len(data["front"]) == len(runs[0].front)
    for entry, point in zip(data["front"], runs[0].front, strict=True):
        assert set(entry) == {"params", "objectives", "reached", "collision"}
        assert list(entry["params"]) == list(navopt.PARAM_NAMES)
        assert set(entry["objectives"]) == {"length", "smoothness", "safety"}
        assert entry["reached"] is True and entry["collision"] is False
        assert entry["objectives"] == point.objectives
    back = front_from_json(data)
    assert back[0]["params"] == runs[0].front[0].params
    with_paths = front_to_json(runs[0], with_paths=True)
    assert len(with_paths["front"][0]["path"]) == len(runs[0].front[0].path)


def test_a_single_objective_algorithm_is_refused(scenario):
    with pytest.raises(PluginError, match="not multi-objective"):
        run_pareto(scenario, 0, algo="ga")


def test_hypervolume_of_known_fronts():
    ref = np.array([2.0, 4.0, 10.0])
    assert hypervolume(np.empty((0, 3)), ref) == 0.0
    assert hypervolume([[1.0, 2.0, 5.0]], ref) == pytest.approx(0.125)
    # a point beyond the reference point adds nothing
    assert hypervolume([[1.0, 2.0, 5.0], [3.0, 0.0, 0.0]], ref) == pytest.approx(0.125)
    # two boxes of 1/8 overlapping in 1/16
    two = [[1.0, 2.0, 5.0], [0.0, 2.0, 7.5]]
    assert hypervolume(two, ref) == pytest.approx(0.125 + 0.125 - 0.0625)


@settings(max_examples=60, deadline=None)
@given(
    arrays(
        np.float64, st.tuples(st.integers(1, 25), st.just(3)), elements=st.integers(0, 4).map(float)
    )
)
def test_non_dominated_matches_the_definition(F):
    mask = non_dominated(F)
    for i in range(len(F)):
        dominated = any(_dominates(F[j], F[i]) for j in range(len(F)) if j != i)
        assert mask[i] == (not dominated)


def test_pareto_takes_the_stop_rule_of_solve():
    """The stop rule's three settings reach a Pareto run: a tolerance of 1 counts no gain of the
    ideal point, so the run stalls sooner than without one; the cap caps."""
    from typer.testing import CliRunner

    from navopt.cli import app

    env2 = str(ENV2)
    tolerant = StopRule(max_evals=None, stall_generations=3, stall_tolerance=1.0)
    loose = run_pareto(env2, 0, pop_size=20, stop=tolerant)
    strict = run_pareto(env2, 0, pop_size=20, stop=StopRule(max_evals=None, stall_generations=3))
    assert loose.stop_reason == "stalled" and 4 <= loose.generations < strict.generations
    capped = run_pareto(env2, 0, pop_size=20, stop=StopRule(max_evals=None, max_generations=5))
    assert capped.stop_reason == "max_generations" and capped.generations == 5
    res = CliRunner().invoke(
        app,
        ["pareto", env2, "--out", "/nonexistent/dir", "--stall-tol", "2"],
    )
    assert res.exit_code == 2 and "--stall-tol" in res.output


def test_pareto_command_passes_the_stop_rule(tmp_path):
    from typer.testing import CliRunner

    from navopt.cli import app

    args = ["pareto", str(ENV2), "--out", str(tmp_path), "--pop-size", "20", "--json"]
    res = CliRunner().invoke(app, [*args, "--stall", "3", "--stall-tol", "1"])
    assert res.exit_code == 0, res.output
    record = json.loads(res.stdout)
    alone = run_pareto(
        ENV2, 0, pop_size=20, stop=StopRule(stall_generations=3, stall_tolerance=1.0)
    )
    assert (record["stop_reason"], record["generations"]) == ("stalled", alone.generations)
    res = CliRunner().invoke(app, [*args, "--max-generations", "2"])
    assert json.loads(res.stdout)["generations"] == 2
