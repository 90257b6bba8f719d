"""The baseline algorithms `random` (uniform in the bounds), `random-mo` (its non-dominated set)
and `default` (the documented parameters, one evaluation): what they draw, what they count,
what they keep, from Python, the CLI and a study."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import SCENARIO_DIR, build
from pymoo.core.problem import Problem
from pymoo.optimize import minimize
from pymoo.util.nds.non_dominated_sorting import find_non_dominated
from scipy.stats import kstest
from typer.testing import CliRunner

import navopt
from navopt.algorithms.baselines import RandomSearch
from navopt.algorithms.termination import StopRule
from navopt.cli import app
from navopt.params import DEFAULT_PARAMS
from navopt.registry import PluginError
from navopt.solver import optimise
from navopt.study import StudyDefinition, load_rows, run_study

ENV1, ENV2 = SCENARIO_DIR / "env1.json", SCENARIO_DIR / "env2.json"
XL = np.array([0.1, 0.1, 0.1, 0.1, 0.1, 0.5, 0.2])
XU = np.array([10.0, 10.0, 10.0, 10.0, 3.0, 10.0, 1.0])


class Recording(Problem):
    """A cheap problem in navopt's default box that keeps every row it is asked about."""

    def __init__(self):
        super().__init__(n_var=7, n_obj=1, xl=XL, xu=XU)
        self.rows = []

    def _evaluate(self, X, out, *args, **kwargs):
        self.rows.append(np.array(X))
        out["F"] = np.sum((X - XL) / (XU - XL), axis=1, keepdims=True)


def drawn(algorithm, n_evals=2500, seed=11) -> tuple[np.ndarray, Recording]:
    problem = Recording()
    termination = StopRule(stall_generations=10_000, max_evals=n_evals).termination()
    minimize(problem, algorithm, termination, seed=seed, copy_algorithm=False)
    return np.concatenate(problem.rows), problem


class Skewed(RandomSearch):
    """A sampler that is wrong by a little: u^1.15 instead of u."""

    def _batch(self):
        return XL + (XU - XL) * self.random_state.random((self.pop_size, 7)) ** 1.15


def ks_pvalues(rows: np.ndarray) -> np.ndarray:
    return np.array(
        [kstest(rows[:, k], "uniform", args=(XL[k], XU[k] - XL[k])).pvalue for k in range(7)]
    )


def test_random_draws_uniformly_in_the_bounds():
    rows, _ = drawn(RandomSearch(pop_size=50))
    assert rows.shape == (2500, 7)
    assert np.all(rows >= XL) and np.all(rows <= XU)
    # Kolmogorov-Smirnov per coordinate at a family-wise level of 1 % (Bonferroni over 7):
    # over seeds 0-59 the 420 p-values were themselves uniform (KS p = 0.15)
    assert ks_pvalues(rows).min() > 0.01 / 7
    # the coordinates are independent: no correlation beyond sampling noise (sd 1/50)
    corr = np.corrcoef(rows.T)[np.triu_indices(7, k=1)]
    assert np.abs(corr).max() < 0.08


def test_the_uniformity_test_rejects_a_skewed_sampler():
    rows, _ = drawn(Skewed(pop_size=50))
    assert ks_pvalues(rows).max() < 1e-4


def test_random_counts_every_row_and_keeps_the_best_drawn():
    algorithm = RandomSearch(pop_size=30)
    rows, problem = drawn(algorithm, n_evals=100, seed=4)
    assert algorithm.evaluator.n_eval == len(rows) == 120  # 4 batches: the last overshoots
    f = problem.evaluate(rows)[:, 0]
    k = int(np.argmin(f))
    assert algorithm.opt.get("F")[0, 0] == f[k]
    assert np.array_equal(algorithm.opt.get("X")[0], rows[k])


def test_random_draws_its_batches_from_the_runs_seed(env2):
    result = navopt.solve(
        env2, "random", seed=5, stop=StopRule(max_evals=200, stall_generations=1000)
    )
    rng = np.random.default_rng(5)
    batches = [env2.lower + (env2.upper - env2.lower) * rng.random((50, 7)) for _ in range(4)]
    rows = np.concatenate(batches)
    fitness = np.concatenate([navopt.evaluate(env2, batch).fitness for batch in batches])
    assert np.array_equal(result.params.to_array(), rows[np.argmin(fitness)])
    best = [row["best"] for row in result.history]
    assert best == [fitness[: 50 * (g + 1)].min() for g in range(4)]
    # solve navigates the chosen row again, alone: a batch of one may differ in the last bits
    assert result.fitness == pytest.approx(fitness.min(), rel=1e-12)


def test_random_honours_max_evals_exactly_at_whole_batches(env2):
    result = navopt.solve(
        env2, "random", seed=1, stop=StopRule(max_evals=400, stall_generations=1000)
    )
    assert result.stop_reason == "max_evals"
    assert result.evaluations == 400 and result.generations == 8
    assert [row["evaluations"] for row in result.history] == list(range(50, 401, 50))
    assert result.reached and not result.collision


