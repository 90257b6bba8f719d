"""Issue 19 §7: one tuning per map against per-query tuning, the defaults and OMPL's planners, on
held-out queries.

    python benchmarks/map_queries.py --out mq                      # every map, 200 queries each
    python benchmarks/map_queries.py --out mq --maps env1,maze --queries 20 --subsample 5
    python benchmarks/map_queries.py --out mq --maps none --map Paris_1_256.map

Maps: env1-env3 (scenarios/, the paper model), the seven kinds of benchmarks/real_maps.py (its
map builders and its seed-0 draw, imported in the guided model), and each `--map FILE` (any map
navopt imports, imported like real_maps.py's `--map`). Per map, `--queries` held-out queries and
`--train` training queries come from `navopt.tuning.draw_split(scenario, train, queries, seed)`
(independent streams; no held-out query is a training one). Every method answers the same
held-out queries:

- per-query solve: `navopt.solve(scenario.with_query(s, g), ALGO, seed=k)` with the paper's stop
  rule, on the first `--subsample` held-out queries only (a solve takes seconds);
- tuned: `navopt.tuning.tune` on the training queries (ALGO, the seed), then one
  `TunedMap.go` per query; one-off cost: the tuning's setup (the training queries' optima and
  guides) and optimisation, up to its last generation;
- defaults: the same `go` with `navopt.params.DEFAULT_PARAMS` clipped into the map's parameter
  bounds (what the `default` algorithm evaluates), no tuning;
- PRM*: one `navopt.planners.ompl.Roadmap` grown for `--roadmap-budget` iterations from the
  scenario's own start and goal (one-off cost: its wall time), then `Roadmap.query` per query;
- BIT* and RRT-Connect: `navopt.planners.plan(case, name, seed=k)` per query with
  `--planner-budget` iterations each (default: navopt's default budget, 2,000 iterations
  doubled while the planner has no path, up to the planner's cap).

The planners plan at clearance 0. Every path is judged by `navopt.evaluation.judge.judge` on the
query's own scenario. A query succeeds when its path reaches the goal collision-free; success is
counted over all the method's queries (a failure counts). Ratios (to the optimum at the path's own
clearance, and at clearance 0), the largest turn and d_min are over the successes: median and
worst (for d_min the least). Query latency is over all queries, in a warm process (the fields
bound to the map first, the planners after one untimed query): for the fields `go`'s `time_s`
(the copy of the map with the new start and goal, the model's per-goal precomputation, the
navigation, the measuring; not the judge), for a per-query solve the per-goal precomputation
plus the optimisation (`SolveResult.time_s`), for the planners their own `time_s` (PRM*: the
`Roadmap.query` call).

Resumable: each map's figures go to OUT/<map>.json after each method (atomic writes), and a run
skips the methods a file with the same settings already holds. OUT/table.md is the table of the
maps of this run.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from navopt import limits
from navopt.algorithms.termination import PAPER_STOP, StopRule
from navopt.evaluation.judge import judge
from navopt.files import write_json, write_text
from navopt.params import DEFAULT_PARAMS, FieldParams
from navopt.planners import Budget, plan
from navopt.planners.ompl import Roadmap
from navopt.scenario import Scenario
from navopt.solver import solve
from navopt.tuning import TunedField, TuningError, draw_split, fingerprint, tune

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import real_maps  # noqa: E402  (beside this script)

ROOT = pathlib.Path(__file__).resolve().parents[1]
ENVS = ("env1", "env2", "env3")
MAPS = ENVS + real_maps.ORDER
METHODS = ("per-query solve", "tuned", "defaults", "PRM* (one roadmap)", "BIT*", "RRT-Connect")
PLANNERS = {"BIT*": "ompl-bitstar", "RRT-Connect": "ompl-rrtconnect"}


@dataclass(frozen=True)
class Settings:
    """What a map's figures depend on; a stored file with other settings is measured again."""

    queries: int = 200
    train: int = 50
    subsample: int = 20
    seed: int = 0
    algo: str = "hgsa"
    stop: dict = field(default_factory=PAPER_STOP.to_dict)
    planner_budget: int | None = None  # None: navopt's default (Budget.default)
    roadmap_budget: int = 2000

    @property
    def stop_rule(self) -> StopRule:
        return StopRule(**self.stop)


def _record(doc: dict, latency_s: float) -> dict:
    """A query's figures from a solve-style result (`reached`, `collision`, `metrics`, the
    ratios), with its latency."""
    arrived = bool(doc["reached"] and not doc["collision"])
    return {
        "arrived": arrived,
        "ratio": doc["length_ratio_same_clearance"] if arrived else None,
        "ratio0": doc["length_ratio"] if arrived else None,
        "turn_deg": math.degrees(doc["metrics"]["max_turn"]),
        "d_min": doc["metrics"]["d_min"],
        "latency_s": latency_s,
    }


