"""Sampling-based planners as baselines: scenario + planner name + seed → `PlanResult`.

A planner plugin is an entry point in the group `navopt.planners` (navopt.registry finds, loads
and lists it like an algorithm). Its factory, called with keyword options, returns an object
with `plan(scenario, *, seed, clearance, budget, simplify) -> Planned`. navopt times that call,
then measures the path itself — navopt.evaluation.metrics and navopt.geometry.optimum, exactly as
for a field path
— so a planner's own claims never reach a result: `reached` and `collision` are recomputed.

The default budget is reproducible: a number of planner iterations, never the clock, so the
same seed gives the same path. A wall-time budget is available and marks the result
`reproducible: false`.

A `PlanResult` file carries the keys of a solve result that apply to a path (path, reached,
collision, metrics, the reference and length ratios, time_s, scenario_spec), plus `planner`,
`budget`, `reproducible`, `clearance`, `simplified`, `iterations` and `status`. The keys that
only mean something for a tuned field (params, fitness, objectives, history, evaluations,
generations, stop_reason, stuck) are absent.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any, Protocol

import numpy as np

from navopt.evaluation.judge import judge
from navopt.registry import PLANNERS, PluginError, load_plugin
from navopt.scenario import Scenario
from navopt.version import __version__

DEFAULT_ITERATIONS = 2000


class PlannerError(ValueError):
    """A planner that cannot run here (its library is missing) or a budget that makes no sense."""


@dataclass(frozen=True)
class Budget:
    """When a planner stops: after `iterations` of its main loop (reproducible), or after
    `seconds` of wall time (not reproducible). Exactly one is set."""

    iterations: int | None = DEFAULT_ITERATIONS
    seconds: float | None = None

    def __post_init__(self):
        if (self.iterations is None) == (self.seconds is None):
            raise PlannerError("a budget is either iterations or seconds, not both or neither")
        if self.iterations is not None and self.iterations < 1:
            raise PlannerError(f"budget: iterations must be at least 1, got {self.iterations}")
        if self.seconds is not None and not (math.isfinite(self.seconds) and self.seconds > 0):
            raise PlannerError(f"budget: seconds must be a positive number, got {self.seconds}")

    @property
    def reproducible(self) -> bool:
        return self.seconds is None

    @classmethod
    def parse(cls, text: str) -> Budget:
        """`2000` (iterations) or `1.5s` (seconds of wall time)."""
        match = re.fullmatch(r"\s*(\d+)\s*|\s*(\d+(?:\.\d*)?|\.\d+)\s*s\s*", text)
        if match is None:
            raise PlannerError(f"{text!r}: give iterations (e.g. 2000) or seconds (e.g. 1.5s)")
        if match.group(1) is not None:
            return cls(iterations=int(match.group(1)))
        return cls(iterations=None, seconds=float(match.group(2)))

    def to_dict(self) -> dict[str, float]:
        if self.seconds is not None:
            return {"seconds": self.seconds}
        return {"iterations": self.iterations}


@dataclass(frozen=True)
class Planned:
    """What a planner returns: its polyline from the start (no path found: the start alone),
    how many iterations it ran, and its own status word (e.g. OMPL's "Exact solution")."""

    points: np.ndarray
    iterations: int | None
    status: str


class Planner(Protocol):
    def plan(
        self, scenario: Scenario, *, seed: int, clearance: float, budget: Budget, simplify: bool
    ) -> Planned: ...


@dataclass(frozen=True)
class PlanResult:
    scenario: str
    planner: str
    seed: int
    options: dict[str, Any]
    budget: Budget
    clearance: float
    simplified: bool
    path: np.ndarray
    reached: bool
    collision: bool
    metrics: dict[str, float]
    iterations: int | None
    status: str
    time_s: float
    reference: dict[str, Any]  # navopt.geometry.optimum.against_optimum
    scenario_spec: dict[str, Any]
    version: str = __version__

    @property
    def reproducible(self) -> bool:
        return self.budget.reproducible

    def to_dict(self) -> dict[str, Any]:
        return {
            "navopt_version": self.version,
            "scenario": self.scenario,
            "algorithm": self.planner,
            "planner": self.planner,
            "seed": self.seed,
            "options": self.options,
            "budget": self.budget.to_dict(),
            "reproducible": self.reproducible,
            "clearance": self.clearance,
            "simplified": self.simplified,
            "metrics": self.metrics,
            "reached": self.reached,
            "collision": self.collision,
            "path": self.path.tolist(),
            "iterations": self.iterations,
            "status": self.status,
            "time_s": self.time_s,
            **self.reference,
            "scenario_spec": self.scenario_spec,
        }


def plan(
    scenario: Scenario | str | FilePath,
    name: str,
    *,
    seed: int = 0,
    options: dict[str, Any] | None = None,
    clearance: float = 0.0,
    budget: Budget | None = None,
    simplify: bool = False,
    comparing: Callable[[], None] | None = None,
) -> PlanResult:
    """Plan from start to goal with the planner plugin `name`, keeping `clearance` from every
    obstacle; `comparing` is called when the planner is done, before its path is compared with
    the reference optimum. Raises ScenarioError for a bad scenario, PluginError for an unknown
    or broken planner or options it rejects, PlannerError for a planner that cannot run or a
    bad budget."""
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(scenario)
    if not (math.isfinite(clearance) and clearance >= 0):
        raise PlannerError(f"clearance must be a finite number >= 0, got {clearance}")
    budget = budget or Budget()
    options = dict(options or {})
    planner = load_plugin(name, PLANNERS).build(options)
    if not callable(getattr(planner, "plan", None)):
        raise PluginError(f"planner {name!r} is broken: its factory returned no plan() method")
    started = time.perf_counter()
    planned = planner.plan(
        scenario, seed=seed, clearance=clearance, budget=budget, simplify=simplify
    )
    elapsed = time.perf_counter() - started
    points = np.asarray(planned.points, dtype=float).reshape(-1, 2)
    if comparing is not None:
        comparing()
    verdict = judge(scenario, points)
    return PlanResult(
        scenario=scenario.name,
        planner=name,
        seed=seed,
        options=options,
        budget=budget,
        clearance=clearance,
        simplified=simplify,
        path=points,
        reached=verdict.reached,
        collision=verdict.collision,
        metrics=verdict.metrics,
        iterations=planned.iterations,
        status=planned.status,
        time_s=elapsed,
        reference=verdict.reference,
        scenario_spec=scenario.to_dict(),
    )
