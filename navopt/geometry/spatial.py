"""A uniform grid of obstacle edges, built once per scenario, so the compiled kernels visit only
the edges near a point or a segment instead of the whole map.

Cell (i, j) spans [x0 + i·h, x0 + (i+1)·h] × [y0 + j·h, y0 + (j+1)·h]; the grid covers the box
of all edges. An edge is listed (CSR: `start[c]:start[c + 1]` of `items`, c = j·nx + i) in every
cell its bounding box meets. A query lists every edge whose cell range meets the query box's
cell range, each edge once: an edge spanning several query cells is reported only in the first
cell of the overlap of the two ranges (no scratch memory). Both ranges come from the same
monotone floor, so an edge whose box meets the query box is never missed; a few more may come
(the caller applies its own distance test).

The kernels take the grid as one tuple, `EdgeGrid.arrays`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from navopt.geometry.workspace import AX, AY, BX, BY, Edges, point_edge_dist_sq

MAX_CELLS = 1 << 20  # a bound on the grid's size, whatever the map and D2
PAD = 1e-9  # relative padding of edge boxes and query boxes, far above rounding


@dataclass(frozen=True)
class EdgeGrid:
    """The index: `geo` = (x0, y0, h, pad), `dims` = (nx, ny), CSR `start`/`items`, `first[j]` =
    the lowest (i, j) cell of edge j's range, `owner[j]` = the obstacle edge j belongs to."""

    geo: np.ndarray
    dims: np.ndarray
    start: np.ndarray
    items: np.ndarray
    first: np.ndarray
    owner: np.ndarray

    @property
    def arrays(self) -> tuple:
        return (self.geo, self.dims, self.start, self.items, self.first, self.owner)

    @property
    def cell(self) -> float:
        return float(self.geo[2])


def cell_size(edges: Edges, d2: tuple[float, float]) -> float:
    """Half the geometric mean of D2's search range `d2` (a query of that radius reads 5 × 5 cells;
    the metrics' queries, about a path's clearance, far fewer), but no finer than one cell per
    edge over the edges' box."""
    seg = edges.segments
    if len(seg) == 0:
        return 1.0
    xs = np.concatenate([seg[:, AX], seg[:, BX]])
    ys = np.concatenate([seg[:, AY], seg[:, BY]])
    area = max(float(np.ptp(xs) * np.ptp(ys)), 1e-12)
    return max(0.5 * math.sqrt(d2[0] * d2[1]), math.sqrt(area / len(seg)))


def build_grid(edges: Edges, cell: float) -> EdgeGrid:
    """The grid of `edges` with cells of side `cell` (coarsened if it would exceed MAX_CELLS)."""
    seg = edges.segments
    m = len(seg)
    owner = np.repeat(np.arange(len(edges.offsets) - 1), np.diff(edges.offsets)).astype(np.int64)
    if m == 0:
        return EdgeGrid(
            geo=np.array([0.0, 0.0, 1.0, PAD]),
            dims=np.array([1, 1], dtype=np.int64),
            start=np.zeros(2, dtype=np.int64),
            items=np.zeros(0, dtype=np.int64),
            first=np.zeros((0, 2), dtype=np.int64),
            owner=owner,
        )
    lo = np.minimum(seg[:, [AX, AY]], seg[:, [BX, BY]])
    hi = np.maximum(seg[:, [AX, AY]], seg[:, [BX, BY]])
    scale = 1.0 + float(np.abs(np.concatenate([lo, hi])).max())
    pad = PAD * scale
    lo -= pad
    hi += pad
    x0, y0 = lo.min(axis=0) - pad
    span = hi.max(axis=0) + pad - (x0, y0)
    cell = float(cell)
    while math.ceil(span[0] / cell) * math.ceil(span[1] / cell) > MAX_CELLS:
        cell *= 2.0
    nx, ny = (max(1, math.ceil(s / cell)) for s in span)
    geo = np.array([x0, y0, cell, pad])
    dims = np.array([nx, ny], dtype=np.int64)
    ranges = _edge_ranges(lo, hi, geo, dims)
    start, items = _fill(ranges, nx, ny)
    return EdgeGrid(
        geo=geo,
        dims=dims,
        start=start,
        items=items,
        first=np.ascontiguousarray(ranges[:, :2]),
        owner=owner,
    )


@numba.njit(cache=True)
def _edge_ranges(lo, hi, geo, dims):
    out = np.empty((lo.shape[0], 4), dtype=np.int64)
    for j in range(lo.shape[0]):
        out[j, 0], out[j, 2] = axis_range(lo[j, 0], hi[j, 0], geo[0], geo[2], dims[0])
        out[j, 1], out[j, 3] = axis_range(lo[j, 1], hi[j, 1], geo[1], geo[2], dims[1])
    return out


@numba.njit(cache=True)
def _fill(ranges, nx, ny):
    counts = np.zeros(nx * ny + 1, dtype=np.int64)
    for j in range(ranges.shape[0]):
        for cj in range(ranges[j, 1], ranges[j, 3] + 1):
            for ci in range(ranges[j, 0], ranges[j, 2] + 1):
                counts[cj * nx + ci + 1] += 1
    start = np.cumsum(counts)
    items = np.empty(start[-1], dtype=np.int64)
    fill = start[:-1].copy()
    for j in range(ranges.shape[0]):
        for cj in range(ranges[j, 1], ranges[j, 3] + 1):
            for ci in range(ranges[j, 0], ranges[j, 2] + 1):
                c = cj * nx + ci
                items[fill[c]] = j
                fill[c] += 1
    return start, items