def defaults_field(scenario: Scenario) -> TunedField:
    """The untuned field: DEFAULT_PARAMS clipped into the map's bounds, as `default` evaluates,
    answering queries on the model's query options as a tuned field does (its guide's grid)."""
    row = np.clip(DEFAULT_PARAMS.to_array(), scenario.lower, scenario.upper)
    return TunedField(params=FieldParams.from_array(row), model=scenario.model,
                      fingerprint=fingerprint(scenario), scenario=scenario.name,
                      model_options=scenario.field_model.query_options,
                      algorithm="default")  # fmt: skip


def _answers(scenario: Scenario, tuned: TunedField, heldout) -> list[dict]:
    bound = tuned.on(scenario)  # untimed: the map's own work and the kernels' first load
    return [_record(r, r["time_s"]) for r in bound.go_many(heldout, scenario.source)]


def run_tuned(scenario, settings, train, heldout) -> dict:
    """One-off cost: from the call of `tune` to its last generation, so the setup (each
    training query's optimum and per-goal precomputation) and the optimisation, not the judging
    of the training answers after it (`Tuning.time_s`, the optimisation alone, is kept too)."""
    generations = []
    began = time.perf_counter()
    tuning = tune(scenario, train, settings.algo, seed=settings.seed, stop=settings.stop_rule,
                  progress=lambda _: generations.append(time.perf_counter()))  # fmt: skip
    return {
        "records": _answers(scenario, tuning.field, heldout),
        "one_off_s": generations[-1] - began,
        "optimisation_s": tuning.time_s,
        "params": tuning.field.params.to_dict(),
        "evaluations": tuning.field.evaluations,
        "model_options": tuning.field.model_options,
        "attempts": tuning.field.attempts,
    }


def run_defaults(scenario, settings, train, heldout) -> dict:
    return {"records": _answers(scenario, defaults_field(scenario), heldout)}


def run_solves(scenario, settings, train, heldout) -> dict:
    records = []
    for k, (start, goal) in enumerate(heldout[: settings.subsample]):
        case = scenario.with_query(start, goal)
        began = time.perf_counter()
        case.precomputed  # noqa: B018  (the per-goal precomputation, timed here)
        prepared = time.perf_counter() - began
        result = solve(case, settings.algo, seed=k, stop=settings.stop_rule)
        records.append(_record(result.to_dict(), prepared + result.time_s))
    return {"records": records}


def run_roadmap(scenario, settings, train, heldout) -> dict:
    began = time.perf_counter()
    roadmap = Roadmap(scenario, seed=settings.seed, budget=Budget(settings.roadmap_budget))
    built = time.perf_counter() - began
    roadmap.query(*train[0])  # untimed warm-up
    records = []
    for start, goal in heldout:
        began = time.perf_counter()
        answer = roadmap.query(start, goal)
        latency = time.perf_counter() - began
        verdict = judge(scenario.with_query(start, goal), answer.points)
        doc = {"reached": verdict.reached, "collision": verdict.collision,
               "metrics": verdict.metrics, **verdict.reference}  # fmt: skip
        records.append(_record(doc, latency))
    return {"records": records, "one_off_s": built, "vertices": roadmap.vertices}


def run_planner(name: str):
    def run(scenario, settings, train, heldout) -> dict:
        budget = (
            Budget.default() if settings.planner_budget is None else Budget(settings.planner_budget)
        )
        plan(scenario.with_query(*train[0]), name, seed=settings.seed, budget=budget)  # warm
        records = []
        for k, (start, goal) in enumerate(heldout):
            result = plan(scenario.with_query(start, goal), name, seed=k, budget=budget)
            records.append(_record(result.to_dict(), result.time_s))
        return {"records": records}

    return run


RUNS = {
    "per-query solve": run_solves,
    "tuned": run_tuned,
    "defaults": run_defaults,
    "PRM* (one roadmap)": run_roadmap,
    **{label: run_planner(name) for label, name in PLANNERS.items()},
}


def measure_map(name: str, scenario: Scenario, settings: Settings, out: pathlib.Path,
                methods=METHODS) -> dict:  # fmt: skip
    """The figures of `methods` on one map, kept in OUT/<name>.json after each method; the
    methods a file of the same settings holds are not run again."""
    path = out / f"{name}.json"
    stored = limits.load_json(path, ValueError) if path.exists() else {}
    done = stored if stored.get("settings") == asdict(settings) else {}
    doc = {"map": name, "settings": asdict(settings), "methods": done.get("methods", {})}
    train, heldout = draw_split(scenario, settings.train, settings.queries, settings.seed)
    for method in methods:
        if method in doc["methods"]:
            continue
        print(f"{name}: {method} ...", file=sys.stderr, flush=True)
        began = time.perf_counter()
        doc["methods"][method] = RUNS[method](scenario, settings, train, heldout)
        print(f"{name}: {method} done in {time.perf_counter() - began:.0f} s", file=sys.stderr)
        write_json(path, doc)
    return doc


