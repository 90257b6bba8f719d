"""Map-level tuning as a pymoo `Problem`: one row of X (the seven field parameters) is judged over
a set of queries on one map, so any registered algorithm tunes a field for the whole map.

Per query q (a copy of the scenario with q's start and goal, sharing its edges and edge grid),
the row is navigated and scored by navopt.evaluation.problem.evaluate_queries: the navigation of
every query and row in one compiled batch (queries × rows, in chunks that bound the memory of the
paths), then each query's metrics. Let L_q be q's optimum length at clearance 0 (computed once
per query), F_q the row's fitness there (eq. 12), s the share of queries it reaches
collision-free, N the number of queries.

- Single-objective (default): F = (1 − s)·P + mean_q(F_q / L_q). Dividing by L_q makes a long
  and a short query weigh alike (a perfect path scores about 1 + the other terms over L_q).
  P = N·(max_q C_q / L_q + 1), where C_q bounds any fitness on q: eq. 11's worst case, an
  unfinished path, 2.5·max_steps steps of the longest step (plus, for a model whose f1 adds the
  distance an unfinished path has left, the largest such distance: the guided model's guide),
  plus max_steps reversals and the floors of d_min and D1, weighted as in eq. 12. Then a row that
  reaches one query more gains P/N, more than any difference of the mean normalised fitness
  (which lies in [0, max_q C_q / L_q]): reaching more queries always wins, and among rows that
  reach as many the mean normalised fitness decides.
- Multi-objective (`multi_objective=True`): F = (mean_q f1_q / L_q, mean_q rd_back_q,
  mean_q 1/d_min_q) (f1..f3 of eq. 12, as the model reads them) and one constraint G = the share
  of queries not reached collision-free, so only a row that reaches them all is feasible.

The queries are fixed for a run (not resampled per generation): every evaluation of a row gives
the same value, which the algorithms' stall rule and elitism assume; the held-out queries of
navopt.tuning.tuned measure the overfitting instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pymoo.core.problem import Problem

from navopt.evaluation.problem import evaluate_queries
from navopt.geometry.optimum import optimal_length
from navopt.models.base import D_MIN_FLOOR
from navopt.params import PARAM_NAMES
from navopt.scenario import Scenario
from navopt.tuning.errors import TuningError


@dataclass(frozen=True)
class QueryScores:
    """One population judged over the queries: arrays of shape (queries, rows)."""

    fitness: np.ndarray  # eq. 12 on each query
    terms: np.ndarray  # (queries, rows, 4): f1..f4
    arrived: np.ndarray  # reached collision-free
    optimum: np.ndarray  # (queries,): L_q

    @property
    def normalised(self) -> np.ndarray:
        return self.fitness / self.optimum[:, None]

    @property
    def success(self) -> np.ndarray:
        return self.arrived.mean(axis=0)


class MapTuningProblem(Problem):
    """pymoo Problem over the seven field parameters of `scenario`'s map, judged over `queries`
    ((n, 2, 2): start and goal per query) as the module says."""

    def __init__(self, scenario: Scenario, queries, multi_objective: bool = False):
        queries = np.asarray(queries, dtype=float).reshape(-1, 2, 2)
        self.scenario = scenario
        self.queries = queries
        self.cases = [scenario.with_query(start, goal) for start, goal in queries]
        self.optimum = np.array([_optimum(case, k) for k, case in enumerate(self.cases)])
        self.multi_objective = multi_objective
        ceilings = np.array([fitness_ceiling(case) for case in self.cases])
        self.penalty = len(queries) * (float(np.max(ceilings / self.optimum)) + 1.0)
        super().__init__(
            n_var=len(PARAM_NAMES),
            n_obj=3 if multi_objective else 1,
            n_ieq_constr=1 if multi_objective else 0,
            xl=scenario.lower,
            xu=scenario.upper,
            vtype=float,
        )

    def scores(self, X) -> QueryScores:
        """Every row of X navigated and scored on every query."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        runs = evaluate_queries(self.cases, X)
        return QueryScores(
            fitness=np.array([ev.fitness for ev in runs]),
            terms=np.array([ev.terms for ev in runs]),
            arrived=np.array([ev.paths.reached & ~ev.collision for ev in runs]),
            optimum=self.optimum,
        )

    def aggregate(self, scores: QueryScores) -> np.ndarray:
        """The single objective F of each row (the module's formula)."""
        return (1.0 - scores.success) * self.penalty + scores.normalised.mean(axis=0)

    def _evaluate(self, X, out, *args, **kwargs):
        scores = self.scores(X)
        if self.multi_objective:
            length = (scores.terms[:, :, 0] / self.optimum[:, None]).mean(axis=0)
            rest = scores.terms[:, :, 1:3].mean(axis=0)
            out["F"] = np.column_stack([length, rest])
            out["G"] = (1.0 - scores.success)[:, None]
        else:
            out["F"] = self.aggregate(scores)[:, None]


def _optimum(case: Scenario, k: int) -> float:
    try:
        length = optimal_length(case, 0.0)
    except ValueError as exc:  # NoPathError (walled off), or TooCostly (a robot's buffer)
        raise TuningError(f"{case.source}: query {k}: {exc}") from None
    if not length > 0:
        raise TuningError(f"{case.source}: query {k}: the start is the goal")
    return length


def fitness_ceiling(case: Scenario) -> float:
    """A bound on eq. 12's fitness of any row on `case` (the module docstring's C_q)."""
    w = case.weights
    d1_low, step_high = case.param_bounds["d1"][0], case.param_bounds["step"][1]
    remaining = getattr(case.precomputed, "distance", None)  # the guided model's guide
    left = float(np.max(remaining)) if remaining is not None else 0.0
    return (
        w["length"] * (2.5 * case.max_steps * step_high + left)
        + w["smoothness"] * case.max_steps
        + w["min_distance"] / D_MIN_FLOOR
        + w["safety_distance"] / min(d1_low, D_MIN_FLOOR)
    )
