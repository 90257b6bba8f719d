"""What a query of `navopt go` costs beside its answer, with and without the comparison with the
optimum (`--no-reference`), beside OMPL's RRT-Connect on the same queries.

    python benchmarks/go_batch.py TUNED.json SCENARIO.json [--queries 20]

The queries are the tuned file's held-out ones (queries it was not tuned on), in one warm
process, bound once (`TunedField.on`, not counted), one query of warm-up first. Per query:
`answer` is the answer's own `time_s` (the path and its metrics); `go` the wall time of
`TunedMap.go` with the reference (two to four shortest-path searches, navopt.geometry.optimum)
and `go, no reference` without it, each building the query's guide (the guided model's cache
emptied before each); `json line` printing the result as `--json` does;
`rrt-connect` a plan of the same query (`navopt.plan`, seed 0, its `time_s`: planning only).
Printed: the median and the worst, in ms.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from navopt.files import json_line
from navopt.models import guided
from navopt.planners import plan
from navopt.scenario import Scenario
from navopt.tuning import read_tuned


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("tuned")
    parser.add_argument("scenario")
    parser.add_argument("--queries", type=int, default=20)
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    tuned = read_tuned(args.tuned)
    bound = tuned.on(Scenario.load(args.scenario))
    queries = [tuple(map(tuple, q)) for q in tuned.heldout[: args.queries + 1]]
    columns: dict[str, list[float]] = {
        "answer": [], "go": [], "go, no reference": [], "json line": [], "rrt-connect": [],
    }  # fmt: skip
    for k, (start, goal) in enumerate(queries):
        guided._build.cache_clear()  # the query's guide, for each call to build its own
        started = time.perf_counter()
        bound.go(start, goal, reference=False)
        bare_s = time.perf_counter() - started
        guided._build.cache_clear()
        started = time.perf_counter()
        judged = bound.go(start, goal)
        go_s = time.perf_counter() - started
        started = time.perf_counter()
        json_line(judged)
        line_s = time.perf_counter() - started
        planned = plan(bound.scenario.with_query(start, goal), "ompl-rrtconnect", seed=0)
        if k == 0:
            continue  # warm-up
        for name, value in zip(columns, (judged["time_s"], go_s, bare_s, line_s, planned.time_s),
                               strict=True):  # fmt: skip
            columns[name].append(1000 * value)
    print(f"{bound.scenario.name}: {len(queries) - 1} held-out queries, ms (median / worst)")
    for name, values in columns.items():
        print(f"  {name:>18}  {np.median(values):8.1f} / {np.max(values):8.1f}")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
