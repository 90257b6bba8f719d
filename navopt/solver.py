"""One optimisation run from Python: scenario + algorithm name + seed → `SolveResult`.

The CLI and the studies both call `solve`. Every random choice flows from `seed` (pymoo seeds
the algorithm's generator from it), so the same call gives the same result to the bit.

A multi-objective algorithm is run on the multi-objective problem; the result is then the
feasible member of its final front with the least weighted fitness (eq. 12).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path as FilePath
from typing import Annotated, Any

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    ValidationError,
    field_validator,
    model_validator,
)
from pymoo.core.callback import Callback
from pymoo.optimize import minimize

from navopt import kernel_cache, limits
from navopt.algorithms.termination import PAPER_STOP, StallTermination, StopRule, optimum
from navopt.evaluation.judge import judge
from navopt.evaluation.problem import Evaluation, NavigationProblem, evaluate
from navopt.params import FieldParams
from navopt.registry import load_plugin
from navopt.scenario import XY, Finite, Scenario, describe_validation_error
from navopt.version import __version__


@dataclass(frozen=True)
class Progress:
    generation: int
    evaluations: int
    best: float  # best fitness so far (single-objective) or least length among feasible (multi)


@dataclass(frozen=True)
class RunRecord:
    """What every optimisation run reports about itself: a `SolveResult`, a Pareto run."""

    scenario: str
    algorithm: str
    seed: int
    options: dict[str, Any]
    evaluations: int
    generations: int
    time_s: float
    stop_reason: str

    def record(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(RunRecord)}


@dataclass(frozen=True)
class SolveResult(RunRecord):
    params: FieldParams
    fitness: float
    objectives: dict[str, float]
    metrics: dict[str, float]
    reached: bool
    collision: bool
    stuck: bool  # the navigator detected a local minimum on the way (navopt.evaluation.navigator)
    path: np.ndarray
    history: list[dict[str, float]] = field(default_factory=list)
    # the history's "best": eq. 12's fitness, or (multi-objective) the least feasible length f1
    multi_objective: bool = False
    reference: dict[str, Any] = field(
        default_factory=dict
    )  # navopt.geometry.optimum.against_optimum
    version: str = __version__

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
            "stuck": self.stuck,
            "path": self.path.tolist(),
            "evaluations": self.evaluations,
            "generations": self.generations,
            "time_s": self.time_s,
            "stop_reason": self.stop_reason,
            "history": self.history,
            "multi_objective": self.multi_objective,
            **self.reference,
        }


class ResultError(ValueError):
    """A result file that cannot be used; the message names the file and the field."""


# What a figure of a result draws, bounded: the points of its path or of its optimum (a
# navigated path has at most max_steps + 1, 100,001; 3 M took a plot 15 s and 0.9 GB) and its
# history's rows (one a generation; --max-generations is at most 100,000).
_PATH_POINTS = 1_000_000
_HISTORY_ROWS = 1_000_000
_Polyline = Annotated[list[XY], Field(min_length=1, max_length=_PATH_POINTS)]


class _HistoryRow(BaseModel):
    """A row as `_History` writes it: counts from 0 up, and a best that is eq. 12's fitness, a
    length or a tuning's F, all sums of terms >= 0 weighted >= 0 (a figure's axis from -1e308 to
    1e308 is longer than a float holds)."""

    generation: Annotated[int, Strict(), Field(ge=0)]
    evaluations: Annotated[int, Strict(), Field(ge=0)]
    # null: nothing feasible yet (an infinite best is written as null)
    best: Annotated[Finite, Field(ge=0)] | None


class _ResultFile(BaseModel):
    """What the figures read of a `SolveResult.to_dict()` file, or of a planner's
    `PlanResult.to_dict()`, which has no params; other keys pass unchecked."""

    model_config = ConfigDict(extra="allow")

    scenario: Annotated[str, Strict()]
    algorithm: Annotated[str, Strict()] = "?"
    seed: Annotated[int, Strict()] | None = None
    params: dict[str, Any] | None = None
    path: _Polyline
    fitness: Finite | None = None
    metrics: dict[str, Finite | None]  # every writer has them; the figures read d_min
    evaluations: Annotated[int, Strict()] | None = None
    time_s: Finite | None = None
    stop_reason: Annotated[str, Strict()] | None = None
    history: Annotated[list[_HistoryRow], Field(max_length=_HISTORY_ROWS)] = []
    reference_clearance: Finite | None = None
    optimal_path: _Polyline | None = None
    optimal_path_same_clearance: _Polyline | None = None
    scenario_spec: dict[str, Any] | None = None

    @field_validator("params")
    @classmethod
    def _field_params(cls, values):
        if values is not None:
            FieldParams.from_dict(values)
        return values

    @model_validator(mode="after")
    def _history_in_order(self):
        """A row per generation in turn: neither count goes back."""
        for i in range(1, len(self.history)):
            for name in ("generation", "evaluations"):
                now, before = getattr(self.history[i], name), getattr(self.history[i - 1], name)
                if now < before:
                    raise ValueError(f"history[{i}].{name}: {now} after {before}: goes back")
        return self

    @model_validator(mode="after")
    def _clearance_of_the_reference(self):
        if self.optimal_path_same_clearance is not None and self.reference_clearance is None:
            raise ValueError("reference_clearance: missing beside optimal_path_same_clearance")
        return self


class _TuningResult(_ResultFile):
    """A map-level tuning's result in a study (navopt.study.worker): its field, no path."""

    params: dict[str, Any]
    path: _Polyline | None = None


