"""Issue 19 §1: a map-level tuning's evaluation, one compiled batch of queries × rows against
a batch per query (the loop it replaced), side by side in one process.

    python benchmarks/query_batch.py [--queries 20] [--repeat 5]

For env2 (paper model) and the maze (guided model, the 128-node guide of a tuning's queries
after every level is solved), populations of 1, 4 and 50 rows drawn uniformly in the bounds are
evaluated on the same queries by `[evaluate(case, X) for case in cases]` and by
`evaluate_queries(cases, X)` (the results are equal to the bit: tests/test_guide_queries.py).
Printed: the best of `--repeat` wall times of each, in ms, and their ratio. Populations of
fewer than PARALLEL_ROWS rows take a serial batch per query either way (measured beside another
process: 20 queries × 1 row on env2 took 7.2 ms in one parallel batch against 2.1 ms serially),
so those rows compare the same code.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from navopt import Scenario
from navopt.evaluation.problem import evaluate, evaluate_queries
from navopt.tuning.queries import draw_queries

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def best_of(repeat: int, run) -> float:
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        run()
        times.append(time.perf_counter() - started)
    return 1000 * min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--queries", type=int, default=20)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    print("scenario | rows | per query ms | one batch ms | ratio")
    for name in ("env2", "maze"):
        scenario = Scenario.load(SCENARIOS / f"{name}.json")
        if scenario.model != "paper":
            scenario = scenario.with_model_options({"cells": 128})
        cases = [scenario.with_query(s, g) for s, g in draw_queries(scenario, args.queries, 0)]
        rng = np.random.default_rng(0)
        for rows in (1, 4, 50):
            X = scenario.lower + rng.random((rows, 7)) * (scenario.upper - scenario.lower)
            evaluate_queries(cases, X)  # compile, and solve every guide the rows need
            for case in cases:
                case.precomputed.times if scenario.model != "paper" else None  # noqa: B018
            loop = best_of(args.repeat, lambda: [evaluate(case, X) for case in cases])  # noqa: B023
            batch = best_of(args.repeat, lambda: evaluate_queries(cases, X))  # noqa: B023
            print(f"{name} | {rows} | {loop:.1f} | {batch:.1f} | {loop / batch:.2f}", flush=True)


if __name__ == "__main__":
    main()
