"""How good is a path: collision, length, smoothness and clearance figures, and the paper's
fitness (section 4.2, eqs. 11–12).

Turning angle θ_k at interior point k is the signed angle from step k−1→k to step k→k+1.
- rd_back (the paper's f2): interior points with |θ_k| > π/6, or whose turn has the opposite
  sense of the previous turn; a turn with |θ| ≤ TURN_EPS has no sense.
- cusps (Bench-MR): interior points with |θ_k| > π/3.
- angle_over_length (Bench-MR's AOL): Σ|θ_k| / path length.
- d_min: least distance from the path (its segments, not just its points) to any obstacle;
  0 on a collision. mean_clearance: mean over path points of the distance to the nearest
  obstacle edge (exact for collision-free paths).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navopt.workspace import point_edge_dist_sq, polyline_clearance

TURN_EPS = 1e-6  # rad; a smaller turn counts as straight (float noise is ~1e-14 rad here)
D_MIN_FLOOR = 0.01  # f3 = 1/max(d_min, D_MIN_FLOOR): finite (at most 100) on a collision

METRIC_NAMES = (
    "length",
    "collisions",
    "d_min",
    "mean_clearance",
    "rd_back",
    "cusps",
    "angle_over_length",
    "max_turn",
)


@numba.njit(cache=True)
def _turn_metrics(pts, n):
    rd_back = 0
    cusps = 0
    total = 0.0
    biggest = 0.0
    prev_sense = 0
    for k in range(1, n - 1):
        ax, ay = pts[k, 0] - pts[k - 1, 0], pts[k, 1] - pts[k - 1, 1]
        bx, by = pts[k + 1, 0] - pts[k, 0], pts[k + 1, 1] - pts[k, 1]
        theta = math.atan2(ax * by - ay * bx, ax * bx + ay * by)
        size = abs(theta)
        sense = 0 if size <= TURN_EPS else (1 if theta > 0.0 else -1)
        if size > math.pi / 6.0 or sense * prev_sense < 0:
            rd_back += 1
        if size > math.pi / 3.0:
            cusps += 1
        total += size
        biggest = max(biggest, size)
        prev_sense = sense
    return rd_back, cusps, total, biggest


@numba.njit(cache=True, inline="always")
def _obstacle_dist_sq(x, y, seg, offsets, i):
    """Squared distance from (x, y) to the nearest edge of obstacle i."""
    best = math.inf
    for j in range(offsets[i], offsets[i + 1]):
        best = min(best, point_edge_dist_sq(x, y, seg, j))
    return best


@numba.njit(cache=True)
def _mean_clearance(pts, n, seg, offsets, boxes):
    """Mean over pts[:n] of the distance to the nearest obstacle edge.

    A full pass over the obstacles (skipping those whose bounding box is no nearer than the best
    so far) also leaves `runner`, a lower bound on the distance from that point (the anchor) to
    every obstacle but the nearest. Distance is 1-Lipschitz, so at a later point p every other
    obstacle is at least runner − |p − anchor| away: while the previous nearest obstacle is
    nearer than that (with a margin far above rounding), it is still the nearest and the pass is
    skipped. The result is the same minimum as a full pass at every point.
    """
    total = 0.0
    near = -1  # the nearest obstacle at the previous point
    runner = 0.0
    ax = ay = 0.0
    for k in range(n):
        x, y = pts[k, 0], pts[k, 1]
        first = near
        best = math.inf
        if near >= 0:
            best = _obstacle_dist_sq(x, y, seg, offsets, near)
            moved = math.sqrt((x - ax) * (x - ax) + (y - ay) * (y - ay))
            bound = runner - moved - 1e-9 * (1.0 + abs(x) + abs(y))
            if bound > 0.0 and best < bound * bound:
                total += math.sqrt(best)
                continue
        second = math.inf  # lower bound on the squared distance to all obstacles but `near`
        for i in range(len(offsets) - 1):
            if i == first:
                continue
            gx = max(boxes[i, 0] - x, 0.0, x - boxes[i, 2])
            gy = max(boxes[i, 1] - y, 0.0, y - boxes[i, 3])
            gap = gx * gx + gy * gy
            if gap >= best:
                second = min(second, gap)
                continue
            d = _obstacle_dist_sq(x, y, seg, offsets, i)
            if d < best:
                second = min(second, best)
                best = d
                near = i
            else:
                second = min(second, d)
        runner = math.sqrt(second)
        ax, ay = x, y
        total += math.sqrt(best)
    return total / n


@numba.njit(cache=True)
def _measure_one(out, pts, n, seg, offsets, boxes, bounds):
    length = 0.0
    for k in range(n - 1):
        length += math.hypot(pts[k + 1, 0] - pts[k, 0], pts[k + 1, 1] - pts[k, 1])
    collisions, d_min = polyline_clearance(pts, n, seg, offsets, boxes, bounds)
    rd_back, cusps, turn_total, max_turn = _turn_metrics(pts, n)
    out[0] = length
    out[1] = collisions
    out[2] = d_min
    out[3] = _mean_clearance(pts, n, seg, offsets, boxes)
    out[4] = rd_back
    out[5] = cusps
    out[6] = turn_total / length if length > 0.0 else 0.0
    out[7] = max_turn


@numba.njit(cache=True, parallel=True)
def _measure_many(points, steps, seg, offsets, boxes, bounds):
    out = np.empty((points.shape[0], 8))
    for k in numba.prange(points.shape[0]):
        _measure_one(out[k], points[k], steps[k] + 1, seg, offsets, boxes, bounds)
    return out


def measure_batch(scenario, batch) -> dict[str, np.ndarray]:
    """Every metric of every path of a `PathBatch`, as arrays keyed by METRIC_NAMES."""
    e = scenario.edges
    table = _measure_many(
        batch.points,
        batch.steps,
        e.segments,
        e.offsets,
        e.boxes,
        np.asarray(scenario.bounds, dtype=np.float64),
    )
    return {name: table[:, i] for i, name in enumerate(METRIC_NAMES)}


def measure(scenario, path) -> dict[str, float]:
    """The metrics of one `Path`."""
    e = scenario.edges
    out = np.empty(len(METRIC_NAMES))
    _measure_one(
        out,
        np.ascontiguousarray(path.points, dtype=np.float64),
        len(path.points),
        e.segments,
        e.offsets,
        e.boxes,
        np.asarray(scenario.bounds, dtype=np.float64),
    )
    return metrics_row(out)


def metrics_row(values) -> dict[str, float]:
    """One path's metric values (in METRIC_NAMES order) as a dict, counts as ints."""
    row = dict(zip(METRIC_NAMES, np.asarray(values, dtype=float).tolist(), strict=True))
    for name in ("collisions", "rd_back", "cusps"):
        row[name] = int(row[name])
    return row


