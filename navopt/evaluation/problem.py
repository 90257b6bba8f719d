"""The navigation task as a pymoo `Problem`: rows of X are the seven field parameters.

- Single-objective (default): F = the weighted fitness of eq. 12 over the scenario's model's
  fitness terms (`FieldModel.fitness_terms`: the paper's, or the guided model's reading of
  them); failures are already penalised inside f1 by eq. 11, so there are no constraints.
- Multi-objective (`multi_objective=True`): F = (length f1, smoothness f2, safety f3); reaching
  the goal and being collision-free are constraints G ≤ 0:
  G1 = distance left to the goal − Tol (< 0 iff reached), G2 = number of colliding segments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pymoo.core.problem import Problem

from navopt.evaluation.metrics import METRIC_NAMES, measure_batch, metrics_row, weighted_fitness
from navopt.evaluation.navigator import Path, PathBatch, navigate_batch, navigate_queries
from navopt.params import PARAM_NAMES
from navopt.scenario import Scenario

OBJECTIVE_NAMES = ("length", "smoothness", "safety")


@dataclass(frozen=True)
class Evaluation:
    """Everything known about a population after one navigation pass."""

    paths: PathBatch
    metrics: dict[str, np.ndarray]
    terms: np.ndarray  # (n, 4): f1..f4
    fitness: np.ndarray  # (n,)
    goal_gap: np.ndarray  # (n,) distance from the last point to the goal, minus Tol

    @property
    def collision(self) -> np.ndarray:
        return self.metrics["collisions"] > 0

    @property
    def objectives(self) -> np.ndarray:
        return self.terms[:, :3]

    def path(self, k: int) -> Path:
        return self.paths.path(k, self.collision[k])

    def objectives_of(self, k: int) -> dict[str, float]:
        return dict(zip(OBJECTIVE_NAMES, self.objectives[k].tolist(), strict=True))

    def metrics_of(self, k: int) -> dict[str, float]:
        return metrics_row([self.metrics[name][k] for name in METRIC_NAMES])


def evaluate(scenario: Scenario, X) -> Evaluation:
    """Navigate, measure and score every row of X."""
    X = np.atleast_2d(np.asarray(X, dtype=np.float64))
    return _scored(scenario, X, navigate_batch(scenario, X))


def evaluate_queries(cases, X) -> list[Evaluation]:
    """`evaluate` of X on each of `cases` (copies of one map with other starts and goals), their
    navigation in one compiled batch of queries × rows where the model has one."""
    X = np.atleast_2d(np.asarray(X, dtype=np.float64))
    runs = navigate_queries(cases, X)
    return [_scored(case, X, paths) for case, paths in zip(cases, runs, strict=True)]


def _scored(scenario: Scenario, X, paths: PathBatch) -> Evaluation:
    metrics = measure_batch(scenario, paths)
    terms = scenario.field_model.fitness_terms(scenario, X, paths, metrics)
    goal_gap = np.hypot(*(paths.last - np.asarray(scenario.goal)).T) - scenario.tolerance
    return Evaluation(
        paths=paths,
        metrics=metrics,
        terms=terms,
        fitness=weighted_fitness(terms, scenario.weights),
        goal_gap=goal_gap,
    )


class NavigationProblem(Problem):
    """pymoo Problem over the seven field parameters of `scenario`.

    Bounds default to the scenario's `param_bounds`; `xl`/`xu` override them.
    """

    def __init__(self, scenario: Scenario, multi_objective: bool = False, xl=None, xu=None):
        self.scenario = scenario
        self.multi_objective = multi_objective
        super().__init__(
            n_var=len(PARAM_NAMES),
            n_obj=3 if multi_objective else 1,
            n_ieq_constr=2 if multi_objective else 0,
            xl=scenario.lower if xl is None else np.asarray(xl, dtype=float),
            xu=scenario.upper if xu is None else np.asarray(xu, dtype=float),
            vtype=float,
        )

    def _evaluate(self, X, out, *args, **kwargs):
        ev = evaluate(self.scenario, X)
        if self.multi_objective:
            out["F"] = ev.objectives
            # Reached iff the gap is negative; keep an unreached path strictly infeasible.
            reach = np.where(
                ev.paths.reached, np.minimum(ev.goal_gap, 0.0), np.maximum(ev.goal_gap, 1e-9)
            )
            out["G"] = np.column_stack([reach, ev.metrics["collisions"]])
        else:
            out["F"] = ev.fitness[:, None]
