"""How good is a path: collision, length, smoothness and clearance figures, and eq. 12's weighted
sum of a model's fitness terms (navopt.models.base.FieldModel.fitness_terms).

Turning angle θ_k at interior point k is the signed angle from step k−1→k to step k→k+1.
- rd_back (the paper's f2): interior points with |θ_k| > π/6, or whose turn has the opposite
  sense of the previous turn; a turn with |θ| ≤ TURN_EPS has no sense.
- cusps (Bench-MR): interior points with |θ_k| > π/3.
- angle_over_length (Bench-MR's AOL): Σ|θ_k| / path length.
- d_min: least distance from the path (its segments, not just its points) to any obstacle;
  0 on a collision. mean_clearance: mean over path points of the distance to the nearest
  obstacle edge (exact for collision-free paths). For a robot with a body (the scenario's
  `robot_radius` R) both count from its disc (centre distance − R), and a collision is the disc
  touching an obstacle or leaving the bounds (the centre nearer than R to them). For a model
  whose walls repel (`FieldModel.walls_count`, the guided one) the workspace walls count as
  obstacles for both.

The kernels read only the edges near each path point, through the scenario's spatial index
(navopt.geometry.spatial), so their cost does not grow with the whole map.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navopt.geometry.spatial import (
    edges_in_box,
    edges_in_box_cached,
    inside_any_obstacle,
    nearest_edge_dist_sq,
    padded,
)
from navopt.geometry.workspace import (
    AX,
    AY,
    LEN,
    UX,
    UY,
    point_edge_dist_sq,
    point_segment_dist_sq,
    segments_touch,
)
from navopt.models.base import PARALLEL_ROWS

TURN_EPS = 1e-6  # rad; a smaller turn counts as straight (float noise is ~1e-14 rad here)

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
def wall_dist_sq(x, y, bounds):
    """Squared distance from (x, y) to the boundary of the bounds rectangle."""
    xmin, ymin, xmax, ymax = bounds[0], bounds[1], bounds[2], bounds[3]
    if xmin <= x <= xmax and ymin <= y <= ymax:
        w = min(x - xmin, xmax - x, y - ymin, ymax - y)
        return w * w
    gx = max(xmin - x, 0.0, x - xmax)
    gy = max(ymin - y, 0.0, y - ymax)
    return gx * gx + gy * gy


@numba.njit(cache=True)
def point_clearances(pts, n, seg, grid):
    """Squared distance from each of pts[:n] to its nearest obstacle edge (inf without edges).

    Distance is 1-Lipschitz, so a point's nearest edge is within the last point's distance plus
    the step between them: the minimum is taken over the edges near that disc, listed once for
    a cell's width around it and reused while the discs of the next points stay inside. That
    pass also leaves a lower bound on every other edge's distance (the runner-up, and the list's
    margin); while the same edge stays nearer than that bound less the distance moved since
    (with a margin far above rounding), it is still the nearest and the pass is skipped. Each
    value is the same minimum as a pass over every edge.
    """
    clear = np.empty(n)
    near = np.empty(seg.shape[0], dtype=np.int64)
    box = np.empty(4)
    m = -1
    nearest = -1  # the nearest edge at the last pass, at (ax, ay)
    rest = 0.0  # a lower bound there on the distance to every other edge
    ax = ay = 0.0
    reach = math.sqrt(nearest_edge_dist_sq(grid, seg, pts[0, 0], pts[0, 1], 0.0, near))
    for k in range(n):
        x, y = pts[k, 0], pts[k, 1]
        if nearest >= 0:
            best = point_edge_dist_sq(x, y, seg, nearest)
            bound = rest - math.hypot(x - ax, y - ay) - 1e-9 * (1.0 + abs(x) + abs(y) + rest)
            if bound > 0.0 and best < bound * bound:
                clear[k] = best
                reach = math.sqrt(best)
                continue
        if k > 0:
            reach += math.hypot(x - pts[k - 1, 0], y - pts[k - 1, 1])
        r = padded(grid, reach * (1.0 + 1e-9), x, y)
        m = edges_in_box_cached(grid, x - r, y - r, x + r, y + r, grid[0][2], box, near, m)
        best = second = math.inf
        for s in range(m):
            d = point_edge_dist_sq(x, y, seg, near[s])
            if d < best:
                second = best
                best = d
                nearest = near[s]
            else:
                second = min(second, d)
        margin = min(x - box[0], box[2] - x, y - box[1], box[3] - y)
        rest = min(math.sqrt(second), margin)
        ax, ay = x, y
        clear[k] = best
        reach = math.sqrt(best)
    return clear


@numba.njit(cache=True)
def polyline_clearance(pts, n, seg, boxes, bounds, grid, walls, radius=0.0):
    """For the polyline through pts[:n]: (number of its segments that touch an obstacle edge or
    leave the closed bounds, least distance from the polyline to any obstacle edge, mean over
    its points of the distance to the nearest edge); the guided model (`walls`) counts the
    bounds' walls as obstacles for both distances.

    Segment-to-edge distance is exact: 0 where they touch, else the least of the four
    endpoint-to-segment distances. A segment that meets no edge but lies inside an obstacle (a
    polyline that starts inside) also counts, with distance 0. The points' own clearances c
    (`point_clearances`) bound every point of a segment of length L by (c1 + c2 − L) / 2 from
    all edges: a segment whose bound exceeds the best distance so far can neither touch nor
    come nearer and is skipped; for the others only the edges of `grid` (a
    `navopt.geometry.spatial.EdgeGrid`) within that distance of the segment's box are read.
    Touching no edge, a segment ends in the region it starts in, so the inside test runs only at
    the first
    point and after a touch. Inside the bounds, the least distance of a segment to the walls is
    at one of its ends; a segment that leaves them crosses a wall (distance 0).

    A robot of `radius` > 0 is a disc about each point: a segment collides where it comes nearer
    than `radius` to an edge (or, a wall), and both distances count from the disc (the centre's
    less `radius`, d_min at least 0). Edges within `radius` of a segment are read even when the
    best distance so far is smaller. At 0 every figure is the point robot's, bit for bit.
    """
    xmin, ymin, xmax, ymax = bounds[0], bounds[1], bounds[2], bounds[3]
    clear = point_clearances(pts, n, seg, grid)
    total = 0.0
    for k in range(n):
        c = clear[k]
        if walls:
            c = min(c, wall_dist_sq(pts[k, 0], pts[k, 1], bounds))
        total += math.sqrt(c)
    mean = total / n - radius
    collisions = 0
    best = clear[0]  # no more than the first segment's distance to the first point's nearest
    if walls:
        best = min(best, wall_dist_sq(pts[0, 0], pts[0, 1], bounds))
    if n == 1:
        return collisions, _from_disc(best, radius), mean
    near = np.empty(seg.shape[0], dtype=np.int64)
    parity = np.zeros(boxes.shape[0], dtype=np.bool_)
    inside = -1  # is the segment's start inside an obstacle: -1 unknown, 0 no, 1 yes
    for k in range(n - 1):
        x1, y1, x2, y2 = pts[k, 0], pts[k, 1], pts[k + 1, 0], pts[k + 1, 1]
        hit = not (
            xmin <= x1 <= xmax and ymin <= y1 <= ymax and xmin <= x2 <= xmax and ymin <= y2 <= ymax
        )
        touched = False
        close = False  # nearer than the radius to an edge
        if radius > 0.0 and not hit:
            hit = min(wall_dist_sq(x1, y1, bounds), wall_dist_sq(x2, y2, bounds)) < radius * radius
        far = max(math.sqrt(best), radius)  # searched within: the best so far, or the disc
        length = math.hypot(x2 - x1, y2 - y1)
        bound = 0.5 * (math.sqrt(clear[k]) + math.sqrt(clear[k + 1]) - length)
        if not bound > padded(grid, far * (1.0 + 1e-9), abs(x1) + abs(x2), abs(y1) + abs(y2)):
            lox, hix = min(x1, x2), max(x1, x2)
            loy, hiy = min(y1, y2), max(y1, y2)
            r = padded(grid, far, abs(lox) + abs(hix), abs(loy) + abs(hiy))
            m = edges_in_box(grid, lox - r, loy - r, hix + r, hiy + r, near)
            for s in range(m):
                j = near[s]
                ax, ay = seg[j, AX], seg[j, AY]
                bx = ax + seg[j, LEN] * seg[j, UX]
                by = ay + seg[j, LEN] * seg[j, UY]
                # Boxes apart by at least the best distance: no touch and nothing nearer.
                ex = max(min(ax, bx) - hix, 0.0, lox - max(ax, bx))
                ey = max(min(ay, by) - hiy, 0.0, loy - max(ay, by))
                edge_gap = ex * ex + ey * ey
                if edge_gap > 0.0 and edge_gap >= best and edge_gap >= radius * radius:
                    continue
                if segments_touch(x1, y1, x2, y2, ax, ay, bx, by):
                    touched = True
                    continue
                d = min(
                    point_edge_dist_sq(x1, y1, seg, j),
                    point_edge_dist_sq(x2, y2, seg, j),
                    point_segment_dist_sq(ax, ay, x1, y1, x2, y2),
                    point_segment_dist_sq(bx, by, x1, y1, x2, y2),
                )
                best = min(best, d)
                close = close or d < radius * radius
        if touched:
            inside = -1
        elif inside < 0:
            inside = inside_any_obstacle(grid, seg, boxes, x1, y1, near, parity)
        if touched or close or inside == 1 or (walls and hit):  # out of bounds crosses a wall
            hit = True
            best = 0.0
        elif walls:
            best = min(best, wall_dist_sq(x2, y2, bounds))
        collisions += hit
    return collisions, _from_disc(best, radius), mean


@numba.njit(cache=True, inline="always")
def _from_disc(best, radius):
    """The least centre distance (its square, `best`) as the disc's, never below 0."""
    d = math.sqrt(best) - radius
    if d < 0.0:
        d = 0.0
    return d