def test_random_honours_stall_and_max_generations(env2):
    stalled = navopt.solve(
        env2, "random", seed=0, options={"pop_size": 5}, stop=StopRule(stall_generations=3)
    )
    assert stalled.stop_reason == "stalled"
    best = [row["best"] for row in stalled.history]
    assert len(set(best[-4:])) == 1 and (len(best) == 4 or best[-5] > best[-4])
    capped = navopt.solve(
        env2, "random", seed=0, stop=StopRule(max_generations=7, stall_generations=1000)
    )
    assert capped.stop_reason == "max_generations" and capped.evaluations == 350


def test_the_same_seed_gives_the_same_result_to_the_bit(env2):
    a, b, c = (
        navopt.solve(env2, "random", seed=s, stop=StopRule(max_evals=300)) for s in (3, 3, 4)
    )
    assert a.history == b.history and np.array_equal(a.params.to_array(), b.params.to_array())
    assert not np.array_equal(a.params.to_array(), c.params.to_array())


def test_random_mo_keeps_the_non_dominated_feasible_rows_drawn(env2):
    run = optimise(env2, "random-mo", seed=2, stop=StopRule(max_evals=300, stall_generations=1000))
    assert run.multi_objective and run.evaluations == 300
    rng = np.random.default_rng(2)
    rows = np.concatenate(
        [env2.lower + (env2.upper - env2.lower) * rng.random((50, 7)) for _ in range(6)]
    )
    problem = navopt.NavigationProblem(env2, multi_objective=True)
    F, G = problem.evaluate(rows, return_values_of=["F", "G"])
    feasible = np.flatnonzero(np.all(G <= 0, axis=1))
    assert len(feasible) > 3
    front = feasible[find_non_dominated(F[feasible])]
    kept = run.algorithm.opt.get("X")
    assert sorted(map(tuple, kept)) == sorted(map(tuple, rows[front]))


def test_default_evaluates_the_documented_row_once(env2):
    result = navopt.solve(env2, "default", seed=0, stop=StopRule(max_evals=1000))
    assert result.evaluations == 1 and result.generations == 1
    assert result.stop_reason == "algorithm"
    assert result.params == DEFAULT_PARAMS
    assert result.fitness == navopt.evaluate(env2, DEFAULT_PARAMS.to_array()[None, :]).fitness[0]
    again = navopt.solve(env2, "default", seed=9)
    assert again.fitness == result.fitness and again.history == result.history


def test_default_is_clipped_into_narrower_bounds():
    bounds = {"step": [0.2, 0.4], "d2": [4.0, 8.0]}
    scenario = build([], bounds=[0, 0, 20, 20], start=(1, 1), goal=(18, 18), param_bounds=bounds)
    result = navopt.solve(scenario, "default")
    assert result.params.step == 0.4 and result.params.d2 == 4.0
    assert result.params.k1 == DEFAULT_PARAMS.k1 and result.params.d1 == DEFAULT_PARAMS.d1


@pytest.mark.parametrize(
    ("algo", "options"),
    [
        ("random", {"pop_size": 0}),
        ("random", {"pop_size": 2.5}),
        ("random", {"sigma": 1}),
        ("default", {"pop_size": "many"}),
        ("default", {"bits": 10}),
    ],
)
def test_bad_options_are_refused(env2, algo, options):
    with pytest.raises(PluginError, match="rejected its options"):
        navopt.solve(env2, algo, options=options)


def test_cli_solves_with_random_and_default(tmp_path):
    runner = CliRunner()
    for algo, evals in (("random", "200"), ("default", "1")):
        out = tmp_path / f"{algo}.json"
        args = ["solve", str(ENV2), "--algo", algo, "--seed", "2", "--max-evals", "200"]
        res = runner.invoke(app, [*args, "--out", str(out)], env={"COLUMNS": "200"})
        assert res.exit_code == 0, res.output
        data = json.loads(out.read_text())
        assert data["algorithm"] == algo and str(data["evaluations"]) == evals
    res = runner.invoke(app, ["solve", str(ENV2), "--algo", "random", "--option", "pop_size=0"])
    assert res.exit_code == 2 and "pop_size must be an integer >= 1" in res.output


def test_a_study_runs_the_baselines_beside_an_optimiser(tmp_path):
    store = tmp_path / "study.db"
    run_study(
        StudyDefinition.build(
            [ENV1],
            ["hgsa", "random", "default"],
            2,
            options={"*": {"pop_size": 10}},
            stop=StopRule(max_evals=100),
        ),
        store,
        workers=1,
    )
    rows = {(r["algorithm"], r["run"]): r for r in load_rows(store)}
    assert len(rows) == 6 and all(r["status"] == "ok" for r in rows.values())
    for run in (0, 1):
        assert rows["default", run]["evaluations"] == 1
        assert rows["random", run]["evaluations"] == 100
        assert rows["default", run]["fitness"] == rows["default", 0]["fitness"]
    alone = navopt.solve(
        ENV1,
        "random",
        seed=rows["random", 1]["seed"],
        options={"pop_size": 10},
        stop=StopRule(max_evals=100),
    )
    assert alone.fitness == rows["random", 1]["fitness"]
