"""Where navigating a batch over numba's threads starts to pay: the paper model's batch kernel
(`navopt.models.paper.navigate_many`, parallel) against the same rows one by one on the calling
thread (`navopt.models.base.row_by_row`), for batch sizes 1 to 64 on scenarios/env2.json.

    python benchmarks/small_batches.py [--rounds 7]

Prints, per batch size, the median and the best time per batch of each, and which is faster. The
median is the figure that matters beside another busy process: the parallel loop then waits for
the busy core. navopt.models.base.PARALLEL_ROWS is chosen from this table.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numba
import numpy as np

import navopt
from navopt.models.base import PARALLEL_ROWS, row_by_row
from navopt.models.paper import inputs, navigate_into, navigate_many

ENV2 = Path(__file__).resolve().parent.parent / "scenarios" / "env2.json"


def timed(fn, rounds: int, calls: int) -> tuple[float, float]:
    per = []
    for _ in range(rounds):
        started = time.perf_counter()
        for _ in range(calls):
            fn()
        per.append((time.perf_counter() - started) / calls)
    return float(np.median(per)), min(per)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    scenario = navopt.Scenario.load(ENV2)
    s = inputs(scenario, False)
    rng = np.random.default_rng(0)
    print(f"numba threads {numba.get_num_threads()}, load {os.getloadavg()[0]:.2f}, "
          f"PARALLEL_ROWS = {PARALLEL_ROWS}")  # fmt: skip
    print(f"{'rows':>5} {'threads: median':>16} {'best':>9} {'one thread: median':>19} {'best':>9}")
    for n in (1, 2, 4, 8, 16, 32, 64):
        X = np.ascontiguousarray(
            scenario.lower + rng.random((n, 7)) * (scenario.upper - scenario.lower)
        )
        navigate_many(X, s), row_by_row(navigate_into, scenario, X, s)  # warm: load the kernels
        calls = max(1, 200 // n)
        par = timed(lambda X=X: navigate_many(X, s), args.rounds, calls)
        ser = timed(lambda X=X: row_by_row(navigate_into, scenario, X, s), args.rounds, calls)
        faster = "threads" if par[0] < ser[0] else "one thread"
        print(f"{n:>5} {1e3 * par[0]:>13.3f} ms {1e3 * par[1]:>6.3f} ms "
              f"{1e3 * ser[0]:>16.3f} ms {1e3 * ser[1]:>6.3f} ms   {faster}")  # fmt: skip


if __name__ == "__main__":
    main()
