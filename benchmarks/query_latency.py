"""Issue 19 §5: how long a new query takes with a tuned field, by how the guide is solved,
beside BIT* on the same queries.

    python benchmarks/query_latency.py scenarios/maze.json MAP.json ... [--queries 30]

For each scenario (a map: its start and goal are replaced by queries drawn from the seed with
navopt.tuning.queries) and each query, in one warm process (two queries of warm-up first):

- `whole 512`: the guide as a population's evaluation solves it: six levels of T and the whole
  distance on 512 nodes along the longer side (what every query cost before the lazy guide);
- `lazy 512`, `lazy 256`, `lazy 128`: the query path of navopt.models.guided: one level of T
  for the row's D2 and the distance in a band near the goal, on 512, 256 or 128 nodes (the
  model option `cells`; map-level tuning uses 128 unless told);
- `bitstar`: OMPL's BIT* at navopt's default budget (navopt.plan; its planning time only).

A query's time is everything from the copy of the map with the new start and goal to the
measured path (navopt.tuning.tuned.answer's `time_s`): per-goal precomputation included, the
map's raster (cached per map) not. The field uses the documented default parameters clipped into
the map's bounds, since the latency hardly depends on them; success (reached collision-free) is
printed beside each, but a tuned field's success is `navopt tune`'s to measure. Printed per map:
edges, then median / p95 ms and success per column.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from navopt import FieldParams, Scenario
from navopt.evaluation.metrics import measure
from navopt.evaluation.navigator import navigate
from navopt.params import DEFAULT_PARAMS
from navopt.planners import plan
from navopt.tuning.queries import draw_queries

CHOICES = ("whole 512", "lazy 512", "lazy 256", "lazy 128")


def field_query(scenario: Scenario, params: FieldParams, start, goal, whole: bool):
    """(seconds, reached collision-free) of one query on the field."""
    started = time.perf_counter()
    case = scenario.with_query(start, goal)
    if whole:
        guide = case.precomputed
        guide.times, guide.distance  # noqa: B018 - solved as a population's evaluation does
    path = navigate(case, params)
    metrics = measure(case, path)
    elapsed = time.perf_counter() - started
    return elapsed, bool(path.reached and metrics["collisions"] == 0)


def planner_query(scenario: Scenario, start, goal, seed: int):
    result = plan(scenario.with_query(start, goal), "ompl-bitstar", seed=seed)
    return result.time_s, bool(result.reached and not result.collision)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenarios", nargs="+")
    parser.add_argument("--queries", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-planner", action="store_true", help="skip BIT*")
    args = parser.parse_args()
    columns = [*CHOICES, *([] if args.no_planner else ["bitstar"])]
    print("map | edges | " + " | ".join(f"{c} ms (median / p95), success" for c in columns))
    for file in args.scenarios:
        base = Scenario.load(file)
        params = FieldParams.from_array(np.clip(DEFAULT_PARAMS.to_array(), base.lower, base.upper))
        queries = draw_queries(base, args.queries + 2, seed=args.seed)
        cells = {"whole 512": 512, "lazy 512": 512, "lazy 256": 256, "lazy 128": 128}
        cells_row = []
        for column in columns:
            runs = []
            for k, (start, goal) in enumerate(queries):
                if column == "bitstar":
                    runs.append(planner_query(base, start, goal, seed=k))
                else:
                    scenario = base.with_model_options({"cells": cells[column]})
                    runs.append(field_query(scenario, params, start, goal, column == "whole 512"))
            times = 1000 * np.array([t for t, _ in runs[2:]])
            success = np.mean([ok for _, ok in runs[2:]])
            cells_row.append(
                f"{np.median(times):.1f} / {np.percentile(times, 95):.1f}, {success:.0%}"
            )
        print(f"{base.name} | {len(base.edges.segments)} | " + " | ".join(cells_row), flush=True)


if __name__ == "__main__":
    main()