def read_result(path: str | FilePath) -> dict[str, Any]:
    """A result file written by `SolveResult.to_dict()` (`navopt solve --out`) or by
    `PlanResult.to_dict()` (`navopt plan --out`), checked for everything the figures read;
    raises ResultError naming the file and the field."""
    # Within navopt.limits (a FIFO, a nesting or integer bomb, a huge file are refused); the
    # schema names a NaN's field.
    data = limits.load_json(path, ResultError, finite=False)
    if not isinstance(data, dict):
        raise ResultError(f"{path}: top level must be a JSON object")
    check_result(data, str(path))
    return data


def check_result(data: dict[str, Any], where: str, error: type[Exception] = ResultError) -> None:
    """Raise `error` naming `where` and the field unless `data` holds what the figures and
    reports read of a result (a study's stored ones too: a map-level tuning's has no path)."""
    schema = _TuningResult if data.get("map_tuning") is True else _ResultFile
    try:
        schema.model_validate(data)
    except ValidationError as exc:
        raise error(f"{where}: {describe_validation_error(exc)}") from None


class _History(Callback):
    """Best-so-far after every generation, forwarded to an optional progress function."""

    def __init__(self, report: Callable[[Progress], None] | None):
        super().__init__()
        self.report = report
        self.rows: list[dict[str, float]] = []
        self.best = np.inf

    def notify(self, algorithm):
        F, cv = optimum(algorithm)
        feasible = cv <= 0.0
        if feasible.any():
            self.best = min(self.best, float(F[feasible, 0].min()))
        row = Progress(int(algorithm.n_gen), int(algorithm.evaluator.n_eval), self.best)
        self.rows.append(
            {"generation": row.generation, "evaluations": row.evaluations, "best": row.best}
        )
        if self.report is not None:
            self.report(row)


@dataclass(frozen=True)
class Optimisation:
    """The raw outcome of one optimisation run, before `solve` picks its single answer.

    `algorithm` is the pymoo `Algorithm` as it stopped (its `opt` is the final optimum: one
    individual for the single-objective plugins, the non-dominated set for a multi-objective
    one); `navopt.pareto` reads the whole set from it.
    """

    scenario: Scenario
    algo: str
    seed: int
    options: dict[str, Any]
    multi_objective: bool
    algorithm: Any  # pymoo Algorithm
    termination: StallTermination
    history: list[dict[str, float]]
    evaluations: int
    time_s: float

    def record(self) -> dict[str, Any]:
        """The run's `RunRecord` fields."""
        return {
            "scenario": self.scenario.name,
            "algorithm": self.algo,
            "seed": self.seed,
            "options": self.options,
            "evaluations": self.evaluations,
            "generations": self.termination.generations,
            "time_s": self.time_s,
            "stop_reason": self.termination.reason,
        }

    def final(self) -> tuple[np.ndarray, Evaluation]:
        """The final optimum's parameter rows, navigated and measured again (pymoo keeps their
        objectives, not their paths)."""
        X = np.atleast_2d(self.algorithm.opt.get("X")).astype(float)
        return X, evaluate(self.scenario, X)


