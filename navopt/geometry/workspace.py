"""The workspace as the compiled kernels see it: obstacle edges packed into flat arrays, and the
plane-geometry primitives (point–segment distance, segment intersection) shared by the field,
the navigator and the metrics.

An edge is stored by its own arc length, never as y = k·x + d, so vertical edges are ordinary.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from shapely.geometry import Polygon

# Columns of `Edges.segments`: start vertex A, unit direction u, length, end vertex B.
AX, AY, UX, UY, LEN, BX, BY = range(7)


@dataclass(frozen=True)
class Edges:
    """All obstacle edges: `segments[j] = (ax, ay, ux, uy, length, bx, by)` with A the start
    vertex, u the unit direction and B the end vertex (stored, not recomputed, so B is exactly the
    ring's next vertex); the edges of obstacle i, its shell's and then each hole's, are rows
    `offsets[i]:offsets[i + 1]`; `boxes[i]` is obstacle i's bounding box (xmin, ymin, xmax,
    ymax), used to skip far obstacles."""

    segments: np.ndarray
    offsets: np.ndarray
    boxes: np.ndarray

    @property
    def count(self) -> int:
        return len(self.segments)


def pack_edges(polygons: tuple[Polygon, ...] | list[Polygon]) -> Edges:
    rows, offsets, boxes = [], [0], []
    for poly in polygons:
        count = offsets[-1]
        for boundary in (poly.exterior, *poly.interiors):
            ring = np.asarray(boundary.coords)[:-1]
            nxt = np.roll(ring, -1, axis=0)
            delta = nxt - ring
            length = np.hypot(delta[:, 0], delta[:, 1])
            rows.append(np.column_stack([ring, delta / length[:, None], length, nxt]))
            count += len(ring)
        offsets.append(count)
        boxes.append(poly.bounds)
    segments = np.vstack(rows) if rows else np.zeros((0, 7))
    return Edges(
        segments=np.ascontiguousarray(segments, dtype=np.float64),
        offsets=np.asarray(offsets, dtype=np.int64),
        boxes=np.asarray(boxes, dtype=np.float64).reshape(-1, 4),
    )


@numba.njit(cache=True, inline="always")
def point_edge_dist_sq(x, y, seg, j):
    """Squared distance from (x, y) to edge j."""
    wx = x - seg[j, AX]
    wy = y - seg[j, AY]
    t = wx * seg[j, UX] + wy * seg[j, UY]
    if t < 0.0:
        t = 0.0
    elif t > seg[j, LEN]:
        t = seg[j, LEN]
    dx = wx - t * seg[j, UX]
    dy = wy - t * seg[j, UY]
    return dx * dx + dy * dy


@numba.njit(cache=True, inline="always")
def point_segment_dist_sq(x, y, x1, y1, x2, y2):
    """Squared distance from (x, y) to the segment (x1, y1)–(x2, y2)."""
    dx = x2 - x1
    dy = y2 - y1
    den = dx * dx + dy * dy
    t = 0.0
    if den > 0.0:
        t = ((x - x1) * dx + (y - y1) * dy) / den
        t = min(1.0, max(0.0, t))
    ex = x - (x1 + t * dx)
    ey = y - (y1 + t * dy)
    return ex * ex + ey * ey


@numba.njit(cache=True, inline="always")
def _orient(ax, ay, bx, by, cx, cy):
    v = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    return (v > 0.0) - (v < 0.0)


@numba.njit(cache=True, inline="always")
def _on_segment(ax, ay, bx, by, cx, cy):
    """c is collinear with a–b: is it within the segment's box?"""
    return min(ax, bx) <= cx <= max(ax, bx) and min(ay, by) <= cy <= max(ay, by)


@numba.njit(cache=True)
def segments_touch(x1, y1, x2, y2, x3, y3, x4, y4):
    """True if the closed segments p1–p2 and p3–p4 share at least one point."""
    o1 = _orient(x1, y1, x2, y2, x3, y3)
    o2 = _orient(x1, y1, x2, y2, x4, y4)
    o3 = _orient(x3, y3, x4, y4, x1, y1)
    o4 = _orient(x3, y3, x4, y4, x2, y2)
    if o1 != o2 and o3 != o4:
        return True
    return (
        (o1 == 0 and _on_segment(x1, y1, x2, y2, x3, y3))
        or (o2 == 0 and _on_segment(x1, y1, x2, y2, x4, y4))
        or (o3 == 0 and _on_segment(x3, y3, x4, y4, x1, y1))
        or (o4 == 0 and _on_segment(x3, y3, x4, y4, x2, y2))
    )


@numba.njit(cache=True)
def point_in_obstacle(x, y, seg, offsets, i):
    """True if (x, y) is strictly inside obstacle i: inside its shell and in none of its holes
    (crossing-number test over the edges of every ring, each edge from A to its stored B)."""
    inside = False
    for j in range(offsets[i], offsets[i + 1]):
        ax, ay = seg[j, AX], seg[j, AY]
        bx, by = seg[j, BX], seg[j, BY]
        if (ay > y) != (by > y) and x < ax + (y - ay) * (bx - ax) / (by - ay):
            inside = not inside
    return inside
