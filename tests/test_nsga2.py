"""The built-in `nsga2` is pymoo's NSGA-II: `ArrayNSGA2` must give pymoo's `NSGA2` result to the
bit, generation by generation, on navopt's problem and on pymoo's own test problems, with the
default operators and with configured ones; operators it does not reproduce are refused."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIO_DIR
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.core.callback import Callback
from pymoo.operators.crossover.pntx import TwoPointCrossover
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.mutation.pm import PM
from pymoo.operators.repair.rounding import RoundingRepair
from pymoo.operators.selection.rnd import RandomSelection
from pymoo.operators.survival.rank_and_crowding import ConstrRankAndCrowding, RankAndCrowding
from pymoo.optimize import minimize
from pymoo.problems import get_problem

from navopt import Scenario
from navopt.algorithms import nsga2 as array_nsga2
from navopt.algorithms.nsga2 import ArrayNSGA2
from navopt.evaluation.problem import NavigationProblem
from navopt.registry import load_plugin


class Snapshots(Callback):
    """Everything observable about the population and the optimum after each generation."""

    def __init__(self):
        super().__init__()
        self.rows = []

    def notify(self, algorithm):
        pop, opt = algorithm.pop, algorithm.opt
        self.rows.append(
            {
                "pop": pop.get("X", "F", "CV", "rank", "crowding"),
                "opt": opt.get("X", "F", "CV"),
                "n_eval": algorithm.evaluator.n_eval,
            }
        )


def run(algorithm, problem, seed, n_gen):
    snapshots = Snapshots()
    minimize(problem, algorithm, ("n_gen", n_gen), seed=seed, callback=snapshots)
    return snapshots.rows


def assert_same_runs(ours, pymoos):
    assert len(ours) == len(pymoos)
    for gen, (a, b) in enumerate(zip(ours, pymoos, strict=True)):
        assert a["n_eval"] == b["n_eval"], gen
        for key in ("pop", "opt"):
            for x, y in zip(a[key], b[key], strict=True):
                x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
                assert np.array_equal(x, y, equal_nan=True), (gen, key)


def navigation(name):
    return NavigationProblem(Scenario.load(SCENARIO_DIR / f"{name}.json"), multi_objective=True)


@pytest.mark.parametrize(
    ("problem", "seed", "pop_size"),
    [
        ("env1", 0, 50),
        ("env3", 1, 50),
        ("env2", 2, 13),  # a small population: the last front is split every generation
        ("trap_u", 0, 50),  # mostly infeasible: CV ordering and CV ties
        ("zdt1", 0, 20),  # unconstrained
        ("tnk", 1, 20),
        ("osy", 2, 20),  # six constraints
    ],
)
def test_same_as_pymoo_generation_by_generation(problem, seed, pop_size):
    make = navigation if problem.startswith(("env", "trap")) else get_problem
    p = make(problem)
    ours = run(ArrayNSGA2(pop_size=pop_size), p, seed, n_gen=25)
    pymoos = run(NSGA2(pop_size=pop_size), p, seed, n_gen=25)
    assert_same_runs(ours, pymoos)


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # pymoo's "ce"
@pytest.mark.filterwarnings("ignore:divide by zero encountered:RuntimeWarning")
@pytest.mark.parametrize(
    "operators",
    [
        dict(crossover=SBX(eta=5, prob=0.6, prob_var=0.8), mutation=PM(eta=8, prob=0.5)),
        # (not GaussianMutation: pymoo 0.6.2 repairs its bounds with an unseeded generator)
        dict(crossover=TwoPointCrossover(prob=0.7), mutation=PM(eta=30, at_least_once=True)),
    ],
)
@pytest.mark.parametrize("eliminate_duplicates", [True, False])
def test_same_as_pymoo_with_configured_operators(operators, eliminate_duplicates):
    options = dict(
        pop_size=16,
        n_offsprings=10,
        survival=RankAndCrowding(crowding_func="ce"),
        eliminate_duplicates=eliminate_duplicates,
        **operators,
    )
    problem = navigation("env2")
    assert_same_runs(
        run(ArrayNSGA2(**options), problem, 3, 20), run(NSGA2(**options), problem, 3, 20)
    )


def test_parity_runs_exercise_duplicates_and_random_ties(monkeypatch):
    """The parity above means something only if its runs take the rarer branches."""
    seen = {"duplicates": 0, "ties": 0}
    drop, tournament = ArrayNSGA2._drop_duplicates, ArrayNSGA2._tournament

    class CountingChoice:
        def __init__(self, rng):
            self.rng = rng

        def choice(self, *args, **kwargs):
            seen["ties"] += 1
            return self.rng.choice(*args, **kwargs)

        def __getattr__(self, name):
            return getattr(self.rng, name)

    def counted_drop(self, X, *others):
        kept = drop(self, X, *others)
        seen["duplicates"] += len(X) - len(kept)
        return kept

    def counted_tournament(self, *args):
        rng, self.random_state = self.random_state, CountingChoice(self.random_state)
        try:
            return tournament(self, *args)
        finally:
            self.random_state = rng

    monkeypatch.setattr(array_nsga2.ArrayNSGA2, "_drop_duplicates", counted_drop)
    monkeypatch.setattr(array_nsga2.ArrayNSGA2, "_tournament", counted_tournament)
    run(ArrayNSGA2(pop_size=50), navigation("trap_u"), 0, n_gen=25)
    assert seen["duplicates"] > 10 and seen["ties"] > 10, seen


@pytest.mark.parametrize(
    ("option", "value", "named"),
    [
        ("crossover", SBX(n_offsprings=1), "crossover"),
        ("selection", RandomSelection(), "selection"),
        ("survival", ConstrRankAndCrowding(), "survival"),
        ("repair", RoundingRepair(), "repair"),
    ],
)
def test_unsupported_operators_are_refused(option, value, named):
    with pytest.raises(ValueError, match=named):
        ArrayNSGA2(pop_size=10, **{option: value})


def test_the_builtin_plugin_is_pymoos_class():
    algorithm = load_plugin("nsga2").factory(pop_size=20)
    assert isinstance(algorithm, ArrayNSGA2) and isinstance(algorithm, NSGA2)
    assert algorithm.pop_size == 20
