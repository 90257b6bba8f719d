"""A tuned field: parameters tuned once for a map (navopt.tuning.problem), kept in a file with
what they were tuned on and how they did, and applied to any new start and goal on that map.

The file is refused for another map: it holds a fingerprint of the geometry (`fingerprint`),
and applying it to a scenario with another fingerprint raises TuningError. It holds no timings,
so the same scenario, queries, algorithm, options and seed give the same file to the bit; the
latencies of a run are returned beside it (`Tuning.latency`), since they belong to the machine.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from navopt import kernel_cache, limits
from navopt.algorithms.termination import PAPER_STOP, StopRule
from navopt.evaluation.judge import judge
from navopt.evaluation.metrics import measure, weighted_fitness
from navopt.evaluation.navigator import PathBatch, navigate
from navopt.evaluation.problem import OBJECTIVE_NAMES
from navopt.files import write_json
from navopt.geometry.optimum import not_compared
from navopt.params import FieldParams
from navopt.scenario import Scenario
from navopt.solver import Progress, optimise
from navopt.tuning.errors import TuningError
from navopt.tuning.problem import MapTuningProblem
from navopt.tuning.queries import FreeSpace
from navopt.version import __version__

KIND = "navopt-tuned-field"
# What a tuned field depends on besides its parameters: not the start and goal, which vary.
GEOMETRY_KEYS = ("bounds", "obstacles", "model", "tolerance", "max_steps", "weights", "escape")


def fingerprint(scenario: Scenario) -> str:
    """SHA-256 of the scenario's canonical geometry JSON (GEOMETRY_KEYS of `Scenario.to_dict`,
    and the robot's radius where it has one; sorted keys, no spaces): equal for two files of one
    map whatever their start and goal."""
    data = {**scenario.to_dict(), "model": scenario.model}
    keys = (*GEOMETRY_KEYS, *(["robot_radius"] if "robot_radius" in data else []))
    canonical = json.dumps({k: data[k] for k in keys}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class TunedField:
    """Parameters tuned for one map, and the record of their tuning (the file's contents)."""

    params: FieldParams
    model: str
    fingerprint: str
    scenario: str  # the map's name
    model_options: dict[str, Any] = field(default_factory=dict)  # the model's, for queries
    algorithm: str = "?"
    seed: int | None = None
    options: dict[str, Any] = field(default_factory=dict)
    stop: dict[str, Any] = field(default_factory=dict)
    evaluations: int = 0
    generations: int = 0
    stop_reason: str = ""
    training: list = field(default_factory=list)  # queries as [[sx, sy], [gx, gy]]
    heldout: list = field(default_factory=list)
    figures: dict[str, Any] = field(default_factory=dict)  # "training", "heldout": `judged`
    history: list[dict[str, float]] = field(default_factory=list)
    # Each tuning run's model options, evaluations and training success, in the order tried.
    attempts: list[dict[str, Any]] = field(default_factory=list)
    version: str = __version__
    source: str = "<tuned>"

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": KIND,
            "navopt_version": self.version,
            "scenario": self.scenario,
            "model": self.model,
            "model_options": self.model_options,
            "fingerprint": self.fingerprint,
            "params": self.params.to_dict(),
            "algorithm": self.algorithm,
            "seed": self.seed,
            "options": self.options,
            "stop": self.stop,
            "evaluations": self.evaluations,
            "generations": self.generations,
            "stop_reason": self.stop_reason,
            "queries": {"training": self.training, "heldout": self.heldout},
            "figures": self.figures,
            "history": self.history,
            "attempts": self.attempts,
        }

    def write(self, path: str | FilePath) -> None:
        """Write the file atomically (navopt.files)."""
        write_json(path, self.to_dict())

    def on(self, scenario: Scenario) -> TunedMap:
        """This field bound to `scenario` with its model options, ready for queries; raises
        TuningError naming this file if the scenario is another map (another fingerprint) or
        follows another model, ScenarioError naming it if that model refuses its options."""
        if self.model != scenario.model:
            raise TuningError(
                f"{self.source}: model: tuned for model {self.model!r}, but {scenario.source} "
                f"follows {scenario.model!r}"
            )
        if fingerprint(scenario) != self.fingerprint:
            raise TuningError(
                f"{self.source}: fingerprint: tuned for another geometry (map {self.scenario!r}, "
                f"model {self.model!r}), not that of {scenario.source} ({scenario.name!r}, "
                f"model {scenario.model!r})"
            )
        scenario = scenario.with_model_options(self.model_options, source=self.source)
        kernel_cache.start_numba()  # once a process, whatever runs first: nobody's time
        started = time.perf_counter()
        free = FreeSpace(scenario, 0.0)
        # The map's own precomputation (the guided model's grid) and the first load of the
        # kernels a query runs are the map's, not its first query's: one navigation, unjudged.
        _navigated(scenario, self)
        return TunedMap(self, scenario, free, time.perf_counter() - started)