def optimise(
    scenario: Scenario | str | FilePath,
    algo: str,
    *,
    seed: int = 0,
    options: dict[str, Any] | None = None,
    stop: StopRule = PAPER_STOP,
    progress: Callable[[Progress], None] | None = None,
    problem: Callable[[bool], Any] | None = None,
) -> Optimisation:
    """Run the algorithm plugin named `algo` on `scenario` until `stop` (the paper's rule by
    default: navopt.algorithms.termination.StopRule) says so.

    The problem is multi-objective if the plugin says so. `problem(multi_objective)` makes the
    pymoo Problem to optimise (default: `NavigationProblem` of `scenario`; the map-level tuning
    of navopt.tuning passes its own); the run's is `result.algorithm.problem`.
    Raises ScenarioError for a bad scenario and PluginError for an unknown or broken algorithm
    or options it does not accept.
    """
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(scenario)
    options = dict(options or {})
    plugin = load_plugin(algo)
    algorithm = plugin.build(options)
    multi = plugin.multi_objective
    made = (problem or (lambda m: NavigationProblem(scenario, multi_objective=m)))(multi)
    history = _History(progress)
    kernel_cache.start_numba()  # not the optimisation's time: once a process, whatever runs first
    started = time.perf_counter()
    res = minimize(
        made, algorithm, stop.termination(), seed=seed, callback=history, copy_algorithm=False
    )
    elapsed = time.perf_counter() - started
    return Optimisation(
        scenario=scenario,
        algo=algo,
        seed=seed,
        options=options,
        multi_objective=multi,
        algorithm=res.algorithm,
        termination=res.algorithm.termination,  # minimize ran on a copy
        history=history.rows,
        evaluations=int(res.algorithm.evaluator.n_eval),
        time_s=elapsed,
    )


def solve(
    scenario: Scenario | str | FilePath,
    algo: str,
    *,
    seed: int = 0,
    options: dict[str, Any] | None = None,
    stop: StopRule = PAPER_STOP,
    progress: Callable[[Progress], None] | None = None,
    comparing: Callable[[], None] | None = None,
    problem: Callable[[bool], Any] | None = None,
) -> SolveResult:
    """Optimise the field parameters of `scenario` with the algorithm plugin named `algo`.
    `comparing` is called when the optimisation is done, before the best path is compared with
    the reference optimum (seconds on a large map: a progress display can say so); `problem` is
    as `optimise`'s (a study's hypervolume trace watches the problem it makes).

    Raises ScenarioError for a bad scenario and PluginError for an unknown or broken algorithm
    or options it does not accept.
    """
    run = optimise(
        scenario,
        algo,
        seed=seed,
        options=options,
        stop=stop,
        progress=progress,
        problem=problem,
    )
    X, chosen = run.final()
    usable = np.where(chosen.collision | ~chosen.paths.reached, np.inf, chosen.fitness)
    best = int(np.argmin(usable if np.isfinite(usable).any() else chosen.fitness))
    params = FieldParams.from_array(X[best])
    path = chosen.path(best)
    if comparing is not None:
        comparing()
    verdict = judge(run.scenario, path.points, metrics=chosen.metrics_of(best))
    return SolveResult(
        **run.record(),
        params=params,
        fitness=float(chosen.fitness[best]),
        objectives=chosen.objectives_of(best),
        metrics=verdict.metrics,
        reached=verdict.reached,
        collision=verdict.collision,
        stuck=path.stuck,
        path=path.points,
        history=run.history,
        multi_objective=run.multi_objective,
        reference=verdict.reference,
    )
