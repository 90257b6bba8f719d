"""Sampling-based planners as baselines: scenario + planner name + seed → `PlanResult`.

A planner plugin is an entry point in the group `navopt.planners` (navopt.registry finds, loads
and lists it like an algorithm). Its factory, called with keyword options, returns an object
with `plan(scenario, *, seed, clearance, budget, simplify) -> Planned`. navopt times that call,
then measures the path itself — navopt.evaluation.metrics and navopt.geometry.optimum, exactly as
for a field path
— so a planner's own claims never reach a result: `reached` and `collision` are recomputed.

The default budget is reproducible: a number of planner iterations, never the clock, so the
same seed gives the same path. It scales itself to the map by the planner's own progress: 2,000
iterations, then, while the planner has no path, its total doubled (4,000, 8,000, ...) up to a
cap, 256,000 unless the planner has its own default (`default_budget`, as the OMPL planners
do: a query without a path must not cost RRT* or PRM* minutes and gigabytes). A fixed 2,000
failed on large maps (BIT* counts one edge of its queue as an iteration and needs
15,000-40,000 on MovingAI's 256 x 256 maps). An explicit budget is kept exactly. A wall-time
budget is available and marks the result `reproducible: false`.

A `PlanResult` file carries the keys of a solve result that apply to a path (path, reached,
collision, metrics, the reference and length ratios, time_s, scenario_spec), plus `planner`,
`budget` (for the default, with `used`: the iteration budget the planner ended with),
`reproducible`, `clearance`, `simplified`, `iterations` and `status`. The keys that only mean
something for a tuned field (params, fitness, objectives, history, evaluations, generations,
stop_reason, stuck) are absent.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any, Protocol

import numpy as np

from navopt import kernel_cache
from navopt.evaluation.judge import judge
from navopt.limits import shown
from navopt.registry import PLANNERS, PluginError, load_plugin
from navopt.scenario import Scenario
from navopt.version import __version__

DEFAULT_ITERATIONS = 2000
DEFAULT_UNTIL_SOLUTION = 256_000  # 2,000 doubled seven times: the default's cap


class PlannerError(ValueError):
    """A planner that cannot run here (its library is missing) or a budget that makes no sense."""


@dataclass(frozen=True)
class Budget:
    """When a planner stops: after `iterations` of its main loop (reproducible), or after
    `seconds` of wall time (not reproducible). Exactly one is set. With `until_solution` (an
    iteration budget only), a planner without a path after `iterations` goes on, its total
    doubled each time, up to `until_solution` iterations: the default, which scales to the map
    by the planner's own progress and stays reproducible. Its errors do not say "budget": the
    caller names it (`--budget`, a study's planners' budget)."""

    iterations: int | None = DEFAULT_ITERATIONS
    seconds: float | None = None
    until_solution: int | None = None

    def __post_init__(self):
        if (self.iterations is None) == (self.seconds is None):
            raise PlannerError("a budget is either iterations or seconds, not both or neither")
        if self.iterations is not None and self.iterations < 1:
            raise PlannerError(f"iterations must be at least 1, got {self.iterations}")
        if self.until_solution is not None and (
            self.iterations is None or self.until_solution < self.iterations
        ):
            raise PlannerError(
                f"until_solution ({self.until_solution}) needs an iteration budget "
                f"of at most that many, got iterations={self.iterations}"
            )
        if self.seconds is not None and not (math.isfinite(self.seconds) and self.seconds > 0):
            raise PlannerError(f"seconds must be a positive number, got {self.seconds}")

    @property
    def reproducible(self) -> bool:
        return self.seconds is None

    def stages(self) -> list[int | None]:
        """The iteration budgets a planner runs to in turn, stopping at the first stage that
        ends with a path: `iterations`, then doubled up to `until_solution`; [None] for a
        wall-time budget."""
        if self.iterations is None:
            return [None]
        limits = [self.iterations]
        while self.until_solution is not None and limits[-1] < self.until_solution:
            limits.append(min(2 * limits[-1], self.until_solution))
        return limits

    def used(self, iterations: int | None) -> int | None:
        """The stage a planner that ran `iterations` ended in (a wall-time budget: None)."""
        if self.iterations is None:
            return None
        stages = self.stages()
        return next((limit for limit in stages if limit >= (iterations or 0)), stages[-1])

    @classmethod
    def default(cls, until_solution: int = DEFAULT_UNTIL_SOLUTION) -> Budget:
        """navopt's default: 2,000 iterations, doubled while there is no path, up to
        `until_solution` (a planner's `default_budget` sets its own)."""
        return cls(iterations=DEFAULT_ITERATIONS, until_solution=until_solution)

    @classmethod
    def parse(cls, text: str) -> Budget:
        """`2000` (iterations) or `1.5s` (seconds of wall time), kept exactly: no stages. Its
        errors start with the text, cut short, as its caller's message names the option."""
        match = re.fullmatch(r"\s*(\d+)\s*|\s*(\d+(?:\.\d*)?|\.\d+)\s*s\s*", text)
        if match is None:
            raise PlannerError(f"{shown(text)}: give iterations (e.g. 2000) or seconds (e.g. 1.5s)")
        try:
            if match.group(1) is not None:
                return cls(iterations=int(match.group(1)))
            return cls(iterations=None, seconds=float(match.group(2)))
        except PlannerError as exc:
            raise PlannerError(f"{shown(text)}: {exc}") from None
        except ValueError:  # int() of more than Python's 4,300 digits
            raise PlannerError(f"{shown(text)}: more digits than any budget navopt takes") from None

    def to_dict(self) -> dict[str, float]:
        if self.seconds is not None:
            return {"seconds": self.seconds}
        if self.until_solution is not None:
            return {"iterations": self.iterations, "until_solution": self.until_solution}
        return {"iterations": self.iterations}

    @classmethod
    def from_dict(cls, stored: dict[str, float]) -> Budget:
        """The inverse of to_dict (a key left out is not set)."""
        return cls(**{"iterations": None, **stored})


def describe_budget(budget: Mapping[str, Any]) -> str:
    """A budget as stored (Budget.to_dict, perhaps with `used`) in words."""
    if "seconds" in budget:
        return f"{budget['seconds']:g} s of wall time (not reproducible)"
    if "until_solution" not in budget:
        return iterations(budget["iterations"])
    cap = budget["until_solution"]
    rule = f"{budget['iterations']}, doubled while there is no path, up to {cap}"
    if budget == Budget.default().to_dict():  # as stored: each planner resolves it
        return (
            f"navopt's default ({budget['iterations']} iterations, doubled while there is no "
            "path, up to the planner's cap)"
        )
    if "used" not in budget:
        return f"{rule} iterations"
    return f"{iterations(budget['used'])} ({rule})"


def iterations(n: int) -> str:
    """`n` iterations in words: 1 iteration, 2 iterations."""
    return f"{n} iteration{'' if n == 1 else 's'}"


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

    def budget_used(self) -> dict[str, float]:
        """The budget asked for and, when it has stages (the default), `used`: the iteration
        budget the planner ended with."""
        if self.budget.until_solution is None:
            return self.budget.to_dict()
        return self.budget.to_dict() | {"used": self.budget.used(self.iterations)}

    def to_dict(self) -> dict[str, Any]:
        return {
            "navopt_version": self.version,
            "scenario": self.scenario,
            "algorithm": self.planner,
            "planner": self.planner,
            "seed": self.seed,
            "options": self.options,
            "budget": self.budget_used(),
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
    options = dict(options or {})
    planner = load_plugin(name, PLANNERS).build(options)
    if not callable(getattr(planner, "plan", None)):
        raise PluginError(f"planner {name!r} is broken: its factory returned no plan() method")
    if budget is None or budget == Budget.default():  # the planner's own default, if it has one
        budget = getattr(planner, "default_budget", Budget.default())
    kernel_cache.start_numba()  # not the planner's time: once a process, whatever runs first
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