@numba.njit(cache=True, inline="always")
def axis_range(lo, hi, origin, cell, count):
    """The cells i, 0 ≤ i < count, whose span meets [lo, hi], as (first, last); (1, 0) if none
    (also for NaN). Monotone in lo and hi, so overlapping intervals get overlapping ranges."""
    a = (lo - origin) / cell
    b = (hi - origin) / cell
    if not (b >= 0.0 and a < count):
        return 1, 0
    first = 0 if a < 0.0 else int(a)
    last = count - 1 if b >= count else int(b)
    return first, last


@numba.njit(cache=True, inline="always")
def edges_in_box(grid, xlo, ylo, xhi, yhi, out):
    """Write into `out` (room for every edge) the edges whose cell range meets the box's, each
    once; return how many. Every edge whose bounding box meets the box is among them."""
    geo, dims, start, items, first, _ = grid
    nx = dims[0]
    i0, i1 = axis_range(xlo, xhi, geo[0], geo[2], nx)
    j0, j1 = axis_range(ylo, yhi, geo[1], geo[2], dims[1])
    m = 0
    for cj in range(j0, j1 + 1):
        for ci in range(i0, i1 + 1):
            c = cj * nx + ci
            for s in range(start[c], start[c + 1]):
                e = items[s]
                # Report an edge only in the first cell its range shares with the query's.
                if ci == max(first[e, 0], i0) and cj == max(first[e, 1], j0):
                    out[m] = e
                    m += 1
    return m


@numba.njit(cache=True, inline="always")
def edges_in_box_cached(grid, xlo, ylo, xhi, yhi, slack, box, out, m):
    """`edges_in_box` for a run of nearby queries: `out[:m]` lists the edges for `box`; if that
    box holds the query, the list serves it unchanged, else it is gathered again for the query
    widened by `slack` on every side (stored in `box`). Returns the new m; start with m < 0."""
    if m >= 0 and box[0] <= xlo and box[1] <= ylo and xhi <= box[2] and yhi <= box[3]:
        return m
    box[0] = xlo - slack
    box[1] = ylo - slack
    box[2] = xhi + slack
    box[3] = yhi + slack
    return edges_in_box(grid, box[0], box[1], box[2], box[3], out)


@numba.njit(cache=True, inline="always")
def padded(grid, r, x, y):
    """r, padded against rounding for a query about (x, y)."""
    return r + grid[0][3] * (1.0 + abs(x) + abs(y) + r)


@numba.njit(cache=True, inline="always")
def edges_near(grid, x, y, r, out):
    """`edges_in_box` for the box of the disc of radius r about (x, y), padded against rounding:
    every edge within r of the point is among them."""
    r = padded(grid, r, x, y)
    return edges_in_box(grid, x - r, y - r, x + r, y + r, out)


@numba.njit(cache=True)
def edges_within(grid, seg, x, y, r, out):
    """Exactly the edges at distance ≤ r from (x, y) (squared distances compared), in `out`."""
    m = edges_near(grid, x, y, r, out)
    k = 0
    for s in range(m):
        e = out[s]
        if point_edge_dist_sq(x, y, seg, e) <= r * r:
            out[k] = e
            k += 1
    return k


@numba.njit(cache=True, inline="always")
def nearest_edge_dist_sq(grid, seg, x, y, guess, out):
    """The least squared distance from (x, y) to any edge (inf without edges): the minimum over
    the edges near the point, widening the search from `guess` (a likely upper bound on the
    distance, e.g. the last point's clearance plus the step) until the nearest lies within it."""
    geo, dims = grid[0], grid[1]
    if seg.shape[0] == 0 or abs(x) == math.inf or abs(y) == math.inf:
        return math.inf
    if x != x or y != y:  # NaN: no distance, and the widening below would never stop
        return math.nan
    gx0, gy0, h = geo[0], geo[1], geo[2]
    gx1 = gx0 + dims[0] * h
    gy1 = gy0 + dims[1] * h
    r = guess if guess > 0.0 else h
    while True:
        m = edges_near(grid, x, y, r, out)
        best = math.inf
        for s in range(m):
            best = min(best, point_edge_dist_sq(x, y, seg, out[s]))
        if best <= r * r or (x - r <= gx0 and y - r <= gy0 and x + r >= gx1 and y + r >= gy1):
            return best
        # The nearest edge so far is within its own distance (a hair more than its rounded root).
        r = 2.0 * r if best == math.inf else math.sqrt(best) * (1.0 + PAD)


@numba.njit(cache=True)
def inside_any_obstacle(grid, seg, boxes, x, y, out, parity):
    """True if (x, y) is strictly inside some obstacle: the crossing-number test of
    `navopt.geometry.workspace.point_in_obstacle` (same formula, same bounding-box gate), over the
    edges the ray from the point towards +x can cross. `parity` is all False on entry and on
    return."""
    # The edge boxes' padding covers a crossing abscissa that rounds past its edge's box.
    m = edges_in_box(grid, x, y, math.inf, y, out)
    for s in range(m):
        e = out[s]
        i = grid[5][e]
        if not (boxes[i, 0] <= x <= boxes[i, 2] and boxes[i, 1] <= y <= boxes[i, 3]):
            continue
        ax, ay = seg[e, AX], seg[e, AY]
        bx, by = seg[e, BX], seg[e, BY]
        if (ay > y) != (by > y) and x < ax + (y - ay) * (bx - ax) / (by - ay):
            parity[i] = not parity[i]
    inside = False
    for s in range(m):
        i = grid[5][out[s]]
        inside = inside or parity[i]
        parity[i] = False
    return inside
