"""Pareto studies: NSGA-II on length, smoothness and safety, with reaching the goal and being
collision-free as constraints, and the hypervolume of the front it finds.

    result = run_pareto(scenario, seed=0)
    front_to_json(result)  # {"front": [...], "hypervolume": ..., ...}
    study = pareto_study(scenario, seeds=range(5))  # hypervolume mean/std, combined front

The run is `navopt.solver.optimise` (the same plugin loading, seeding and stop rule as
`navopt.solve`) on `NavigationProblem(scenario, multi_objective=True)`. The front is the
algorithm's final optimum, re-evaluated, restricted to feasible solutions (goal reached, no
collision) and to those no other feasible solution dominates.

Hypervolume. The objectives are divided by a fixed reference point per scenario and the
hypervolume of the front in the unit box is reported (pymoo.indicators.hv.HV with ref_point
(1, 1, 1)): the share of the box [0, ref] that the front dominates, in [0, 1]. The reference
point (`reference_point`) bounds every feasible solution of the scenario, so it does not depend
on what a run found and hypervolumes are comparable across seeds and algorithms:

- length f1 = steps·S_w ≤ max_steps · (upper bound of S_w),
- smoothness f2 = rd_back ≤ max_steps (it counts interior path points),
- safety f3 = 1/max(d_min, D_MIN_FLOOR) ≤ 1/D_MIN_FLOOR (= 100).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

import numpy as np
from pymoo.util.nds.non_dominated_sorting import find_non_dominated

from navopt.algorithms.termination import StopRule
from navopt.evaluation.problem import OBJECTIVE_NAMES
from navopt.params import FieldParams
from navopt.registry import PluginError, load_plugin
from navopt.scenario import Scenario
from navopt.solver import Progress, RunRecord, optimise
from navopt.study.hypervolume import normalised_hypervolume, reference_point

PARETO_STOP = StopRule(max_evals=10_000)  # a front needs a budget: NSGA-II rarely stalls


@dataclass(frozen=True)
class FrontPoint:
    """One solution of a front."""

    params: FieldParams
    objectives: dict[str, float]  # length, smoothness, safety
    reached: bool
    collision: bool
    path: np.ndarray = field(repr=False, compare=False)

    def to_dict(self, with_path: bool = False) -> dict[str, Any]:
        out = {
            "params": self.params.to_dict(),
            "objectives": dict(self.objectives),
            "reached": self.reached,
            "collision": self.collision,
        }
        if with_path:
            out["path"] = self.path.tolist()
        return out

    @property
    def vector(self) -> np.ndarray:
        return np.array([self.objectives[n] for n in OBJECTIVE_NAMES], dtype=float)


@dataclass(frozen=True)
class ParetoResult(RunRecord):
    front: tuple[FrontPoint, ...]  # feasible and non-dominated, sorted by length
    hypervolume: float  # normalised by `reference`, in [0, 1]
    reference: dict[str, float]  # the reference point, by objective

    @property
    def objectives(self) -> np.ndarray:
        """(n, 3) array of the front's objectives, columns in OBJECTIVE_NAMES order."""
        return _matrix(self.front)


@dataclass(frozen=True)
class ParetoStudy:
    scenario: str
    results: tuple[ParetoResult, ...]  # one per seed
    front: tuple[FrontPoint, ...]  # non-dominated over every seed's front
    hypervolume: float  # of the combined front
    reference: dict[str, float]

    @property
    def objectives(self) -> np.ndarray:
        """(n, 3) array of the combined front's objectives, columns in OBJECTIVE_NAMES order."""
        return _matrix(self.front)

    @property
    def hypervolumes(self) -> np.ndarray:
        return np.array([r.hypervolume for r in self.results])

    @property
    def hypervolume_mean(self) -> float:
        return float(self.hypervolumes.mean())

    @property
    def hypervolume_std(self) -> float:
        """Sample standard deviation over seeds (0 for a single seed)."""
        h = self.hypervolumes
        return float(h.std(ddof=1)) if len(h) > 1 else 0.0


# --------------------------------------------------------------------------------------------


def hypervolume(objectives, reference) -> float:
    """Hypervolume of `objectives` ((n, 3), minimised) divided by the box [0, reference]:
    the share of that box they dominate. 0 for an empty front."""
    return normalised_hypervolume(objectives, reference)


def non_dominated(objectives) -> np.ndarray:
    """Boolean mask of the rows of `objectives` ((n, m), minimised) that no other row
    dominates (a dominates b: a ≤ b everywhere and a < b somewhere). Equal rows are kept.
    pymoo's `find_non_dominated`, as a mask."""
    F = np.asarray(objectives, dtype=float)
    mask = np.zeros(len(F), dtype=bool)
    mask[find_non_dominated(F)] = True
    return mask