@numba.njit(cache=True)
def _measure_one(out, pts, n, seg, boxes, bounds, grid, walls, radius):
    length = 0.0
    for k in range(n - 1):
        length += math.hypot(pts[k + 1, 0] - pts[k, 0], pts[k + 1, 1] - pts[k, 1])
    collisions, d_min, mean_clearance = polyline_clearance(
        pts, n, seg, boxes, bounds, grid, walls, radius
    )
    rd_back, cusps, turn_total, max_turn = _turn_metrics(pts, n)
    out[0] = length
    out[1] = collisions
    out[2] = d_min
    out[3] = mean_clearance
    out[4] = rd_back
    out[5] = cusps
    out[6] = turn_total / length if length > 0.0 else 0.0
    out[7] = max_turn


@numba.njit(cache=True, parallel=True)
def _measure_many(points, steps, seg, boxes, bounds, grid, walls, radius):
    out = np.empty((points.shape[0], 8))
    for k in numba.prange(points.shape[0]):
        _measure_one(out[k], points[k], steps[k] + 1, seg, boxes, bounds, grid, walls, radius)
    return out


def clearance_inputs(scenario) -> tuple:
    """(seg, boxes, bounds, grid, walls, radius): what `polyline_clearance` needs after the
    points; the walls count where the scenario's model says they do, and the robot's disc is the
    scenario's."""
    e = scenario.edges
    return (
        e.segments,
        e.boxes,
        np.asarray(scenario.bounds, dtype=np.float64),
        scenario.edge_grid.arrays,
        scenario.field_model.walls_count,
        float(scenario.robot_radius),
    )


