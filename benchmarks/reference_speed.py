"""The reference optimum's cost (navopt.geometry.optimum.shortest_path), and its lengths, so a
faster search can be checked to give the same optima.

    python benchmarks/reference_speed.py                        # env1-3, maze, 3 depot pairs
    python benchmarks/reference_speed.py --scenario wh.json     # and a scenario of your own
    python benchmarks/reference_speed.py --save before.json     # record the lengths
    python benchmarks/reference_speed.py --check before.json    # exit 1 unless equal to 1e-9
    python benchmarks/reference_speed.py --plan ompl-rrtconnect --scenario wh.json [--budget N]
    python benchmarks/reference_speed.py --plan ompl-rrtconnect --fresh   # as `navopt plan` runs
    python benchmarks/reference_speed.py --plan ompl-rrtconnect --queries 4 --scenario wh.json

With --plan, each scenario is planned once instead (`navopt.planners.plan`, seed 0, navopt's
default budget or --budget iterations) and the plan's time is printed beside the CPU and wall
time of judging it cold: the metrics and the four reference searches `navopt plan` runs (at
clearance 0 and at the path's own, from the start and from the path's end), caches emptied
first; with --fresh each scenario in a new process, as `navopt plan` runs it, where both also
load their compiled kernels. --queries N plans and judges N queries drawn on each scenario's
map as well (`navopt.tuning.draw_queries`, seed 7), and prints their medians.

Each scenario's optimum is computed from its start at each clearance of --clearances (a
clearance that no path keeps, or that the start or goal lacks, gives "none"), with the caches
emptied first, so each time (wall and CPU) is one cold call: the free region (GEOS), its
triangulation and the mesh search (navopt.geometry.mesh_search), the last two also apart. At
c > 0 that call also finds the optimum at clearance 0, which guides the search on the coarse
outline (navopt.geometry.arcs), and "triangles" counts every triangulation of that outline.
The depot pairs are benchmarks/real_maps.py's (navigation2's
depot, seed 0).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from navopt.geometry import mesh_search, optimum
from navopt.scenario import Scenario

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from real_maps import DATA, pairs  # noqa: E402

SCENARIOS = HERE.parent / "scenarios"


def scenarios(extra: list[Path]) -> list[Scenario]:
    found = [Scenario.load(SCENARIOS / f"{name}.json") for name in ("env1", "env2", "env3", "maze")]
    depot = pairs(DATA / "depot.yaml", 3, np.random.default_rng(0), None)
    found += [Scenario.from_dict(spec) for spec in depot]
    return found + [Scenario.load(path) for path in extra]


def cold_length(scenario: Scenario, clearance: float) -> tuple[float | None, float, dict]:
    """The optimum's length (None where there is none), the wall seconds one uncached call took,
    and its CPU seconds (what a busy machine does not inflate): in all, and in the mesh search's
    two stages, the triangulation and the search (the rest is the free region, GEOS's)."""
    optimum._solve.cache_clear()
    optimum._region.cache_clear()
    optimum._union.cache_clear()
    spent = dict.fromkeys(("triangulate", "shortest_path"), 0.0)
    originals = {name: getattr(mesh_search, name) for name in spent}

    def timed(name):
        def call(*args, **kwargs):
            begun = time.process_time()
            try:
                return originals[name](*args, **kwargs)
            finally:
                spent[name] += time.process_time() - begun

        return call

    for name in spent:
        setattr(mesh_search, name, timed(name))  # optimum calls them through the module
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        length = optimum.shortest_path(scenario, clearance, arrival=scenario.tolerance).length
    except ValueError:
        length = None
    finally:
        for name, original in originals.items():
            setattr(mesh_search, name, original)
    spent["all"] = time.process_time() - cpu
    return length, time.perf_counter() - wall, spent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, action="append", default=[])
    parser.add_argument("--clearances", default="0,0.1,0.3,0.49")
    parser.add_argument("--save", type=Path, help="write the lengths here")
    parser.add_argument("--check", type=Path, help="compare the lengths with this file")
    parser.add_argument("--plan", help="time a plan of this planner and its judging instead")
    parser.add_argument("--budget", type=int, help="--plan's iterations (default: navopt's)")
    parser.add_argument(
        "--fresh", action="store_true", help="--plan each scenario in a new process"
    )
    parser.add_argument(
        "--queries", type=int, default=0, help="--plan also N queries drawn on each map"
    )
    parser.add_argument("--judge-one", type=Path, help=argparse.SUPPRESS)  # --fresh's child
    args = parser.parse_args()
    if args.judge_one:
        print(json.dumps(_judged(Scenario.load(args.judge_one), args.plan, args.budget)))
        return
    if args.plan:
        found = with_drawn_queries(scenarios(args.scenario), args.queries)
        plans_and_references(found, args.plan, args.budget, args.fresh)
        return
    clearances = [float(c) for c in args.clearances.split(",")]
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    cold_length(Scenario.load(SCENARIOS / "env1.json"), 0.1)  # compile the kernels
    lengths: dict[str, dict[str, float | None]] = {}
    for scenario in scenarios(args.scenario):
        row = lengths.setdefault(scenario.name, {})
        for c in clearances:
            length, wall, cpu = cold_length(scenario, c)
            row[repr(c)] = length
            shown = "none" if length is None else f"{length:.6f}"
            print(f"{scenario.name:>12}  c={c:<5g} length {shown:>14}  {wall:7.3f} s wall"
                  f"  {cpu['all']:7.3f} s CPU (triangles {cpu['triangulate']:.3f},"
                  f" search {cpu['shortest_path']:.3f})")  # fmt: skip
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    if args.save is not None:
        args.save.write_text(json.dumps(lengths, indent=1))
    if args.check is not None:
        differ = [
            (name, c, old, lengths[name][c])
            for name, row in json.loads(args.check.read_text()).items()
            for c, old in row.items()
            if not _same(old, lengths[name][c])
        ]
        for name, c, old, new in differ:
            print(f"DIFFERENT: {name} c={c}: {old} before, {new} now")
        print("lengths equal to 1e-9" if not differ else f"{len(differ)} lengths differ")
        sys.exit(1 if differ else 0)