def _by_objective(values: np.ndarray) -> dict[str, float]:
    return dict(zip(OBJECTIVE_NAMES, values.tolist(), strict=True))


def _matrix(front: Iterable[FrontPoint]) -> np.ndarray:
    rows = [p.vector for p in front]
    return np.array(rows).reshape(-1, len(OBJECTIVE_NAMES))


def _reduce(points: list[FrontPoint]) -> tuple[FrontPoint, ...]:
    """Feasible, non-dominated, without repeated parameter sets, sorted by objectives."""
    points = [p for p in points if p.reached and not p.collision]
    unique: dict[tuple[float, ...], FrontPoint] = {}
    for p in points:
        unique.setdefault(tuple(p.params.to_array().tolist()), p)
    points = list(unique.values())
    keep = non_dominated(_matrix(points))
    points = [p for p, k in zip(points, keep, strict=True) if k]
    points.sort(key=lambda p: (tuple(p.vector), tuple(p.params.to_array())))
    return tuple(points)


def run_pareto(
    scenario: Scenario | str | FilePath,
    seed: int = 0,
    *,
    algo: str = "nsga2",
    pop_size: int = 100,
    stop: StopRule = PARETO_STOP,
    options: Mapping[str, Any] | None = None,
    progress: Callable[[Progress], None] | None = None,
) -> ParetoResult:
    """One multi-objective run of the plugin `algo` (default NSGA-II) on `scenario`.

    `pop_size` is passed to the plugin (with `options`, which win). Raises ScenarioError or
    PluginError (unknown algorithm, one that is not multi-objective, rejected options).
    """
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(scenario)
    if not load_plugin(algo).multi_objective:
        raise PluginError(f"algorithm {algo!r} is not multi-objective; a Pareto study needs one")
    run = optimise(
        scenario,
        algo,
        seed=seed,
        options={"pop_size": pop_size, **dict(options or {})},
        stop=stop,
        progress=progress,
    )
    X, ev = run.final()
    points = []
    for k in range(len(X)):
        params = FieldParams.from_array(X[k])
        points.append(
            FrontPoint(
                params=params,
                objectives=ev.objectives_of(k),
                reached=bool(ev.paths.reached[k]),
                collision=bool(ev.collision[k]),
                path=ev.path(k).points,
            )
        )
    front = _reduce(points)
    ref = reference_point(scenario)
    return ParetoResult(
        **run.record(),
        front=front,
        hypervolume=hypervolume(_matrix(front), ref),
        reference=_by_objective(ref),
    )


def front_to_json(result: ParetoResult | ParetoStudy, *, with_paths: bool = False) -> dict:
    """A JSON-ready dict: {"front": [{"params", "objectives", "reached", "collision"}, ...],
    "hypervolume": ...} plus the scenario, the reference point and, for a single run, its seed,
    algorithm and evaluations (for a study: the seeds and the hypervolume mean and std)."""
    out: dict[str, Any] = {
        "front": [p.to_dict(with_path=with_paths) for p in result.front],
        "hypervolume": result.hypervolume,
        "hypervolume_reference": result.reference,
        "scenario": result.scenario,
    }
    if isinstance(result, ParetoResult):
        out.update(result.record())
    else:
        out.update(
            seeds=[r.seed for r in result.results],
            hypervolumes=result.hypervolumes.tolist(),
            hypervolume_mean=result.hypervolume_mean,
            hypervolume_std=result.hypervolume_std,
        )
    return out


def front_from_json(data: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The front of a `front_to_json` document with params as FieldParams (for plotting)."""
    return [{**p, "params": FieldParams.from_dict(p["params"])} for p in data["front"]]


def pareto_study(
    scenario: Scenario | str | FilePath,
    seeds: Iterable[int],
    **kwargs,
) -> ParetoStudy:
    """`run_pareto` for every seed (keywords as run_pareto's): the hypervolume over seeds and
    the combined front, non-dominated over all seeds' fronts."""
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(scenario)
    seeds = list(dict.fromkeys(int(s) for s in seeds))
    if not seeds:
        raise ValueError("pareto_study needs at least one seed")
    results = tuple(run_pareto(scenario, seed, **kwargs) for seed in seeds)
    front = _reduce([p for r in results for p in r.front])
    ref = reference_point(scenario)
    return ParetoStudy(
        scenario=scenario.name,
        results=results,
        front=front,
        hypervolume=hypervolume(_matrix(front), ref),
        reference=_by_objective(ref),
    )


__all__ = [
    "FrontPoint",
    "ParetoResult",
    "ParetoStudy",
    "front_from_json",
    "front_to_json",
    "hypervolume",
    "non_dominated",
    "pareto_study",
    "reference_point",
    "run_pareto",
]
