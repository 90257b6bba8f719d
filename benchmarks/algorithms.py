"""Framework overhead of every algorithm plugin: how much of a solve is spent outside the
navigation and the metrics.

For each algorithm (the built-ins ga, sa, hgsa, nsga2 and, if installed, navopt-extras' de,
cmaes, pso) one solve on one scenario with a fixed seed, repeated; the fastest repeat is
reported (every repeat does the same work, the seed fixes it). Time spent inside
`navopt.evaluation.problem.evaluate` (navigate, measure, score a batch) is measured by wrapping it
with a
timer; everything else in the wall time of `navopt.solve` is framework overhead: the
algorithm's own operators, pymoo's Population/Individual bookkeeping, the termination, the
callback. The project's target is overhead below the navigation time at population 50, i.e. an
overhead share below 50 %. The "navopt %" column is the part of it spent in navopt's own
per-generation code (StallTermination.update and solve's history callback); the rest belongs to
the algorithm and pymoo.

    python benchmarks/algorithms.py [--scenario scenarios/env2.json] [--seed 0] [--repeats 3]

Run it on a quiet machine, and compare NUMBA_NUM_THREADS=1 with the default: the kernels' own
threads make the navigation faster when cores are free and much slower when they are not, which
moves the overhead share either way.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numba

import navopt
import navopt.evaluation.problem
import navopt.solver
from navopt.algorithms.termination import StallTermination, StopRule
from navopt.registry import find_plugins

REPO = Path(__file__).resolve().parents[1]
ALGORITHMS = ("ga", "sa", "hgsa", "nsga2", "de", "cmaes", "pso")


class Stopwatch:
    """Accumulates the wall time spent in some attributes (functions or methods) while installed."""

    def __init__(self, *targets):
        self.targets = [(owner, name, getattr(owner, name)) for owner, name in targets]
        self.seconds = 0.0

    def _timed(self, original):
        def timed(*args, **kwargs):
            started = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - started

        return timed

    def __enter__(self):
        for owner, name, original in self.targets:
            setattr(owner, name, self._timed(original))
        return self

    def __exit__(self, *exc):
        for owner, name, original in self.targets:
            setattr(owner, name, original)


SOLVE = navopt.solver


def measure(scenario, algo: str, seed: int, repeats: int, options: dict) -> dict:
    best = None
    for _ in range(repeats):
        # navigation + metrics + fitness, as called by the problem and by solve
        nav = Stopwatch((navopt.evaluation.problem, "evaluate"), (SOLVE, "evaluate"))
        # navopt's own per-generation framework: the stop criterion and the history callback
        framework = Stopwatch((StallTermination, "update"), (SOLVE._History, "notify"))
        with nav, framework:
            started = time.perf_counter()
            result = navopt.solve(scenario, algo, seed=seed, options=options)
            wall = time.perf_counter() - started
        row = {
            "algo": algo,
            "evals": result.evaluations,
            "gens": result.generations,
            "wall": wall,
            "nav": nav.seconds,
            "navopt": framework.seconds,
            "fitness": result.fitness,
        }
        if best is None or wall < best["wall"]:
            best = row
    best["overhead"] = best["wall"] - best["nav"]
    best["share"] = best["overhead"] / best["wall"]
    best["navopt_share"] = best["navopt"] / best["wall"]
    best["evals_per_s"] = best["evals"] / best["wall"]
    best["overhead_per_gen_ms"] = 1e3 * best["overhead"] / best["gens"]
    return best


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(REPO / "scenarios" / "env2.json"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--pop-size", type=int, default=50)
    parser.add_argument("--algos", nargs="*", default=None)
    args = parser.parse_args(argv)

    scenario = navopt.Scenario.load(args.scenario)
    installed = find_plugins()
    algos = args.algos or [a for a in ALGORITHMS if a in installed]
    # Warm up: compile the kernels and import every plugin before timing anything.
    for algo in algos:
        navopt.solve(scenario, algo, seed=args.seed, stop=StopRule(max_evals=100))

    print(
        f"{scenario.name}, seed {args.seed}, population {args.pop_size}, "
        f"best of {args.repeats} repeats, {numba.get_num_threads()} numba thread(s)"
    )
    header = (
        f"{'algo':<6} {'evals':>6} {'gens':>5} {'wall s':>7} {'nav s':>7} {'other s':>7} "
        f"{'other %':>7} {'navopt %':>8} {'other/gen ms':>12} {'evals/s':>8} {'fitness':>8}"
    )
    print(header)
    print("-" * len(header))
    for algo in algos:
        r = measure(scenario, algo, args.seed, args.repeats, {"pop_size": args.pop_size})
        print(
            f"{r['algo']:<6} {r['evals']:>6} {r['gens']:>5} {r['wall']:>7.3f} {r['nav']:>7.3f} "
            f"{r['overhead']:>7.3f} {100 * r['share']:>6.1f}% {100 * r['navopt_share']:>7.1f}% "
            f"{r['overhead_per_gen_ms']:>12.2f} "
            f"{r['evals_per_s']:>8.0f} {r['fitness']:>8.3f}"
        )
    print(
        "nav = inside navopt.evaluation.problem.evaluate (navigation + metrics + fitness); "
        "other = the rest of navopt.solve; navopt % = the part of other in navopt's "
        "termination and history callback"
    )


if __name__ == "__main__":
    main()
