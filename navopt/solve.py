"""One optimisation run from Python: scenario + algorithm name + seed → `SolveResult`.

The CLI and the studies both call `solve`. Every random choice flows from `seed` (pymoo seeds
the algorithm's generator from it), so the same call gives the same result to the bit.

A multi-objective algorithm is run on the multi-objective problem; the result is then the
feasible member of its final front with the least weighted fitness (eq. 12).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

import numpy as np
from pymoo.core.callback import Callback
from pymoo.optimize import minimize

import navopt
from navopt.algorithms.termination import StallTermination
from navopt.metrics import measure
from navopt.navigator import navigate
from navopt.params import FieldParams
from navopt.problem import OBJECTIVE_NAMES, NavigationProblem, evaluate
from navopt.registry import PluginError, load_plugin
from navopt.scenario import Scenario


@dataclass(frozen=True)
class Progress:
    generation: int
    evaluations: int
    best: float  # best fitness so far (single-objective) or least length among feasible (multi)


@dataclass(frozen=True)
class SolveResult:
    scenario: str
    algorithm: str
    seed: int
    options: dict[str, Any]
    params: FieldParams
    fitness: float
    objectives: dict[str, float]
    metrics: dict[str, float]
    reached: bool
    collision: bool
    path: np.ndarray
    evaluations: int
    generations: int
    time_s: float
    stop_reason: str
    history: list[dict[str, float]] = field(default_factory=list)
    version: str = navopt.__version__

    def to_dict(self) -> dict[str, Any]:
        return {
            "navopt_version": self.version,
            "scenario": self.scenario,
            "algorithm": self.algorithm,
            "seed": self.seed,
            "options": self.options,
            "params": self.params.to_dict(),
            "fitness": self.fitness,
            "objectives": self.objectives,
            "metrics": self.metrics,
            "reached": self.reached,
            "collision": self.collision,
            "path": self.path.tolist(),
            "evaluations": self.evaluations,
            "generations": self.generations,
            "time_s": self.time_s,
            "stop_reason": self.stop_reason,
            "history": self.history,
        }


class _History(Callback):
    """Best-so-far after every generation, forwarded to an optional progress function."""

    def __init__(self, multi_objective: bool, report: Callable[[Progress], None] | None):
        super().__init__()
        self.multi_objective = multi_objective
        self.report = report
        self.rows: list[dict[str, float]] = []
        self.best = np.inf

    def notify(self, algorithm):
        F, feasible = algorithm.opt.get("F", "feas")
        if feasible.any():
            self.best = min(self.best, float(F[feasible, 0].min()))
        row = Progress(int(algorithm.n_gen), int(algorithm.evaluator.n_eval), self.best)
        self.rows.append({"generation": row.generation, "evaluations": row.evaluations,
                          "best": row.best})
        if self.report is not None:
            self.report(row)


def solve(
    scenario: Scenario | str | FilePath,
    algo: str,
    *,
    seed: int = 0,
    options: dict[str, Any] | None = None,
    max_evals: int | None = None,
    stall_generations: int = 20,
    max_generations: int = 200,
    progress: Callable[[Progress], None] | None = None,
) -> SolveResult:
    """Optimise the field parameters of `scenario` with the algorithm plugin named `algo`.

    Raises ScenarioError for a bad scenario and PluginError for an unknown or broken algorithm
    or options it does not accept.
    """
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(scenario)
    options = dict(options or {})
    plugin = load_plugin(algo)
    try:
        algorithm = plugin.factory(**options)
    except (TypeError, ValueError) as exc:
        raise PluginError(f"algorithm {algo!r} rejected its options {options}: {exc}") from exc
    problem = NavigationProblem(scenario, multi_objective=plugin.multi_objective)
    termination = StallTermination(stall_generations, max_generations, max_evals)
    history = _History(plugin.multi_objective, progress)

    started = time.perf_counter()
    res = minimize(
        problem, algorithm, termination, seed=seed, callback=history, copy_algorithm=False
    )
    elapsed = time.perf_counter() - started
    termination = res.algorithm.termination  # minimize ran on a copy

    X = np.atleast_2d(res.algorithm.opt.get("X"))
    chosen = evaluate(scenario, X)
    usable = np.where(chosen.collision | ~chosen.paths.reached, np.inf, chosen.fitness)
    best = int(np.argmin(usable if np.isfinite(usable).any() else chosen.fitness))
    params = FieldParams.from_array(X[best])
    path = navigate(scenario, params)
    return SolveResult(
        scenario=scenario.name,
        algorithm=algo,
        seed=seed,
        options=options,
        params=params,
        fitness=float(chosen.fitness[best]),
        objectives=dict(zip(OBJECTIVE_NAMES, chosen.objectives[best].tolist(), strict=True)),
        metrics=measure(scenario, path),
        reached=path.reached,
        collision=path.collision,
        path=path.points,
        evaluations=int(res.algorithm.evaluator.n_eval),
        generations=termination.generations,
        time_s=elapsed,
        stop_reason=termination.reason,
        history=history.rows,
    )
