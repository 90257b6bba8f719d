"""The plugin package plugins/navopt-nevergrad (`pip install -e ./plugins/navopt-nevergrad`): a
non-pymoo optimiser library through the plugin door, found by metadata, asked and told in
batches, seeded from the run."""

from __future__ import annotations

import warnings

import navopt_nevergrad as nevergrad  # python3 -m pip install -e ./plugins/navopt-nevergrad
import numpy as np
import pytest
from conftest import SCENARIO_DIR
from pymoo.core.problem import Problem
from pymoo.optimize import minimize
from typer.testing import CliRunner

import navopt
from navopt.algorithms.termination import StopRule
from navopt.cli import app
from navopt.registry import PluginError, find_plugins, load_plugin
from navopt.solver import optimise

NG = ("ng-ngopt", "ng-cma", "ng-tbpsa")
# NGOpt picks nevergrad's meta-model here, which fits a surrogate for every candidate it gives:
# ~30 ms a candidate, so its tests use a small budget
BUDGET = {"ng-ngopt": 150, "ng-cma": 500, "ng-tbpsa": 500}


@pytest.fixture(autouse=True)
def fresh_discovery():
    find_plugins.cache_clear()
    yield
    find_plugins.cache_clear()


def test_found_by_entry_point_with_its_package():
    found = find_plugins()
    for name, attribute in zip(NG, ("ngopt", "cma", "tbpsa"), strict=True):
        assert found[name].package == "navopt-nevergrad"
        assert found[name].target == f"navopt_nevergrad:{attribute}"
        plugin = load_plugin(name)
        assert "nevergrad" in plugin.description and not plugin.multi_objective


@pytest.mark.parametrize("algo", NG)
def test_solves_env2_within_a_small_budget(env2, algo):
    budget = BUDGET[algo]
    result = navopt.solve(env2, algo, seed=0, stop=StopRule(max_evals=budget))
    assert result.reached and not result.collision
    assert result.fitness <= result.history[0]["best"]
    pop_size = result.history[0]["evaluations"]
    steps = np.diff([row["evaluations"] for row in result.history])
    assert np.all(steps == pop_size)  # one pymoo generation = one batch of asks
    assert result.evaluations <= budget + pop_size - 1


@pytest.mark.parametrize("algo", NG)
def test_the_same_seed_gives_the_same_result_to_the_bit(env2, algo):
    # the global numpy generator is disturbed differently before each run (the cma package
    # reseeds it): a draw from it instead of the run's seed would show
    runs = []
    for glob, seed in ((1, 7), (2, 8), (3, 7)):
        np.random.seed(glob)  # noqa: NPY002 (on purpose: the legacy global generator)
        runs.append(
            navopt.solve(
                env2, algo, seed=seed, options={"pop_size": 20}, stop=StopRule(max_evals=100)
            )
        )
    first, other, again = runs
    assert first.history == again.history and first.fitness == again.fitness
    assert np.array_equal(first.params.to_array(), again.params.to_array())
    assert not np.array_equal(first.params.to_array(), other.params.to_array())


class Sphere(Problem):
    """A cheap bowl in a lopsided box; keeps every row asked."""

    def __init__(self):
        super().__init__(n_var=7, n_obj=1, xl=np.arange(7.0), xu=np.arange(7.0) * 3 + 0.5)
        self.rows = []

    def _evaluate(self, X, out, *args, **kwargs):
        self.rows.append(np.array(X))
        out["F"] = np.sum((X - (self.xl + 0.3 * (self.xu - self.xl))) ** 2, axis=1, keepdims=True)


@pytest.mark.parametrize("name", ["cma", "tbpsa"])
def test_asks_in_the_bounds_learns_and_warns_nothing(name):
    problem = Sphere()
    algorithm = getattr(nevergrad, name)(pop_size=10)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nevergrad's bound warnings, among others
        minimize(
            problem,
            algorithm,
            StopRule(stall_generations=1000, max_evals=600).termination(),
            seed=3,
        )
    rows = np.concatenate(problem.rows)
    assert len(rows) == 600 and np.all(rows >= problem.xl) and np.all(rows <= problem.xu)
    f = problem.evaluate(rows)[:, 0]
    assert f[-100:].mean() < 0.2 * f[:100].mean()  # the losses told back are used


def test_the_budget_follows_the_stop_rule_unless_given(env2):
    run = optimise(
        env2,
        "ng-cma",
        seed=0,
        options={"pop_size": 8},
        stop=StopRule(max_evals=50, stall_generations=2),
    )
    assert run.algorithm.optimizer.budget == 56  # max_evals rounded up to whole batches
    run = optimise(
        env2, "ng-cma", seed=0, options={"pop_size": 8}, stop=StopRule(max_generations=3)
    )
    assert run.algorithm.optimizer.budget == 24  # max_generations batches
    run = optimise(env2, "ng-cma", seed=0, options={"budget": 40}, stop=StopRule(max_generations=2))
    assert run.algorithm.optimizer.budget == 40


def test_the_meta_model_gets_a_float_from_a_one_element_array():
    assert (
        nevergrad._float(np.array([2.5])) == 2.5 and type(nevergrad._float(np.array([1]))) is float
    )
    assert nevergrad._float(3) == 3.0
    with pytest.raises(TypeError):
        nevergrad._float(np.array([1.0, 2.0]))


@pytest.mark.parametrize(
    ("algo", "options"),
    [
        ("ng-ngopt", {"pop_size": 0}),
        ("ng-cma", {"pop_size": 2.5}),
        ("ng-tbpsa", {"budget": 0}),
        ("ng-cma", {"sigma": 0.3}),
    ],
)
def test_bad_options_are_refused(env2, algo, options):
    with pytest.raises(PluginError, match="rejected its options"):
        navopt.solve(env2, algo, options=options)


def test_runs_from_the_command_line(tmp_path):
    out = tmp_path / "r.json"
    env2 = str(SCENARIO_DIR / "env2.json")
    args = ["solve", env2, "--algo", "ng-tbpsa", "--max-evals", "200", "--out", str(out)]
    res = CliRunner().invoke(app, args, env={"COLUMNS": "200"})
    assert res.exit_code == 0, res.output
    assert '"algorithm": "ng-tbpsa"' in out.read_text()
