"""Which guide for the guided model (docs/model.md): the fast-marching travel time that
navopt.models.guided uses, or attraction toward the next corner of the shortest path visible from
the robot.

    python benchmarks/guide_choice.py [--rows N]

Both guides drive the same navigator (navopt.evaluation.navigator's guided kernel: per-edge
repulsion with
walls, the step kept within navopt.models.guided.CONE of the guide, a straight last step). The
corner guide
is a prototype written here: each step tests every corner of the obstacles (and the goal) for
visibility against every edge and heads for the visible one with the least straight distance plus
geodesic distance to the goal (Dijkstra over the whole tangent visibility graph of every outline
vertex, as navopt.geometry.optimum built it before its lazy A*).

Printed per scenario: the time to build the fmm guide (`guide_of`, first call); then per guide:
the cost of one step (ns, one thread), the share of N random parameter rows (uniform in the
scenario's bounds, seed 0) that reach the goal collision-free and the share that collide, and for
those reaching it the median and worst length ratio to the optimum at the path's own clearance
(navopt.geometry.optimum.against_optimum). `--city` adds the 256 × 256 city of benchmarks/city.py
(4,304 edges):
its guide's build time and the fmm guide's rows only (the corner prototype would test thousands
of corners against thousands of edges at every step).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import numba
import numpy as np
from scipy.sparse.csgraph import dijkstra

from navopt import Scenario
from navopt.evaluation.metrics import measure_batch
from navopt.evaluation.navigator import PathBatch, navigate_batch
from navopt.geometry.optimum import against_optimum
from navopt.geometry.workspace import AX, AY, BX, BY, segments_touch
from navopt.models.base import goal_offset
from navopt.models.guided import guide_of, guided_repulsion_at, within_cone

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from brute_force import dense_graph  # noqa: E402  (the oracles of the tests)

SCENARIOS = ("trap_u_guided", "trap_wall_guided", "maze", "env2", "env3")


def narrow_gap() -> Scenario:
    """A wall across the start-goal line with a 0.8-wide slot on the line and a wide way round:
    a gap narrower than 2·D1 for most D1 in range."""
    return Scenario.from_dict(
        {
            "name": "narrow_gap",
            "bounds": [0, 0, 40, 40],
            "start": [20, 5],
            "goal": [20, 35],
            "obstacles": [
                [[2, 19], [19.6, 19], [19.6, 21], [2, 21]],
                [[20.4, 19], [38, 19], [38, 21], [20.4, 21]],
            ],
            "max_steps": 300,
            "model": "guided",
        }
    )


def corner_graph(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Obstacle corners and the goal (last row), with their geodesic distance to the goal: the
    dense tangent graph of tests/brute_force.py (every outline vertex) from the goal."""
    points, graph = dense_graph(dataclasses.replace(scenario, start=scenario.goal))
    geo = dijkstra(graph, directed=False, indices=1)
    return np.ascontiguousarray(points[1:][::-1]), np.ascontiguousarray(geo[1:][::-1])


@numba.njit(cache=True)
def corner_direction(x, y, corners, geo, seg):
    """Unit direction to the visible corner (or goal, the last row) with least |r - v| + geo(v)."""
    best = math.inf
    bx = 0.0
    by = 0.0
    for k in range(corners.shape[0]):
        vx, vy = corners[k, 0], corners[k, 1]
        d = math.hypot(vx - x, vy - y)
        if d <= 1e-9 or d + geo[k] >= best:
            continue
        ex = vx - 1e-9 * (vx - x)  # stop short of v: the corner's own edges touch it
        ey = vy - 1e-9 * (vy - y)
        hidden = False
        for j in range(seg.shape[0]):
            if segments_touch(x, y, ex, ey, seg[j, AX], seg[j, AY], seg[j, BX], seg[j, BY]):
                hidden = True
                break
        if not hidden:
            best = d + geo[k]
            bx = (vx - x) / d
            by = (vy - y) / d
    return bx, by