def measure_batch(scenario, batch) -> dict[str, np.ndarray]:
    """Every metric of every path of a `PathBatch`, as arrays keyed by METRIC_NAMES."""
    inputs = clearance_inputs(scenario)
    if len(batch.steps) < PARALLEL_ROWS:  # as the navigation: too few to wake the threads
        table = np.empty((len(batch.steps), len(METRIC_NAMES)))
        for k, steps in enumerate(batch.steps):
            _measure_one(table[k], batch.points[k], steps + 1, *inputs)
    else:
        table = _measure_many(batch.points, batch.steps, *inputs)
    return {name: table[:, i] for i, name in enumerate(METRIC_NAMES)}


def measure(scenario, path) -> dict[str, float]:
    """The metrics of one `Path`."""
    out = np.empty(len(METRIC_NAMES))
    pts = np.ascontiguousarray(path.points, dtype=np.float64)
    _measure_one(out, pts, len(pts), *clearance_inputs(scenario))
    return metrics_row(out)


def metrics_row(values) -> dict[str, float]:
    """One path's metric values (in METRIC_NAMES order) as a dict, counts as ints."""
    row = dict(zip(METRIC_NAMES, np.asarray(values, dtype=float).tolist(), strict=True))
    for name in ("collisions", "rd_back", "cusps"):
        row[name] = int(row[name])
    return row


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
