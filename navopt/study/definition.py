"""A study's definition: its scenarios, algorithms, runs, options and stop rule, and the seed of
each run, derived from the run's identity (see docs/studies.md)."""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from navopt.algorithms.termination import PAPER_STOP, StopRule
from navopt.registry import PLANNERS, PluginError, load_plugin
from navopt.scenario import Scenario
from navopt.version import __version__

ALL = "*"  # key of `options` that applies to every algorithm (of `planner_options`: planner)


class StudyError(ValueError):
    """A study that cannot run: a store of another study, an unreachable scheduler, bad input."""


def _require_positive(name: str, value: Any) -> None:
    if not isinstance(value, int) or value < 1:
        raise StudyError(f"{name} must be a positive integer, got {value!r}")


def run_seed(scenario: str, algorithm: str, run: int) -> int:
    """The seed of run `run` of `algorithm` on the scenario named `scenario`.

    The first 4 bytes of SHA-256("navopt-study/<scenario>/<algorithm>/<run>"), big-endian,
    with the top bit cleared: an int in [0, 2**31), the same on every machine and Python.
    """
    digest = hashlib.sha256(f"navopt-study/{scenario}/{algorithm}/{int(run)}".encode()).digest()
    return int.from_bytes(digest[:4], "big") & 0x7FFFFFFF


def scenario_hash(scenario: Scenario) -> str:
    """SHA-256 of the scenario's canonical JSON (`Scenario.to_dict()`, sorted keys)."""
    return hashlib.sha256(canonical_json(scenario.to_dict()).encode()).hexdigest()