def figures(entry: dict) -> dict:
    """One method's row: success over all its queries; ratios, turn and d_min over the
    successes; latency over all."""
    records = entry["records"]
    arrived = [r for r in records if r["arrived"]]

    def spread(key, worst=max):
        values = [r[key] for r in arrived if r[key] is not None]
        return (float(np.median(values)), float(worst(values))) if values else None

    latency = np.array([r["latency_s"] for r in records])
    return {
        "queries": len(records),
        "success": len(arrived),
        "ratio": spread("ratio"),
        "ratio0": spread("ratio0"),
        "turn_deg": spread("turn_deg"),
        "d_min": spread("d_min", min),
        "latency_ms": (1e3 * float(np.median(latency)), 1e3 * float(np.percentile(latency, 95))),
        "one_off_s": entry.get("one_off_s"),
    }


HEADER = (
    "| map | method | success | ratio, equal clearance: median, worst | ratio at clearance 0: "
    "median, worst | largest turn ° : median, worst | d_min: median, least | query ms: median, "
    "p95 | one-off s |\n|---|---|---:|---:|---:|---:|---:|---:|---:|"
)


def _pair(values, spec: str) -> str:
    return "–" if values is None else f"{values[0]:{spec}}, {values[1]:{spec}}"


def table_rows(doc: dict) -> list[str]:
    rows = []
    for method in METHODS:
        if method not in doc["methods"]:
            continue
        f = figures(doc["methods"][method])
        label = method
        if method == "per-query solve":
            label += f" (first {f['queries']} of {doc['settings']['queries']})"
        one_off = "–" if f["one_off_s"] is None else f"{f['one_off_s']:.1f}"
        rows.append(
            f"| {doc['map']} | {label} | {f['success']}/{f['queries']} "
            f"({100 * f['success'] / f['queries']:.0f} %) | {_pair(f['ratio'], '.3f')} | "
            f"{_pair(f['ratio0'], '.3f')} | {_pair(f['turn_deg'], '.0f')} | "
            f"{_pair(f['d_min'], '.3f')} | {_pair(f['latency_ms'], '.1f')} | {one_off} |"
        )
    return rows


def scenarios(names, files, seed: int, directory: pathlib.Path) -> dict[str, Scenario]:
    """The maps by name: env1-env3 from scenarios/, real_maps.py's kinds from its draw of
    `seed` (the first pair's import), each file in `files` imported like real_maps.py's --map."""
    out = {n: Scenario.load(ROOT / "scenarios" / f"{n}.json") for n in names if n in ENVS}
    kinds = [n for n in names if n in real_maps.ORDER]
    if kinds:
        for kind, _, imported in real_maps.drawn(directory, seed, kinds, 1):
            out[kind] = Scenario.from_dict(imported[0], source=kind)
    for path in files:
        imported = real_maps.pairs(path, 1, np.random.default_rng(seed), None)
        out[path.stem] = Scenario.from_dict(imported[0], source=path.name)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, required=True, help="folder of the figures")
    parser.add_argument("--maps", default=",".join(MAPS), help="comma-separated, or none")
    parser.add_argument("--map", type=pathlib.Path, action="append", default=[],
                        help="a map file too (repeatable)")  # fmt: skip
    parser.add_argument("--queries", type=int, default=Settings.queries, help="held-out queries")
    parser.add_argument("--train", type=int, default=Settings.train, help="training queries")
    parser.add_argument("--subsample", type=int, default=Settings.subsample,
                        help="held-out queries answered by a per-query solve")  # fmt: skip
    parser.add_argument("--seed", type=int, default=Settings.seed)
    parser.add_argument("--algo", default=Settings.algo)
    parser.add_argument("--planner-budget", type=int, default=Settings.planner_budget,
                        help="iterations, exactly (default: navopt's default budget)")  # fmt: skip
    parser.add_argument("--roadmap-budget", type=int, default=Settings.roadmap_budget)
    parser.add_argument("--methods", default=",".join(METHODS), help="comma-separated")
    args = parser.parse_args()
    names = [] if args.maps == "none" else args.maps.split(",")
    unknown = sorted(set(names) - set(MAPS))
    methods = args.methods.split(",")
    if unknown or set(methods) - set(METHODS):
        parser.error(f"unknown maps or methods: {unknown or sorted(set(methods) - set(METHODS))}")
    settings = Settings(args.queries, args.train, args.subsample, args.seed, args.algo,
                        planner_budget=args.planner_budget,
                        roadmap_budget=args.roadmap_budget)  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, scenario in scenarios(names, args.map, args.seed, pathlib.Path(tmp)).items():
            try:
                rows += table_rows(measure_map(name, scenario, settings, args.out, methods))
            except TuningError as exc:  # no room for the queries: the other maps still run
                print(f"{name}: skipped: {exc}", file=sys.stderr)
    text = f"{HEADER}\n" + "\n".join(rows) + "\n"
    write_text(args.out / "table.md", text)
    print(text)


if __name__ == "__main__":
    main()
