"""The brute-force metrics kernels that scanned every obstacle for every path point, kept only
as the reference the indexed kernels (navopt.evaluation.metrics) must equal to the bit. The edge
part is
verbatim from before the index (workspace.polyline_clearance, metrics._mean_clearance); the
guided model's walls are added the same way the indexed kernels add them.

`dense_shortest_path` is navopt.geometry.optimum's visibility graph as it was before any faster
search: every outline vertex, dense N × N tangent tests, one `shapely.covers` per tangent pair,
and Dijkstra on the whole graph; the reference the mesh search must equal."""

from __future__ import annotations

import math

import numba
import numpy as np
import shapely
from scipy.sparse import coo_array
from scipy.sparse.csgraph import dijkstra

from navopt.evaluation.metrics import wall_dist_sq
from navopt.geometry.optimum import INFLATION, QUAD_SEGS
from navopt.geometry.workspace import (
    AX,
    AY,
    LEN,
    UX,
    UY,
    point_edge_dist_sq,
    point_in_obstacle,
    point_segment_dist_sq,
    segments_touch,
)
from navopt.models.base import edge_integral

# Relative slack of the dense graph's tangent test: a near-tangent pair kept is one more
# `shapely.covers`, never a missed edge.
_TANGENT_TOL = 1e-9


@numba.njit(cache=True)
def polyline_clearance(pts, n, seg, offsets, boxes, bounds, walls):
    xmin, ymin, xmax, ymax = bounds[0], bounds[1], bounds[2], bounds[3]
    collisions = 0
    best = math.inf
    if walls:
        for k in range(n):
            best = min(best, wall_dist_sq(pts[k, 0], pts[k, 1], bounds))
    if n == 1:
        for j in range(seg.shape[0]):
            best = min(best, point_edge_dist_sq(pts[0, 0], pts[0, 1], seg, j))
        return collisions, math.sqrt(best)
    for k in range(n - 1):
        x1, y1, x2, y2 = pts[k, 0], pts[k, 1], pts[k + 1, 0], pts[k + 1, 1]
        hit = not (
            xmin <= x1 <= xmax and ymin <= y1 <= ymax and xmin <= x2 <= xmax and ymin <= y2 <= ymax
        )
        if walls and hit:
            best = 0.0
        lox, hix = min(x1, x2), max(x1, x2)
        loy, hiy = min(y1, y2), max(y1, y2)
        for i in range(len(offsets) - 1):
            gx = max(boxes[i, 0] - hix, 0.0, lox - boxes[i, 2])
            gy = max(boxes[i, 1] - hiy, 0.0, loy - boxes[i, 3])
            gap = gx * gx + gy * gy
            if gap > 0.0 and gap >= best:
                continue
            touched = False
            for j in range(offsets[i], offsets[i + 1]):
                ax, ay = seg[j, AX], seg[j, AY]
                bx = ax + seg[j, LEN] * seg[j, UX]
                by = ay + seg[j, LEN] * seg[j, UY]
                ex = max(min(ax, bx) - hix, 0.0, lox - max(ax, bx))
                ey = max(min(ay, by) - hiy, 0.0, loy - max(ay, by))
                edge_gap = ex * ex + ey * ey
                if edge_gap > 0.0 and edge_gap >= best:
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
            if touched or (
                boxes[i, 0] <= x1 <= boxes[i, 2]
                and boxes[i, 1] <= y1 <= boxes[i, 3]
                and point_in_obstacle(x1, y1, seg, offsets, i)
            ):
                hit = True
                best = 0.0
        collisions += hit
    return collisions, math.sqrt(best)


@numba.njit(cache=True)
def mean_clearance(pts, n, seg, bounds, walls):
    total = 0.0
    for k in range(n):
        x, y = pts[k, 0], pts[k, 1]
        best = math.inf
        for j in range(seg.shape[0]):
            best = min(best, point_edge_dist_sq(x, y, seg, j))
        if walls:
            best = min(best, wall_dist_sq(x, y, bounds))
        total += math.sqrt(best)
    return total / n


@numba.njit(cache=True, error_model="numpy")
def guided_repulsion(x, y, repulse, d1, d2, seg, walls):
    """navopt.models.guided.guided_repulsion_at as first written: a loop over every edge."""
    ex = 0.0
    ey = 0.0
    d1sq = d1 * d1
    d2sq = d2 * d2
    for edges in (seg, walls):
        for j in range(edges.shape[0]):
            dsq = point_edge_dist_sq(x, y, edges, j)
            if d1sq < dsq <= d2sq:
                fx, fy = edge_integral(x, y, edges, j, d1sq)
                ex += fx
                ey += fy
    return repulse * ex, repulse * ey


def dense_shortest_path(scenario, clearance: float = 0.0):
    """(points, length) of the optimum, or None where start and goal are not connected."""
    points, graph = dense_graph(scenario, clearance)
    dist, pred = dijkstra(graph, directed=False, indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        return None
    order = [1]
    while order[-1] != 0:
        order.append(pred[order[-1]])
    path = points[order[::-1]]
    return path, float(np.hypot(*np.diff(path, axis=0).T).sum())


def dense_graph(scenario, clearance: float = 0.0):
    """(points, graph): start, goal and every outline vertex of the (buffered) obstacles, and
    the sparse graph of the tangent segments between them that lie in the free region, built
    from dense N × N arrays (navopt.geometry.optimum before its A*, as the oracle)."""
    xmin, ymin, xmax, ymax = scenario.bounds
    c = clearance
    room = shapely.box(xmin + c, ymin + c, xmax - c, ymax - c)
    obstacles = shapely.union_all(scenario.obstacles)
    blocked = shapely.buffer(obstacles, c * INFLATION, quad_segs=QUAD_SEGS) if c > 0 else obstacles
    free = room.difference(blocked)
    shapely.prepare(free)
    rings = shapely.get_rings(shapely.get_parts(blocked))
    coords = [shapely.get_coordinates(ring)[:-1] for ring in rings]
    vertices, before, after = np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2))
    if coords:
        vertices = np.vstack(coords)
        before = np.vstack([np.roll(xy, 1, axis=0) for xy in coords])
        after = np.vstack([np.roll(xy, -1, axis=0) for xy in coords])
        inside = shapely.covers(room, shapely.points(vertices))
        vertices, before, after = vertices[inside], before[inside], after[inside]
    points = np.vstack([scenario.start, scenario.goal, vertices])
    corners = points[2:]
    dx = points[None, :, 0] - corners[:, None, 0]
    dy = points[None, :, 1] - corners[:, None, 1]
    tol = _TANGENT_TOL * (np.abs(dx) + np.abs(dy))
    side_before = _side(dx, dy, before - corners)
    side_after = _side(dx, dy, after - corners)
    split = ((side_before > tol) & (side_after < -tol)) | (
        (side_before < -tol) & (side_after > tol)
    )
    tangent = np.ones((len(points), len(points)), dtype=bool)
    tangent[2:] = ~split
    first, second = np.nonzero(np.triu(tangent & tangent.T, k=1))
    segments = shapely.linestrings(np.stack([points[first], points[second]], axis=1))
    visible = shapely.covers(free, segments)
    first, second = first[visible], second[visible]
    weights = np.hypot(*(points[second] - points[first]).T)
    return points, coo_array((weights, (first, second)), shape=(len(points),) * 2).tocsr()


def _side(dx, dy, towards):
    norm = np.hypot(towards[:, 0], towards[:, 1])
    unit = towards / np.where(norm > 0, norm, 1.0)[:, None]
    return dx * unit[:, 1, None] - dy * unit[:, 0, None]