def canonical_json(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


@dataclass(frozen=True)
class RunKey:
    """The identity of one run of a study."""

    scenario: str
    algorithm: str
    run: int

    @property
    def seed(self) -> int:
        return run_seed(self.scenario, self.algorithm, self.run)


@dataclass(frozen=True)
class StudyDefinition:
    """What a study computes. Everything but `runs` must match for a store to be resumed;
    `runs` may grow (a store is never shrunk: asking for fewer runs than it records completes
    the recorded number).

    A study runs algorithms (field tuners, `navopt.solve`) and planners (`navopt.planners.plan`)
    under one namespace of names: a name is one or the other, never both."""

    scenarios: tuple[Scenario, ...]
    algorithms: tuple[str, ...]
    runs: int
    options: dict[str, dict[str, Any]]  # per algorithm, every algorithm present
    stop: StopRule = PAPER_STOP  # every algorithm run's
    navopt_version: str = __version__
    # per planner, every planner present: {"options": {...}, "budget": Budget.to_dict(),
    # "clearance": c, "simplify": bool}
    planners: dict[str, dict[str, Any]] = field(default_factory=dict)
    # per scenario name, a map-level tuning problem over that map instead of the scenario's own
    # query: {"kind": "map-tuning", "training": queries, "heldout": queries} (navopt.bench)
    problems: dict[str, dict[str, Any]] = field(default_factory=dict)
    # multi-objective algorithms allowed (navopt.bench): their runs store the anytime hypervolume
    multi_objective: bool = False

    @classmethod
    def build(
        cls,
        scenarios: Iterable[Scenario | str | os.PathLike],
        algorithms: Iterable[str],
        runs: int,
        *,
        options: Mapping[str, Mapping[str, Any]] | None = None,
        stop: StopRule = PAPER_STOP,
        planners: Iterable[str] = (),
        planner_options: Mapping[str, Mapping[str, Any]] | None = None,
        budget: Any = None,
        clearance: float = 0.0,
        simplify: bool = False,
        problems: Mapping[str, Mapping[str, Any]] | None = None,
        multi_objective: bool = False,
    ) -> StudyDefinition:
        """Check and normalise a study's inputs (scenario files are loaded here)."""
        loaded = tuple(s if isinstance(s, Scenario) else Scenario.load(s) for s in scenarios)
        if not loaded:
            raise StudyError("a study needs at least one scenario")
        names = [s.name for s in loaded]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise StudyError(
                f"scenario names must be unique within a study (seeds derive from them): "
                f"{', '.join(dupes)} given twice"
            )
        algos = tuple(dict.fromkeys(algorithms))
        plans = tuple(dict.fromkeys(planners))
        if not algos and not plans:
            raise StudyError("a study needs at least one algorithm or planner")
        both = sorted(set(algos) & set(plans))
        if both:
            raise StudyError(
                f"{', '.join(both)} given as both an algorithm and a planner (the store keys "
                "runs by name)"
            )
        _require_positive("runs", runs)
        if not isinstance(stop, StopRule):
            raise StudyError(f"stop must be a navopt StopRule, got {stop!r}")
        if stop.max_evals is not None:
            _require_positive("max_evals", stop.max_evals)
        _require_positive("stall_generations", stop.stall_generations)
        _require_positive("max_generations", stop.max_generations)
        if (
            isinstance(clearance, bool)
            or not isinstance(clearance, (int, float))
            or not math.isfinite(clearance)
            or clearance < 0
        ):
            raise StudyError(f"clearance must be a finite number >= 0, got {clearance!r}")
        plan_options = _per_name(planner_options, plans, "planner")
        if plans:
            budget = _budget(budget)
        elif budget is not None:
            raise StudyError("a budget is for planners; the study runs none")
        problems = {name: json.loads(canonical_json(p)) for name, p in (problems or {}).items()}
        if unknown := sorted(set(problems) - set(names)):
            raise StudyError(f"problems given for {', '.join(unknown)}: not scenarios of the study")
        if problems and plans:
            raise StudyError("planners do not run map-level tuning problems")
        return cls(
            scenarios=loaded,
            algorithms=algos,
            runs=runs,
            options=_per_name(options, algos, "algorithm"),
            stop=StopRule(**{**stop.to_dict(), "stall_tolerance": float(stop.stall_tolerance)}),
            planners={
                name: {
                    "options": plan_options[name],
                    "budget": budget,
                    "clearance": float(clearance),
                    "simplify": bool(simplify),
                }
                for name in plans
            },
            problems=problems,
            multi_objective=bool(multi_objective),
        )

    @property
    def names(self) -> tuple[str, ...]:
        """The algorithms, then the planners: the values of the store's algorithm column."""
        return (*self.algorithms, *self.planners)

    def kind(self, name: str) -> str:
        """ "algorithm" or "planner"."""
        return "planner" if name in self.planners else "algorithm"

    def keys(self) -> list[RunKey]:
        """Every run, scenario-major then algorithm (planners last) then run index."""
        return [
            RunKey(s.name, a, r)
            for s in self.scenarios
            for a in self.names
            for r in range(self.runs)
        ]

    def scenario(self, name: str) -> Scenario:
        return next(s for s in self.scenarios if s.name == name)

    def validate_plugins(self) -> None:
        """Load every algorithm and planner and build it with its options, as a worker will
        (raises PluginError, which the CLI reports with exit status 2)."""
        for algo in self.algorithms:
            plugin = load_plugin(algo)
            if plugin.multi_objective and self.problems:
                raise PluginError(
                    f"algorithm {algo!r} is multi-objective; map-level tuning problems are run "
                    "single-objective only"
                )
            if plugin.multi_objective and not self.multi_objective:
                raise PluginError(
                    f"algorithm {algo!r} is multi-objective; a study compares single-objective "
                    "fitness (use navopt.pareto for Pareto studies)"
                )
            plugin.build(self.options[algo])
        for name, spec in self.planners.items():
            load_plugin(name, PLANNERS).build(spec["options"])


# Budget.to_dict's forms: iterations (with the default's doubling cap) or seconds
STORED_BUDGET_KEYS = ({"iterations"}, {"iterations", "until_solution"}, {"seconds"})


def _budget(budget) -> dict[str, Any]:
    """A planner budget (None: the default, a Budget, its to_dict(), or `navopt plan --budget`
    text such as "2000" or "1.5s") as Budget.to_dict(), the form the store keeps."""
    from navopt.planners import Budget, PlannerError  # only studies with planners need it

    try:
        if budget is None or isinstance(budget, Budget):
            return (budget or Budget.default()).to_dict()
        if isinstance(budget, str):
            return Budget.parse(budget).to_dict()
        if isinstance(budget, Mapping) and set(budget) in STORED_BUDGET_KEYS:
            return Budget.from_dict(budget).to_dict()
    except (PlannerError, TypeError) as exc:
        raise StudyError(f"planners' budget: {exc}") from None
    raise StudyError(
        f"planners' budget: give iterations (e.g. 2000) or seconds (e.g. 1.5s), got {budget!r}"
    )


def _per_name(options, names, kind: str) -> dict[str, dict[str, Any]]:
    """Each of `names`' options: those given for ALL merged with its own."""
    options = dict(options or {})
    unknown = sorted(set(options) - set(names) - {ALL})
    if unknown:
        raise StudyError(
            f"options given for {', '.join(map(repr, unknown))}, which the study does not run "
            f"({kind}s: {', '.join(names) or 'none'}; use {ALL!r} for options of every {kind})"
        )
    out = {}
    for name in names:
        merged = {**options.get(ALL, {}), **options.get(name, {})}
        try:
            out[name] = json.loads(canonical_json(merged))
        except (TypeError, ValueError) as exc:
            raise StudyError(f"options of {name!r} must be JSON data: {exc}") from None
    return out