def with_drawn_queries(found: list[Scenario], n: int) -> list[Scenario]:
    """Each scenario, followed by `n` queries drawn on its map (named "map#k")."""
    if not n:
        return found
    from navopt.tuning import draw_queries  # noqa: PLC0415

    out = []
    for scenario in found:
        out.append(scenario)
        for k, (start, goal) in enumerate(draw_queries(scenario, n, seed=7)):
            drawn = scenario.with_query(start, goal)
            out.append(dataclasses.replace(drawn, name=f"{scenario.name}#{k}"))
    return out


def plans_and_references(
    found: list[Scenario], planner: str, iterations: int | None, fresh: bool
) -> None:
    """Each scenario's plan time beside the cold cost of judging it (`plan` from the moment its
    planner returns: the metrics and the reference searches, their caches emptied first). With
    `fresh`, each scenario runs in a new process, as `navopt plan` does: the plan and the
    judging then also load their compiled kernels, and the planner its own state."""
    shown_budget = "navopt's default budget" if iterations is None else f"{iterations} iterations"
    where = "a new process each" if fresh else "one process"
    print(f"load average at start: {os.getloadavg()[0]:.2f}; {planner}, {shown_budget}, {where}")
    drawn: dict[str, list[tuple[float, float]]] = {}
    for scenario in found:
        if fresh:
            with tempfile.TemporaryDirectory() as folder:
                path = Path(folder) / "scenario.json"
                path.write_text(json.dumps(scenario.to_dict()))
                command = [sys.executable, __file__, "--plan", planner, "--judge-one", str(path)]
                command += [] if iterations is None else ["--budget", str(iterations)]
                done = subprocess.run(command, capture_output=True, text=True, check=True)
                figures = json.loads(done.stdout.splitlines()[-1])
        else:
            figures = _judged(scenario, planner, iterations)
        ratio = figures["ratio"]
        shown = "not reached" if ratio is None else f"ratio {ratio:.3f}"
        print(f"{scenario.name:>12}  plan {figures['plan']:7.3f} s wall  judging"
              f" {figures['cpu']:7.3f} s CPU {figures['wall']:7.3f} s wall  ({shown})")  # fmt: skip
        if "#" in scenario.name:
            drawn.setdefault(scenario.name.split("#")[0], []).append(
                (figures["plan"], figures["cpu"])
            )
    for name, rows in drawn.items():
        plan_s, cpu = np.median(rows, axis=0)
        print(f"{name:>12}  {len(rows)} drawn queries: median plan {plan_s:.3f} s wall,"
              f" judging {cpu:.3f} s CPU")  # fmt: skip
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


def _judged(scenario: Scenario, planner: str, iterations: int | None) -> dict:
    from navopt.planners import Budget, plan  # noqa: PLC0415

    marks: list[float] = []

    def judging():
        optimum._solve.cache_clear()
        optimum._region.cache_clear()
        optimum._union.cache_clear()
        marks[:] = time.perf_counter(), time.process_time()

    budget = None if iterations is None else Budget(iterations)
    planned = plan(scenario, planner, seed=0, budget=budget, comparing=judging)
    wall, cpu = time.perf_counter() - marks[0], time.process_time() - marks[1]
    ratio = planned.reference["length_ratio_same_clearance"]
    return {"plan": planned.time_s, "cpu": cpu, "wall": wall, "ratio": ratio}


def _same(old: float | None, new: float | None) -> bool:
    if old is None or new is None:
        return old is new
    return math.isclose(old, new, rel_tol=0.0, abs_tol=1e-9)


if __name__ == "__main__":
    main()