@dataclass(frozen=True)
class TunedMap:
    """A tuned field on its map: answers queries without optimising. `setup_s` is the wall time
    binding took (`TunedField.on`): the free space, the model's map-level precomputation and
    the first load of the query's kernels."""

    tuned: TunedField
    scenario: Scenario
    free: FreeSpace
    setup_s: float = 0.0

    def go(self, start, goal, *, source: str = "query", reference: bool = True) -> dict[str, Any]:
        """The solve-style result (the keys of `navopt solve --out`) of one query; TuningError
        if the start or the goal is not in the free space, or the goal cannot be reached.
        `reference=False` spares the comparison with the optimum (`answer`)."""
        self.free.check(np.array([[start, goal]], dtype=float), source)
        return answer(self.scenario, self.tuned, start, goal, reference=reference)

    def go_many(
        self,
        queries,
        source: str,
        each: Callable[[dict[str, Any]], None] | None = None,
        *,
        reference: bool = True,
    ) -> list[dict[str, Any]]:
        """`go` for each of `queries` ((n, 2, 2)), all checked before the first is answered;
        `each` is given every answer as it comes (a long batch's output, streamed)."""
        queries = np.asarray(queries, dtype=float).reshape(-1, 2, 2)
        self.free.check(queries, source)
        results = []
        for s, g in queries:
            results.append(answer(self.scenario, self.tuned, s, g, reference=reference))
            if each is not None:
                each(results[-1])
        return results


def go(tuned: TunedField, scenario: Scenario, start, goal) -> dict[str, Any]:
    """One query answered with a tuned field (see `TunedMap.go`; bind it once with
    `tuned.on(scenario)` to answer many)."""
    return tuned.on(scenario).go(start, goal)


def answer(
    scenario: Scenario, tuned: TunedField, start, goal, *, reference: bool = True
) -> dict[str, Any]:
    """Navigate one query with the tuned parameters. `time_s` is the query's own time:
    everything from the copy of the map with this start and goal to the measured path, the
    model's per-goal precomputation (the guided model's guide) included; the comparison with
    the optimum (`judge`'s shortest paths) is not part of it, and with `reference=False` not
    made: on a large map it costs several times the answer (benchmarks/go_batch.py), and a
    robot on its map needs the path, not its grade. One row runs on the model's
    serial kernel (navopt.navigate): on a loaded machine the parallel batch kernel's thread
    pool made a query 70 times slower (15.7 ms against 0.22 ms on env2). Bound once to its map
    (`TunedField.on`), the field's map-level work is done before its first query."""
    kernel_cache.start_numba()  # not the query's time: once a process, whatever runs first
    started = time.perf_counter()
    case = scenario.with_query(start, goal)
    path, metrics, terms, fitness = _navigated(case, tuned)
    elapsed = time.perf_counter() - started
    verdict = judge(case, path.points, metrics=metrics, reference=reference)
    return {
        "navopt_version": __version__,
        "scenario": scenario.name,
        "algorithm": tuned.algorithm,
        "seed": tuned.seed,
        "options": tuned.options,
        "params": tuned.params.to_dict(),
        "fitness": fitness,
        "objectives": dict(zip(OBJECTIVE_NAMES, terms[0, :3].tolist(), strict=True)),
        "metrics": verdict.metrics,
        "reached": verdict.reached,
        "collision": verdict.collision,
        "stuck": path.stuck,
        "path": path.points.tolist(),
        "evaluations": 1,
        "generations": 0,
        "time_s": elapsed,
        "stop_reason": "tuned field",
        "history": [],
        **(verdict.reference or not_compared("not asked for")),
        "scenario_spec": case.to_dict(),
    }


