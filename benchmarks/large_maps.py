"""Throughput on a large map: the generated 256 × 256 city (benchmarks/city.py, > 4,000 edges)
beside scenarios/env2.json (56 edges), in the same run, and the wall time of one HGSA solve on
the city.

    python benchmarks/large_maps.py [--city SCENARIO.json] [--quick] [--threads N] [--seed S]
                                    [--no-solve]

Without --city the city is generated (benchmarks/city.py, --seed) and imported in-process; with
it, a scenario written by `navopt import` is loaded instead (see benchmarks/README.md).

Prints, for each map: its size (edges, obstacles, holes, the spatial index's cells), then
navigations/s (`navopt.navigate_batch`), metric passes/s (`navopt.measure_batch` on those paths)
and evaluations/s (`navopt.evaluate`: navigation + metrics + fitness) at population 50, with
the mean steps a path takes; each map with its own model (env2: the paper's, the city: the
guided one its importer switches on). Then one HGSA solve on the city, `navopt.solve(city,
"hgsa", seed=S)` in its two parts, each timed: the optimisation (navopt.solver.optimise), then
the comparison of the best path with the reference optima (navopt.geometry.optimum.against_optimum).
Timing as in benchmarks/throughput.py: best of several rounds after a warm-up.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numba
import numpy as np

import navopt
from navopt.evaluation.metrics import measure_batch
from navopt.geometry.optimum import against_optimum
from navopt.solver import optimise

sys.path.insert(0, str(Path(__file__).resolve().parent))
from throughput import ENV2, draw_params, fmt_rate, load, rate  # noqa: E402


def describe(sc: navopt.Scenario) -> str:
    holes = sum(len(p.interiors) for p in sc.obstacles)
    per_obstacle = np.diff(sc.edges.offsets)
    index = getattr(sc, "edge_grid", None)  # absent before the index (see README)
    cells = f"{index.dims[0]}×{index.dims[1]} cells of {index.cell:.3g}" if index else "none"
    return (
        f"{sc.name}: {sc.edges.count:,} edges (largest obstacle {per_obstacle.max()}), "
        f"{len(sc.obstacles)} obstacles, {holes} holes, model {sc.model}, "
        f"max_steps {sc.max_steps}, index {cells}"
    )


def throughput(sc: navopt.Scenario, X: np.ndarray, min_time: float, rounds: int) -> dict:
    batch = navopt.navigate_batch(sc, X)
    return {
        "navigate": rate(lambda: navopt.navigate_batch(sc, X), len(X), min_time, rounds),
        "measure": rate(lambda: measure_batch(sc, batch), len(X), min_time, rounds),
        "evaluate": rate(lambda: navopt.evaluate(sc, X), len(X), min_time, rounds),
        "steps": float(batch.steps.mean()),
        "reached": float(batch.reached.mean()),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer and shorter timing rounds")
    parser.add_argument("--threads", type=int, default=None, help="numba threads (set_num_threads)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the city and the draws")
    parser.add_argument("--no-solve", action="store_true", help="skip the timed HGSA solve")
    parser.add_argument("--city", type=Path, help="the city as an imported scenario file")
    args = parser.parse_args(argv)
    if args.threads is not None:
        numba.set_num_threads(args.threads)
    min_time = 0.5 if args.quick else 2.0
    rounds = 5 if args.quick else 10

    t0 = time.perf_counter()
    if args.city:
        town = navopt.Scenario.load(args.city)
    else:
        import city  # imports navopt.importers, which older checkouts lack (see README)

        town = city.city_scenario(args.seed)
    imported = time.perf_counter() - t0
    env2 = navopt.Scenario.load(ENV2)
    print("navopt on a large map")
    print(
        f"  numba {numba.__version__}, {numba.get_num_threads()} threads; "
        f"load average at start: {load()}"
    )
    print(f"  {describe(env2)}")
    print(f"  {describe(town)}")
    print(f"  (city {'loaded' if args.city else 'generated and imported'} in {imported:.1f} s)")
    print(f"  population of 50, parameters uniform in each scenario's bounds, seed {args.seed}")
    print()
    rows = {}
    for sc in (env2, town):
        X = draw_params(sc, 50, args.seed)
        navopt.evaluate(sc, X)  # compile or load the cache before timing
        rows[sc.name] = throughput(sc, X, min_time, rounds)
    print(
        f"  {'workspace':<12}{'edges':>8}{'navigations/s':>15}{'metrics/s':>12}"
        f"{'evaluations/s':>15}{'steps/path':>12}{'reached':>9}"
    )
    for sc in (env2, town):
        r = rows[sc.name]
        print(
            f"  {sc.name:<12}{sc.edges.count:>8,}{fmt_rate(r['navigate']):>15}"
            f"{fmt_rate(r['measure']):>12}{fmt_rate(r['evaluate']):>15}"
            f"{r['steps']:>12.0f}{r['reached']:>9.0%}"
        )
    print()
    if not args.no_solve:
        # navopt.solve = this optimisation + navopt.geometry.optimum.against_optimum of the best
        # path, timed
        # apart: the references are cached per scenario and clearance.
        print(f'One HGSA solve: navopt.solver.optimise(city, "hgsa", seed={args.seed})')
        t0 = time.perf_counter()
        run = optimise(town, "hgsa", seed=args.seed)
        _, final = run.final()
        wall = time.perf_counter() - t0
        ok = final.paths.reached & ~final.collision
        best = int(np.argmin(final.fitness))
        print(
            f"  {wall:.1f} s ({run.evaluations:,} evaluations, {run.termination.generations} "
            f"generations, stop: {run.termination.reason}); the optimum found: fitness "
            f"{final.fitness[best]:.1f}, reached collision-free {bool(ok[best])}, length "
            f"{final.metrics['length'][best]:.1f}, d_min {final.metrics['d_min'][best]:.3g}"
        )
        print(f"  ({town.description})")
        usable = np.where(final.collision | ~final.paths.reached, np.inf, final.fitness)
        pick = int(np.argmin(usable if np.isfinite(usable).any() else final.fitness))
        path, metrics = final.path(pick), final.metrics_of(pick)
        t0 = time.perf_counter()
        ref = against_optimum(
            town, path.points, metrics["d_min"], arrived=path.reached and not path.collision
        )
        lengths = f"optimum {ref['optimal_length']:.1f} at clearance 0"
        if ref["reference_clearance"] is not None:
            lengths += (
                f", {ref['optimal_length_same_clearance']:.1f} at the path's clearance "
                f"{ref['reference_clearance']:.3g}"
            )
        print(
            f"  compare, the rest of navopt.solve (navopt.geometry.optimum): "
            f"{time.perf_counter() - t0:.1f} s; {lengths}"
        )
    print(f"  load average at end: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