def step_index(steps, reached, collision, max_steps):
    """Eq. 11: s_steps if reached collision-free; max_steps + s_steps if reached with a collision;
    2.5·max_steps (the paper's 500 for 200) if the goal was not reached."""
    steps = np.asarray(steps, dtype=float)
    return np.where(reached, np.where(collision, max_steps + steps, steps), 2.5 * max_steps)


def fitness_terms(steps, reached, collision, rd_back, d_min, step, d1, max_steps):
    """The four sub-functions f1..f4 of section 4.2, as an (n, 4) array."""
    f1 = step_index(steps, reached, collision, max_steps) * np.asarray(step, dtype=float)
    f2 = np.asarray(rd_back, dtype=float)
    f3 = 1.0 / np.maximum(np.asarray(d_min, dtype=float), D_MIN_FLOOR)
    f4 = 1.0 / np.asarray(d1, dtype=float)
    return np.column_stack(np.broadcast_arrays(f1, f2, f3, f4))


def weighted_fitness(terms, weights: dict[str, float]) -> np.ndarray:
    """Eq. 12: w1·f1 + w2·f2 + w3·f3 + w4·f4, weights keyed as in a scenario's `weights`."""
    w = np.array(
        [
            weights["length"],
            weights["smoothness"],
            weights["min_distance"],
            weights["safety_distance"],
        ]
    )
    return terms @ w