def _navigated(case: Scenario, tuned: TunedField):
    """The query's path with the tuned parameters, its metrics, fitness terms and fitness."""
    path = navigate(case, tuned.params)  # the serial kernel: no thread pool for one row
    metrics = measure(case, path)
    one = PathBatch(path.points[None], np.array([path.steps]), np.array([path.reached]),
                    np.array([path.stuck_at]))  # fmt: skip
    row = tuned.params.to_array()[None]
    terms = case.field_model.fitness_terms(
        case, row, one, {name: np.array([value]) for name, value in metrics.items()}
    )
    return path, metrics, terms, float(weighted_fitness(terms, case.weights)[0])


def judged(results: list[dict[str, Any]]) -> dict[str, Any]:
    """The figures of answered queries: the share reached collision-free, and the median and the
    worst length ratio to the optimum at equal clearance and at clearance 0 over those."""
    arrived = [r for r in results if r["reached"] and not r["collision"]]
    out: dict[str, Any] = {"queries": len(results), "success": len(arrived) / len(results)}
    for key in ("length_ratio_same_clearance", "length_ratio"):
        ratios = [r[key] for r in arrived if r[key] is not None]
        out[key] = {
            "median": float(np.median(ratios)) if ratios else None,
            "worst": float(np.max(ratios)) if ratios else None,
        }
    out["arrived"] = [bool(r["reached"] and not r["collision"]) for r in results]
    return out


def latency(results: list[dict[str, Any]]) -> dict[str, float]:
    times = [r["time_s"] for r in results]
    return {"median_s": float(np.median(times)), "worst_s": float(np.max(times))}


@dataclass(frozen=True)
class Tuning:
    """`tune`'s outcome: the tuned field, and the timings that are not part of its file."""

    field: TunedField
    time_s: float  # the optimisation
    latency: dict[str, dict[str, float]]  # "training", "heldout": per-query time_s


def tune(
    scenario: Scenario,
    queries,
    algo: str,
    *,
    seed: int = 0,
    options: dict[str, Any] | None = None,
    stop: StopRule = PAPER_STOP,
    heldout=None,
    progress: Callable[[Progress], None] | None = None,
    model_options: dict[str, Any] | None = None,
) -> Tuning:
    """Tune the field of `scenario`'s map over `queries` ((n, 2, 2)) with the algorithm plugin
    `algo` (navopt.tuning.problem; a multi-objective plugin gets the multi-objective form), take
    the final optimum's row of least single objective, and judge it on the training queries and
    on `heldout` ones. The model's options start from its `query_options` where neither the
    scenario nor `model_options` set them (the guided model's coarser guide, for fast queries);
    where the tuned field leaves a training query unreached, the tuning runs again on the model's
    `finer` options, while there are finer ones the caller did not set and the last ones reached
    more training queries than the ones before, and keeps the first run of the best training
    success: the held-out queries never choose. Raises TuningError,
    ScenarioError or PluginError for bad input."""
    chosen = {**scenario.model_options, **(model_options or {})}
    own = {**scenario.field_model.query_options, **chosen}
    queries = np.asarray(queries, dtype=float).reshape(-1, 2, 2)
    heldout = (
        np.zeros((0, 2, 2)) if heldout is None else np.asarray(heldout, float).reshape(-1, 2, 2)
    )
    FreeSpace(scenario, 0.0).check(queries, f"{scenario.source}: training queries")
    if len(heldout):
        FreeSpace(scenario, 0.0).check(heldout, f"{scenario.source}: held-out queries")
    options = dict(options or {})
    runs = []
    while True:
        runs.append(_tuned_on(scenario.with_model_options(own), queries, algo, seed, options,
                              stop, progress))  # fmt: skip
        finer = scenario.field_model.finer(own)
        gained = len(runs) == 1 or runs[-1].success > runs[-2].success
        if (
            runs[-1].success == 1
            or not gained
            or finer is None
            or any(finer.get(key) != own.get(key) for key in chosen)
        ):
            break
        own = finer
    best = max(runs, key=lambda r: r.success)  # the first of the best
    on = best.scenario
    termination = best.run.termination
    tuned = TunedField(
        params=best.params,
        model=on.model,
        fingerprint=fingerprint(on),
        scenario=on.name,
        model_options=on.model_options,
        algorithm=algo,
        seed=seed,
        options=options,
        stop=stop.to_dict(),
        evaluations=best.run.evaluations,
        generations=termination.generations,
        stop_reason=termination.reason,
        training=queries.tolist(),
        heldout=heldout.tolist(),
        history=best.run.history,
        attempts=[
            {
                "model_options": r.scenario.model_options,
                "evaluations": r.run.evaluations,
                "training_success": r.success,
            }
            for r in runs
        ],
    )
    answers = {"training": best.training, "heldout": [answer(on, tuned, s, g) for s, g in heldout]}
    tuned = replace(tuned, figures={name: judged(rows) for name, rows in answers.items() if rows})
    timings = {name: latency(rows) for name, rows in answers.items() if rows}
    return Tuning(field=tuned, time_s=sum(r.run.time_s for r in runs), latency=timings)