@numba.njit(cache=True, error_model="numpy")
def navigate_corners(out, start, goal, tol, max_steps, p, seg, corners, geo, walls, grid):
    """navopt.models.guided.navigate_into with the corner guide in place of the FMM one."""
    x, y = start[0], start[1]
    attract = p[1] * p[0]
    repulse = p[3] * p[2]
    d1, d2, step = p[4], p[5], p[6]
    near = np.empty(seg.shape[0], dtype=np.int64)
    out[0, 0] = x
    out[0, 1] = y
    k = 0
    dgx, dgy, gap = goal_offset(x, y, goal[0], goal[1])
    while gap >= tol and k < max_steps:
        ux, uy = corner_direction(x, y, corners, geo, seg)
        if gap < step + tol and ux * dgx + uy * dgy > gap * (1 - 1e-9):  # goal in sight
            alpha = math.atan2(dgy, dgx)
        else:
            if ux == 0.0 and uy == 0.0:
                ux, uy = dgx / gap, dgy / gap
            rx, ry = guided_repulsion_at(x, y, repulse, d1, d2, seg, walls, grid, near)
            alpha = within_cone(attract * ux + rx, attract * uy + ry, ux, uy)
        x += step * math.cos(alpha)
        y += step * math.sin(alpha)
        k += 1
        out[k, 0] = x
        out[k, 1] = y
        dgx, dgy, gap = goal_offset(x, y, goal[0], goal[1])
    return k, gap < tol


def corner_batch(scenario: Scenario, X) -> tuple[PathBatch, float]:
    corners, geo = corner_graph(scenario)
    walls = guide_of(scenario).walls, scenario.edge_grid.arrays
    start, goal = np.asarray(scenario.start), np.asarray(scenario.goal)
    n = len(X)
    points = np.empty((n, scenario.max_steps + 1, 2))
    steps = np.empty(n, dtype=np.int64)
    reached = np.empty(n, dtype=bool)
    args = (scenario.tolerance, scenario.max_steps)
    navigate_corners(
        points[0], start, goal, *args, X[0], scenario.edges.segments, corners, geo, *walls
    )
    began = time.perf_counter()
    for k in range(n):
        steps[k], reached[k] = navigate_corners(
            points[k], start, goal, *args, X[k], scenario.edges.segments, corners, geo, *walls
        )
    elapsed = time.perf_counter() - began
    batch = PathBatch(points=points, steps=steps, reached=reached, stuck_at=np.full(n, -1))
    return batch, elapsed / steps.sum()


def fmm_batch(scenario: Scenario, X) -> tuple[PathBatch, float]:
    navigate_batch(scenario, X[:1])
    numba.set_num_threads(1)
    began = time.perf_counter()
    batch = navigate_batch(scenario, X)
    elapsed = time.perf_counter() - began
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    return batch, elapsed / batch.steps.sum()


def summary(scenario: Scenario, batch: PathBatch) -> str:
    metrics = measure_batch(scenario, batch)
    ok = np.flatnonzero(batch.reached & (metrics["collisions"] == 0))
    ratios = []
    for k in ok[:60]:  # each distinct clearance is a new reference solve
        ref = against_optimum(
            scenario, batch.points[k, : batch.steps[k] + 1], metrics["d_min"][k], arrived=True
        )
        if ref["length_ratio_same_clearance"] is not None:
            ratios.append(ref["length_ratio_same_clearance"])
    collided = float(np.mean(metrics["collisions"] > 0))
    text = f"ok {len(ok) / len(batch.steps):5.1%}   collided {collided:5.1%}"
    if ratios:
        text += (
            f"   ratio at equal clearance median {np.median(ratios):.3f} worst {max(ratios):.3f}"
        )
    return text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=300)
    parser.add_argument("--city", action="store_true")
    args = parser.parse_args()
    scenarios = [Scenario.load(f"scenarios/{name}.json") for name in SCENARIOS] + [narrow_gap()]
    if args.city:
        from city import city_scenario  # beside this script

        scenarios.append(city_scenario())
    for scenario in scenarios:
        scenario = dataclasses.replace(scenario, model="guided")
        rng = np.random.default_rng(0)
        X = scenario.lower + rng.random((args.rows, 7)) * (scenario.upper - scenario.lower)
        began = time.perf_counter()
        guide_of(scenario)
        print(f"{scenario.name:17s} fmm guide built in {time.perf_counter() - began:.2f} s")
        guides = (("fmm", fmm_batch), ("corner", corner_batch))
        for name, run in guides[:1] if scenario.name.startswith("city") else guides:
            batch, per_step = run(scenario, X)
            print(
                f"{scenario.name:17s} {name:6s} {per_step * 1e9:7.0f} ns/step   "
                f"{summary(scenario, batch)}",
                flush=True,
            )


if __name__ == "__main__":
    main()
