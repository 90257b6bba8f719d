"""Solves of the guided scenarios (docs/model.md, "Why this guide"): GA, SA and HGSA on seeds 0-9.

    python benchmarks/guided_solves.py [--max-evals N] [SCENARIO.json ...]

Prints per scenario and algorithm how many runs reached the goal collision-free, and the median
and worst length ratio to the optimum at the path's own clearance (`length_ratio_same_clearance`
of the result; navopt.geometry.optimum.against_optimum), with the wall time of the ten runs.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from navopt import Scenario, solve
from navopt.algorithms.termination import StopRule

SCENARIOS = [Path("scenarios") / f"{n}.json" for n in ("trap_u_guided", "trap_wall_guided", "maze")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", type=Path, default=SCENARIOS)
    parser.add_argument("--max-evals", type=int, default=100)
    args = parser.parse_args()
    for path in args.scenarios:
        scenario = Scenario.load(path)
        for algo in ("ga", "sa", "hgsa"):
            began = time.perf_counter()
            results = [
                solve(scenario, algo, seed=s, stop=StopRule(max_evals=args.max_evals))
                for s in range(10)
            ]
            ok = sum(r.reached and not r.collision for r in results)
            ratios = [r.reference["length_ratio_same_clearance"] for r in results]
            ratios = np.array([np.nan if v is None else v for v in ratios])
            print(
                f"{scenario.name:17s} {algo:5s} ok {ok}/10   ratio at equal clearance "
                f"median {np.nanmedian(ratios):.3f} worst {np.nanmax(ratios):.3f}   "
                f"{time.perf_counter() - began:.1f} s",
                flush=True,
            )


if __name__ == "__main__":
    main()