@dataclass(frozen=True)
class _Run:
    """One tuning run on one set of model options, judged on its training queries."""

    scenario: Scenario
    run: Any  # navopt.solver.optimise's result
    params: FieldParams
    training: list[dict[str, Any]]

    @property
    def success(self) -> float:
        return judged(self.training)["success"]


def _tuned_on(scenario, queries, algo, seed, options, stop, progress) -> _Run:
    run = optimise(
        scenario,
        algo,
        seed=seed,
        options=options,
        stop=stop,
        progress=progress,
        problem=lambda multi: MapTuningProblem(scenario, queries, multi_objective=multi),
    )
    problem = run.algorithm.problem
    X = np.atleast_2d(run.algorithm.opt.get("X")).astype(float)
    params = FieldParams.from_array(X[int(np.argmin(problem.aggregate(problem.scores(X))))])
    draft = TunedField(params=params, model=scenario.model, fingerprint=fingerprint(scenario),
                       scenario=scenario.name, model_options=scenario.model_options)  # fmt: skip
    return _Run(scenario, run, params, [answer(scenario, draft, s, g) for s, g in queries])


def read_tuned(path: str | FilePath) -> TunedField:
    """A tuned-field file (`navopt tune --out`); raises TuningError naming the file and field."""
    source = str(path)
    data = limits.load_json(source, TuningError)
    if not isinstance(data, dict):
        raise TuningError(f"{source}: top level must be a JSON object")
    if data.get("kind") != KIND:
        raise TuningError(f"{source}: kind: must be {KIND!r} (a file of `navopt tune --out`)")
    for key in ("scenario", "model", "fingerprint"):
        if not isinstance(data.get(key), str):
            raise TuningError(f"{source}: {key}: missing or not a string")
    if "params" not in data:
        raise TuningError(f"{source}: params: missing")
    try:
        params = FieldParams.from_dict(data["params"])
    except ValueError as exc:
        raise TuningError(f"{source}: params: {exc}") from None
    queries = data.get("queries") if isinstance(data.get("queries"), dict) else {}
    model_options = data.get("model_options", {})
    if not isinstance(model_options, dict):
        raise TuningError(f"{source}: model_options: must be a JSON object")
    return TunedField(
        params=params,
        model=data["model"],
        fingerprint=data["fingerprint"],
        scenario=data["scenario"],
        model_options=model_options,
        algorithm=str(data.get("algorithm", "?")),
        seed=data.get("seed") if isinstance(data.get("seed"), int) else None,
        options=data.get("options") if isinstance(data.get("options"), dict) else {},
        stop=data.get("stop") if isinstance(data.get("stop"), dict) else {},
        evaluations=data.get("evaluations") if isinstance(data.get("evaluations"), int) else 0,
        generations=data.get("generations") if isinstance(data.get("generations"), int) else 0,
        stop_reason=str(data.get("stop_reason", "")),
        training=queries.get("training") or [],
        heldout=queries.get("heldout") or [],
        figures=data.get("figures") if isinstance(data.get("figures"), dict) else {},
        history=data.get("history") if isinstance(data.get("history"), list) else [],
        attempts=data.get("attempts") if isinstance(data.get("attempts"), list) else [],
        version=str(data.get("navopt_version", "?")),
        source=source,
    )
