"""The reference optimum a navigated path is compared against: the shortest collision-free path from
start to goal, optionally keeping a clearance c from every obstacle and from the bounds walls.

A shortest path among polygons bends only at convex obstacle vertices and leaves each bend along a
line tangent to the obstacle there, so the graph's nodes are start, goal and the convex outline
vertices (a hole ring's are the hole polygon's reflex ones; where obstacles touch at a point, each
obstacle wedge there), and only tangent segments are tested for visibility. A* (the straight
distance to the goal is a consistent heuristic) builds the graph lazily, in one compiled loop: a
vertex's tangent segments are found when it is settled, and only those through which a path could
beat the goal's best so far are pushed; a segment is tested when it is popped (once its point is
settled, the rest of its segments never are), or, once the heap holds _LAZY_ROOM entries a point,
when it is pushed (holding every untested segment took 4.7 GB on a 1024² city), against a grid of
the free region's outline edges, exactly (navopt.geometry.predicates: a segment that runs along a
wall or through other corners, as on every pixel map, is decided as surely as any other), and by
`shapely.covers` only where it meets a point the outline passes twice. It stops when the goal is
settled.
That gives the exact optimum of the polygonal free region, the same as Dijkstra on the whole
tangent graph, without its N × N arrays (the 4,304-edge city of benchmarks/city.py at c = 0.5
has 38,000 outline vertices).

With c > 0 the obstacles are buffered with QUAD_SEGS segments per quarter circle, the walls move in
by c, and the buffer distance is c·INFLATION rather than c so that every chord of the buffered
outline, not just its vertices, keeps at least c from the obstacle. GEOS splits a corner's arc into
round(angle / quantum) equal chords (quantum = π / (2·QUAD_SEGS)), so one chord can span up to 1.5
quanta, not 1; a chord spanning φ dips to r·cos(φ / 2), hence
INFLATION = 1 / cos(3π / (8·QUAD_SEGS)). The optimum then exceeds the true one, which follows
circular arcs, by at most what the 0.27 % larger radius adds.

Start and goal must lie in that free region: one closer than c to an obstacle (or within the
buffer's 0.27 % overshoot) or to a wall raises `ValueError` rather than silently leaving the start
region through the margin, because such a reference would not honour the clearance it claims.
With an `arrival` radius the clearance is waived within that distance of the goal (a navigated
path stops within Tol of it), so there the goal needs only to be outside the obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import numba
import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from navopt.geometry.predicates import orient
from navopt.geometry.spatial import axis_range, build_grid, cell_size
from navopt.geometry.workspace import AX, AY, BX, BY, pack_edges

if TYPE_CHECKING:  # the scenario is built above the geometry; only its type is named here
    from navopt.scenario import Scenario

QUAD_SEGS = 16
# Buffer distance per unit of clearance: the outline then circumscribes the true offset curve.
INFLATION = 1.0 / math.cos(3 * math.pi / (8 * QUAD_SEGS))
# Relative slack of the tangent test: keeping a near-tangent pair only costs one visibility test.
_TANGENT_TOL = 1e-9
# Relative shrink of the clearance a path is compared at, so that rounding never puts the path's
# own nearest point inside the buffered outline (against_optimum).
_MARGIN = 1e-9


class NoPathError(ValueError):
    """Start and goal lie in different components of the free region."""


@dataclass(frozen=True)
class OptimalPath:
    """The optimum as a polyline from start to goal; `clearance` is measured on `points`, the least
    distance to any obstacle (inf without obstacles), not the clearance that was asked for."""

    points: np.ndarray
    length: float
    clearance: float


def shortest_path(
    scenario: Scenario, clearance: float = 0.0, start=None, *, arrival: float = 0.0
) -> OptimalPath:
    """The shortest path inside the bounds that keeps at least `clearance` from obstacles and walls
    (touching them when `clearance` is 0), from `start` (default: the scenario's) to the goal.
    Within `arrival` of the goal the clearance is waived (only the obstacles themselves block):
    a robot that comes that close has arrived, and a goal nearer than `clearance` to an obstacle
    is still reachable. Results are cached per scenario data, start, clearance and arrival."""
    for name, value in (("clearance", clearance), ("arrival", arrival)):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {value}")
    bounds, obstacles_wkb = _for_disc(scenario)
    key = (
        bounds,
        tuple(map(float, scenario.start if start is None else start)),
        tuple(map(float, scenario.goal)),
        obstacles_wkb,
    )
    return _solve(*key, float(clearance), float(arrival) if clearance > 0 else 0.0)


def _for_disc(scenario: Scenario) -> tuple[tuple[float, ...], tuple[bytes, ...]]:
    """The bounds and obstacles (WKB) that the centre of the scenario's robot keeps out of: its
    own for a point robot; for a disc of radius R, the bounds shrunk and the obstacles buffered by
    R·(1 − _MARGIN). That polygonal buffer lies inside the true offset (GEOS's chords cut its
    arcs), so a path keeping R lies in the free region and no length ratio falls below 1; its
    optimum is at most what the chords' 0.27 % dip shortens the arcs by below the disc's."""
    bounds = tuple(map(float, scenario.bounds))
    obstacles_wkb = tuple(shapely.to_wkb(scenario.obstacles))
    radius = float(scenario.robot_radius)
    if radius == 0:
        return bounds, obstacles_wkb
    return _buffered(bounds, obstacles_wkb, radius * (1 - _MARGIN))


@lru_cache(maxsize=8)
def _buffered(bounds, obstacles_wkb, r) -> tuple[tuple[float, ...], tuple[bytes, ...]]:
    xmin, ymin, xmax, ymax = bounds
    grown = shapely.buffer(shapely.from_wkb(list(obstacles_wkb)), r, quad_segs=QUAD_SEGS)
    return (xmin + r, ymin + r, xmax - r, ymax - r), tuple(shapely.to_wkb(grown))


def free_part(bounds, blocked: BaseGeometry, start, goal) -> BaseGeometry | None:
    """The part of the free region (the bounds minus `blocked`) that holds `start`, or None if
    `goal` lies in another part: whether the goal can be reached at all, decided exactly."""
    a, b = shapely.points([start, goal])
    for part in shapely.get_parts(shapely.box(*bounds).difference(blocked)):
        if part.contains(a):
            return part if part.contains(b) else None
    return None


def optimal_length(scenario: Scenario, clearance: float = 0.0) -> float:
    return shortest_path(scenario, clearance).length


@lru_cache(maxsize=128)
def _solve(
    bounds: tuple[float, ...],
    start: tuple[float, float],
    goal: tuple[float, float],
    obstacles_wkb: tuple[bytes, ...],
    clearance: float,
    arrival: float,
) -> OptimalPath:
    region = _region(bounds, goal, obstacles_wkb, clearance, arrival)
    for name, xy in (("start", start), ("goal", goal)):
        _check_free(name, xy, region, clearance)
    points = np.vstack([start, goal, region.vertices])
    order = _search(points, region)
    if order is None:
        raise NoPathError(
            f"no path from start {start} to goal {goal} keeps clearance {clearance} "
            "from the obstacles and walls"
        )
    path = points[order[::-1]]
    path.setflags(write=False)  # the cached result is shared between callers
    return OptimalPath(
        points=path,
        length=float(np.hypot(*np.diff(path, axis=0).T).sum()),
        clearance=float(shapely.distance(shapely.linestrings(path), region.obstacles))
        if not region.obstacles.is_empty
        else math.inf,
    )


@dataclass(frozen=True)
class _Region:
    """The free region of one clearance, and its graph's corners and outline index: what every
    start shares (against_optimum asks from the scenario's start and from a path's last point)."""

    obstacles: BaseGeometry
    room: BaseGeometry
    blocked: BaseGeometry
    free: BaseGeometry
    vertices: np.ndarray
    before: np.ndarray
    after: np.ndarray
    outline: tuple


@lru_cache(maxsize=16)
def _region(
    bounds: tuple[float, ...],
    goal: tuple[float, float],
    obstacles_wkb: tuple[bytes, ...],
    clearance: float,
    arrival: float,
) -> _Region:
    obstacles = shapely.union_all(shapely.from_wkb(list(obstacles_wkb)))
    room = _shrunk_box(bounds, clearance)
    blocked = (
        shapely.buffer(obstacles, clearance * INFLATION, quad_segs=QUAD_SEGS)
        if clearance > 0
        else obstacles
    )
    if clearance > 0 and arrival > 0:
        # The arrival disc, circumscribed like the buffer (INFLATION), so that it holds the
        # true disc and a path that arrives within `arrival` lies in the free region.
        disc = shapely.buffer(shapely.Point(goal), arrival * INFLATION, quad_segs=QUAD_SEGS)
        blocked = shapely.union(shapely.difference(blocked, disc), obstacles)
        room = shapely.union(room, shapely.intersection(disc, shapely.box(*bounds)))
    # A shortest path bends only at convex corners of what blocks it, and the walls block too:
    # the outside of the room counts as blocked. A box room adds no such corner (its own are
    # reflex from outside); a room that an arrival disc bulges out of adds the bulge's corners.
    xmin, ymin, xmax, ymax = bounds
    pad = max(xmax - xmin, ymax - ymin)
    outside = shapely.box(xmin - pad, ymin - pad, xmax + pad, ymax + pad).difference(room)
    blocked = shapely.union(blocked, outside)
    free = room.difference(blocked)
    shapely.prepare(free)
    return _Region(obstacles, room, blocked, free, *_corners(blocked, room), _outline_grid(free))


def _shrunk_box(bounds: tuple[float, ...], clearance: float) -> BaseGeometry:
    xmin, ymin, xmax, ymax = bounds
    if 2 * clearance >= min(xmax - xmin, ymax - ymin):
        raise ValueError(f"clearance {clearance} leaves no room inside the bounds {bounds}")
    return shapely.box(xmin + clearance, ymin + clearance, xmax - clearance, ymax - clearance)


def _check_free(name: str, xy: tuple[float, float], region: _Region, clearance: float) -> None:
    point = shapely.Point(xy)
    if not region.room.covers(point):
        raise ValueError(f"{name} {xy} is closer than clearance {clearance} to the bounds walls")
    if region.blocked.contains(point):  # on the outline is allowed: at clearance exactly
        raise ValueError(
            f"{name} {xy} is {shapely.distance(point, region.obstacles):.6g} from an obstacle, "
            f"within clearance {clearance} (polygonal offset {clearance * INFLATION:.6g})"
        )


def _corners(blocked: BaseGeometry, room: BaseGeometry) -> tuple[np.ndarray, ...]:
    """The convex corners of the blocked region that lie in the room (interior angle below 180°
    on the obstacle side, up to a relative _TANGENT_TOL, so that a corner too flat to tell stays),
    each with the ends of its two edges (the tangent test needs them). A shortest path never
    bends at a reflex vertex. Hole rings count: they bound free space, and their convex corners
    are the hole polygon's reflex ones. Where the outline passes a point more than once (a
    pinch: obstacles that touch there, say diagonal cells of a grid map) the obstacle round it
    is several wedges, each a corner of its own, whichever ring each edge belongs to."""
    _, xy, before, after = _ring_vertices(blocked)
    # Round each point, its passes' edges by direction: the obstacle lies left of each ring, so
    # the wedge counterclockwise from an outgoing edge up to the next edge round the point is
    # obstacle (at a single pass, up to the pass's own incoming edge).
    ends = np.concatenate([after, before])
    around = np.concatenate([xy, xy])
    toward = xy[ends] - around
    following = _same_point_cycles(around, np.arctan2(toward[:, 1], toward[:, 0]))
    first, last = xy[after], xy[ends[following[: len(xy)]]]
    u, w = first - xy, last - xy
    turn = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]  # > 0: an obstacle wedge below 180°
    scale = np.hypot(u[:, 0], u[:, 1]) * np.hypot(w[:, 0], w[:, 1])
    keep = turn >= -_TANGENT_TOL * scale
    keep[keep] = shapely.intersects_xy(room, *xy[keep].T)  # a point intersects what covers it
    return xy[keep], first[keep], last[keep]


def _ring_vertices(geometry: BaseGeometry) -> tuple:
    """The geometry's polygons, turned so that each lies left of its rings (shells
    counterclockwise, holes clockwise), and their ring vertices in ring order without the
    closing repeat, with the index of each one's neighbour before and after it on its ring."""
    polygons = shapely.orient_polygons(shapely.get_parts(geometry))
    xy, ring = shapely.get_coordinates(shapely.get_rings(polygons), return_index=True)
    closing = np.r_[ring[1:] != ring[:-1], True]
    xy, ring = xy[~closing], ring[~closing]
    index = np.arange(len(ring))
    first = np.searchsorted(ring, ring)
    size = np.bincount(ring)[ring] if len(ring) else ring
    return (
        polygons,
        xy,
        first + (index - first - 1) % size,
        first + (index - first + 1) % size,
    )


def _search(points: np.ndarray, region: _Region) -> list[int] | None:
    """A* from point 0 to point 1 over the tangent visibility graph, built lazily (`_astar`): a
    point's tangent segments are found when it is settled and pushed untested; a segment is
    tested against a grid of the free region's outline (`_visibility`) when it is popped, so
    most segments to a point are never tested once the point is settled; the goal's, and every
    segment once the heap holds _LAZY_ROOM entries a point, are tested when pushed. The few the
    grid cannot decide (they meet a pinch) go to `shapely.covers`, here, between two calls of
    `_astar`. The
    Euclidean distance to the goal is consistent, so the first visible segment popped for a
    point gives its shortest length, and A* settles the goal at the same distance as Dijkstra
    on the whole graph. Returns the point indices from goal back to start, or None if the goal
    cannot be reached."""
    n = len(points)
    # The corners in the order of the point grid's cells, so that a cell's are adjacent in memory;
    # the grid's cells stay, its items are renumbered (start and goal keep 0 and 1).
    geo, dims, start, items = _point_cells(points)
    corner = items >= 2
    kept = items[corner] - 2
    cells = geo, dims, start, np.where(corner, np.cumsum(corner) + 1, items)
    points = np.vstack([points[:2], points[2:][kept]])
    unit_before = _unit(region.before[kept] - points[2:])
    unit_after = _unit(region.after[kept] - points[2:])
    heuristic = np.hypot(*(points - points[1]).T)
    dist = np.full(n, np.inf)
    pred = np.full(n, -1)
    done = np.zeros(n, dtype=bool)
    dist[0] = 0.0
    heap = _Heap.empty(_HEAP_ROOM * n + 16)
    heap.push(heuristic[0], 0, -1, 0.0)
    verdict = 0
    while True:
        code = _astar(
            verdict, _LAZY_ROOM * n, points, heuristic, unit_before, unit_after, cells,
            *region.outline, dist, pred, done, *heap.arrays,
        )  # fmt: skip
        verdict = 0
        if code == _GROW:
            heap = heap.grown()
        elif code == _UNSURE:
            u, v = heap.unverified()
            segment = shapely.linestrings([points[u], points[v]])
            verdict = 1 if shapely.covers(region.free, segment) else -1
        else:
            break
    if not np.isfinite(dist[1]):
        return None
    order = [1]
    while order[-1] != 0:
        order.append(int(pred[order[-1]]))
    return [i if i < 2 else 2 + int(kept[i - 2]) for i in order]


_FINISHED, _UNSURE, _GROW = 0, 1, 2
# The heap's first room, in entries per point; it doubles when a settled point might overfill it.
_HEAP_ROOM = 4
# Entries a point up to which segments are pushed untested; beyond, each is tested when pushed.
_LAZY_ROOM = 8


@dataclass
class _Heap:
    """A binary min-heap of A* entries, on arrays that `_astar` keeps between its calls: key
    (length so far + heuristic), point, the point it comes from if that segment is still to be
    tested (else -1), length so far. `size` holds the entry count; `pending` the origin and
    point of an entry popped unverified, and `pending_length` its length."""

    key: np.ndarray
    point: np.ndarray
    origin: np.ndarray
    length: np.ndarray
    size: np.ndarray
    pending: np.ndarray
    pending_length: np.ndarray

    @classmethod
    def empty(cls, capacity: int) -> _Heap:
        return cls(
            np.empty(capacity),
            np.empty(capacity, dtype=np.int64),
            np.empty(capacity, dtype=np.int64),
            np.empty(capacity),
            np.zeros(1, dtype=np.int64),
            np.zeros(2, dtype=np.int64),
            np.zeros(1),
        )

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        return (
            self.key, self.point, self.origin, self.length,
            self.size, self.pending, self.pending_length,
        )  # fmt: skip

    def push(self, key: float, point: int, origin: int, length: float) -> None:
        _heap_push(self.key, self.point, self.origin, self.length, self.size, key, point, origin,
                   length)  # fmt: skip

    def grown(self) -> _Heap:
        """The same entries with twice the room."""
        size = int(self.size[0])
        bigger = _Heap.empty(2 * len(self.key))
        for old, new in zip(self.arrays[:4], bigger.arrays[:4], strict=True):
            new[:size] = old[:size]
        bigger.size[:] = self.size
        return bigger

    def unverified(self) -> tuple[int, int]:
        return int(self.pending[0]), int(self.pending[1])


@numba.njit(cache=True)
def _astar(
    verdict, lazy, points, heuristic, unit_before, unit_after, cells, seg, wedge, succ, pinch, grid,
    dist, pred, done, key, point, origin, length, size, pending, pending_length,
):  # fmt: skip
    """Run A* (segments pushed untested while the heap holds fewer than `lazy` entries) until
    the goal is settled or the heap is empty (_FINISHED), a segment that the outline grid cannot
    decide is popped (_UNSURE: its ends are left in `pending`, and the next call brings its
    `verdict`: 1 visible, -1 not), or the heap might not hold the next settled point's segments
    (_GROW)."""
    n = points.shape[0]
    near, through = np.empty(n, dtype=np.int64), np.empty(n)  # one settled point's edges
    one = np.empty(1, dtype=np.int64)
    v = -1
    if verdict > 0:  # the edge _UNSURE left is visible: it settles its point
        v = pending[1]
        dist[v], pred[v] = pending_length[0], pending[0]
    while True:
        if v >= 0:  # settle v
            if v == 1:
                return _FINISHED
            done[v] = True
            m = _shorter_tangents(v, points, unit_before, unit_after, done, dist, heuristic,
                                  cells, near, through)  # fmt: skip
            for k in range(m):
                w, d = near[k], through[k]
                # The goal's edges are tested at once (its length bounds the rest), and every
                # edge once the heap holds _LAZY_ROOM entries a point (it holds each untested).
                if w == 1 or size[0] >= lazy:
                    one[0] = w
                    seen = _visibility(v, one, points, seg, wedge, succ, pinch, grid)[0]
                    if seen < 0:
                        continue
                    if seen > 0:
                        dist[w], pred[w] = d, v
                        _heap_push(key, point, origin, length, size, d + heuristic[w], w, -1, d)
                        continue
                _heap_push(key, point, origin, length, size, d + heuristic[w], w, v, d)
            v = -1
        if size[0] == 0:
            return _FINISHED
        if size[0] + n > key.shape[0]:
            return _GROW
        d, w, u = _heap_pop(key, point, origin, length, size)
        if done[w] or d > dist[w]:
            continue
        if u < 0:
            v = w  # verified when pushed
            continue
        one[0] = w
        seen = _visibility(u, one, points, seg, wedge, succ, pinch, grid)[0]
        if seen < 0:
            continue
        if seen == 0:
            pending[0], pending[1], pending_length[0] = u, w, d
            return _UNSURE
        dist[w], pred[w] = d, u
        v = w


@numba.njit(cache=True, inline="always")
def _before(key, point, i, j):
    """Whether heap entry i comes before entry j: by key, ties by point (as tuples would)."""
    return key[i] < key[j] or (key[i] == key[j] and point[i] < point[j])


@numba.njit(cache=True)
def _heap_swap(key, point, origin, length, i, j):
    key[i], key[j] = key[j], key[i]
    point[i], point[j] = point[j], point[i]
    origin[i], origin[j] = origin[j], origin[i]
    length[i], length[j] = length[j], length[i]


@numba.njit(cache=True)
def _heap_push(key, point, origin, length, size, k, v, u, d):
    i = size[0]
    size[0] += 1
    key[i], point[i], origin[i], length[i] = k, v, u, d
    while i > 0:
        parent = (i - 1) // 2
        if not _before(key, point, i, parent):
            break
        _heap_swap(key, point, origin, length, i, parent)
        i = parent


@numba.njit(cache=True)
def _heap_pop(key, point, origin, length, size):
    """Remove the first entry; its length so far, point and origin."""
    out = length[0], point[0], origin[0]
    size[0] -= 1
    last = size[0]
    if last > 0:
        _heap_swap(key, point, origin, length, 0, last)
        i = 0
        while True:
            first, left, right = i, 2 * i + 1, 2 * i + 2
            if left < last and _before(key, point, left, first):
                first = left
            if right < last and _before(key, point, right, first):
                first = right
            if first == i:
                break
            _heap_swap(key, point, origin, length, i, first)
            i = first
    return out


# Points per cell of the grid `_shorter_tangents` walks: fewer cells to test, or fewer points.
_POINTS_PER_CELL = 16


def _point_cells(points: np.ndarray) -> tuple:
    """The points bucketed in a grid of square cells (about _POINTS_PER_CELL each): origin and
    side, columns and rows, and each cell's point indices (cell c holds
    items[start[c]:start[c + 1]])."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    side = max(math.sqrt(float(np.prod(hi - lo)) * _POINTS_PER_CELL / len(points)), 1e-300)
    side = max(side, float((hi - lo).max()) / 1024, 1e-300)  # a thin map: at most 1024 columns
    dims = np.maximum(np.ceil((hi - lo) / side).astype(np.int64), 1)
    ij = np.minimum(((points - lo) / side).astype(np.int64), dims - 1)
    cell = ij[:, 1] * dims[0] + ij[:, 0]
    items = np.argsort(cell, kind="stable")
    start = np.searchsorted(cell[items], np.arange(dims[0] * dims[1] + 1))
    return np.array([lo[0], lo[1], side]), dims, start, items


def _unit(towards: np.ndarray) -> np.ndarray:
    norm = np.hypot(towards[:, 0], towards[:, 1])
    return towards / np.where(norm > 0, norm, 1.0)[:, None]


@numba.njit(cache=True)
def _shorter_tangents(
    u, points, unit_before, unit_after, done, dist, heuristic, cells, near, through
):
    """The unsettled points v whose segment to u is tangent at each obstacle-vertex end (both ring
    neighbours of the vertex lie on one side of the line, up to _TANGENT_TOL; points 0 and 1,
    start and goal, are free ends) and would shorten v's path, and a path to the goal through v
    (by the heuristic) the goal's, with the length through u: only such segments can be edges
    of a shortest path, and only these need a visibility test. A grid cell is skipped that lies
    wholly where the line from corner u splits its neighbours (at a corner of a buffered arc
    nearly all of them), or wholly so far from u and the goal that no path through it is
    shorter than the goal's. They go to `near` and their lengths to `through`; returns how many."""
    m = 0
    ux, uy = points[u, 0], points[u, 1]
    geo, dims, start, items = cells
    gx, gy, bound = points[1, 0], points[1, 1], (dist[1] - dist[u]) * (1 + 1e-9)  # rounding
    block = _BLOCK * geo[2]
    for bj in range((dims[1] + _BLOCK - 1) // _BLOCK):
        for bi in range((dims[0] + _BLOCK - 1) // _BLOCK):
            if _skipped(u, ux, uy, bi, bj, block, geo, gx, gy, bound, unit_before, unit_after):
                continue
            for j in range(bj * _BLOCK, min((bj + 1) * _BLOCK, dims[1])):
                for i in range(bi * _BLOCK, min((bi + 1) * _BLOCK, dims[0])):
                    c = j * dims[0] + i
                    if start[c] == start[c + 1] or _skipped(
                        u, ux, uy, i, j, geo[2], geo, gx, gy, bound, unit_before, unit_after
                    ):
                        continue
                    m = _tangents_in_cell(u, c, points, unit_before, unit_after, done, dist,
                                          heuristic, start, items, near, through, m)  # fmt: skip
    return m


# Side of the blocks of point-grid cells that `_shorter_tangents` skips whole where it can.
_BLOCK = 4


@numba.njit(cache=True, inline="always")
def _skipped(u, ux, uy, i, j, side, geo, gx, gy, bound, unit_before, unit_after):
    """Whether the square (i, j) of `side` (a grid cell or a block of them) holds no tangent
    candidate of u that could shorten the goal's path: the line from corner u to any point of
    it splits u's neighbours (`_disc_split`), or u's path plus the way through it to the goal
    is longer than `bound` (the goal's length less u's)."""
    half = 0.5 * side
    radius = half * 1.5  # > the half-diagonal, so the disc holds the square and its rounding
    mx = geo[0] + i * side + half - ux
    my = geo[1] + j * side + half - uy
    if u >= 2 and _disc_split(mx, my, radius, unit_before[u - 2], unit_after[u - 2]):
        return True
    return math.hypot(mx, my) + math.hypot(mx + ux - gx, my + uy - gy) - 2 * radius > bound


@numba.njit(cache=True)
def _tangents_in_cell(u, c, points, unit_before, unit_after, done, dist, heuristic, start, items,
                      near, through, m):  # fmt: skip
    """Append cell c's candidates to near/through from index m; the new count."""
    ux, uy = points[u, 0], points[u, 1]
    for s in range(start[c], start[c + 1]):
        v = items[s]
        if v == u or done[v]:
            continue
        vx, vy = points[v, 0], points[v, 1]
        if u >= 2 and _split(vx - ux, vy - uy, unit_before[u - 2], unit_after[u - 2]):
            continue
        if v >= 2 and _split(ux - vx, uy - vy, unit_before[v - 2], unit_after[v - 2]):
            continue
        lo, hi = min(u, v), max(u, v)  # the same rounding whichever end is settled first
        d = dist[u] + math.hypot(points[hi, 0] - points[lo, 0], points[hi, 1] - points[lo, 1])
        if d < dist[v] and d + heuristic[v] < dist[1]:
            near[m] = v
            through[m] = d
            m += 1
    return m


@numba.njit(cache=True, inline="always")
def _disc_split(mx, my, radius, unit_before, unit_after):
    """Whether every direction into the disc of `radius` round (mx, my) (relative to a corner)
    certainly splits the corner's ring neighbours (`_split`): each side is linear in the
    direction with a unit normal, so it moves by at most `radius` across the disc, and the
    tolerance, at most _TANGENT_TOL · (|mx| + |my| + 2 radius), is doubled against rounding."""
    tol = 2 * _TANGENT_TOL * (abs(mx) + abs(my) + 2 * radius) + 1e-300
    side_before = mx * unit_before[1] - my * unit_before[0]
    side_after = mx * unit_after[1] - my * unit_after[0]
    reach = radius + tol
    return (side_before > reach and side_after < -reach) or (
        side_before < -reach and side_after > reach
    )


@numba.njit(cache=True, inline="always")
def _split(dx, dy, unit_before, unit_after):
    """Whether the line along (dx, dy) through a corner separates its two ring neighbours."""
    tol = _TANGENT_TOL * (abs(dx) + abs(dy))  # ≥ the tolerance relative to |(dx, dy)|
    side_before = dx * unit_before[1] - dy * unit_before[0]
    side_after = dx * unit_after[1] - dy * unit_after[0]
    return (side_before > tol and side_after < -tol) or (side_before < -tol and side_after > tol)


def _outline_grid(free: BaseGeometry) -> tuple:
    """The free region's outline edges, every ring turned so that the free region lies on its
    left (navopt.geometry.workspace's `Edges.segments`); for the start of each, the point and
    the ring's vertices before and after it (wx, wy, px, py, qx, qy); the edge that starts at
    its end; whether it is a pinch, a point the outline passes more than once; and the edges'
    navopt.geometry.spatial grid, about one edge per cell (`EdgeGrid.arrays`)."""
    polygons, xy, before, after = _ring_vertices(free)
    edges = pack_edges(list(polygons))
    return (
        edges.segments,
        np.column_stack([xy, xy[before], xy[after]]),
        after,
        _same_point_cycles(xy, np.zeros(len(xy))) != np.arange(len(xy)),
        build_grid(edges, cell_size(edges, (0.0, 0.0))).arrays,
    )


def _same_point_cycles(xy: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """For each point, the index of the next one equal to it by increasing `angle`, cycling
    (itself if none is)."""
    order = np.lexsort((angle, xy[:, 1], xy[:, 0]))
    ordered = xy[order]
    first = np.r_[True, np.any(ordered[1:] != ordered[:-1], axis=1)]
    last = np.r_[first[1:], True]
    group_start = order[np.maximum.accumulate(np.where(first, np.arange(len(xy)), 0))]
    cycle = np.empty(len(xy), dtype=np.int64)
    cycle[order] = np.where(last, group_start, np.roll(order, -1))
    return cycle


@numba.njit(cache=True)
def _visibility(u, near, points, seg, wedge, succ, pinch, grid):
    """For each segment from point u to a point of `near`, exactly (navopt.geometry.predicates):
    -1 if it leaves the free region, 1 if it lies in it (on its outline counts), 0 where only
    shapely can tell (it meets a pinch or a spike of the outline). The outline edges of the grid
    cells it spans cut it where they meet it (`_meets`); it lies in the free region if it crosses
    none of them and, at every point where it meets one, goes on into the free side: each piece
    between two such points is free, and so is the first, since a corner end is itself an
    outline vertex it meets (it must be found so), and a start or goal is free."""
    out = np.zeros(near.shape[0], dtype=np.int8)
    geo, dims, start, items = grid[0], grid[1], grid[2], grid[3]
    x0, y0, h = geo[0], geo[1], geo[2]
    ax, ay = points[u, 0], points[u, 1]
    for k in range(near.shape[0]):
        v = near[k]
        bx, by = points[v, 0], points[v, 1]
        verdict, met_a, met_b = _FREE, u < 2, v < 2
        # Walk the grid columns the segment spans; in each, the rows its y range there spans.
        lox, hix = min(ax, bx), max(ax, bx)
        ilo, ihi = axis_range(lox, hix, x0, h, dims[0])
        for i in range(ilo, ihi + 1):
            cx0 = max(x0 + i * h, lox)
            cx1 = min(x0 + (i + 1) * h, hix)
            if bx != ax:
                ya = ay + (cx0 - ax) / (bx - ax) * (by - ay)
                yb = ay + (cx1 - ax) / (bx - ax) * (by - ay)
            else:
                ya, yb = ay, by
            jlo, jhi = axis_range(min(ya, yb), max(ya, yb), y0, h, dims[1])
            for j in range(jlo, jhi + 1):
                c = j * dims[0] + i
                for s in range(start[c], start[c + 1]):
                    met, at_a, at_b = _meets(ax, ay, bx, by, items[s], seg, wedge, succ, pinch)
                    verdict = max(verdict, met)
                    met_a, met_b = met_a or at_a, met_b or at_b
                    if verdict == _BLOCKED:
                        break
                if verdict == _BLOCKED:
                    break
            if verdict == _BLOCKED:
                break
        if verdict == _FREE and not (met_a and met_b):
            verdict = _OPEN  # a corner end not on the outline: rounding moved it
        out[k] = 1 if verdict == _FREE else (-1 if verdict == _BLOCKED else 0)
    return out


# How a segment meets the outline, from best to worst (the worst of several is their max):
# free, open (only shapely can tell), blocked.
_FREE, _OPEN, _BLOCKED = 0, 1, 2


@numba.njit(cache=True, inline="always")
def _meets(ax, ay, bx, by, e, seg, wedge, succ, pinch):
    """How segment a–b meets outline edge e, c–d (free on its left): _BLOCKED if it crosses it or
    goes from where it meets it into the blocked side, _OPEN if it meets it at a pinch
    or a spike, else _FREE; and whether it meets the edge at a, and at b."""
    cx, cy, dx, dy = seg[e, AX], seg[e, AY], seg[e, BX], seg[e, BY]
    oc = orient(ax, ay, bx, by, cx, cy)
    od = orient(ax, ay, bx, by, dx, dy)
    if oc * od > 0:
        return _FREE, False, False
    if oc * od < 0:  # c and d on either side of the line through a and b
        oa = orient(cx, cy, dx, dy, ax, ay)
        ob = orient(cx, cy, dx, dy, bx, by)
        if oa * ob > 0:
            return _FREE, False, False
        if oa * ob < 0:
            return _BLOCKED, False, False  # a proper crossing
        # a (or b) lies inside the edge: the segment must go on to its left
        if oa == 0:
            return (_FREE if ob > 0 else _BLOCKED), True, False
        return (_FREE if oa > 0 else _BLOCKED), False, True
    verdict, met_a, met_b = _FREE, False, False
    if oc == 0 and _within(ax, ay, bx, by, cx, cy):
        verdict, met_a, met_b = _at_vertex(ax, ay, bx, by, e, wedge, pinch)
    if od == 0 and _within(ax, ay, bx, by, dx, dy):
        met, at_a, at_b = _at_vertex(ax, ay, bx, by, succ[e], wedge, pinch)
        verdict, met_a, met_b = max(verdict, met), met_a or at_a, met_b or at_b
    if oc == 0 and od == 0:  # the edge lies along the segment's line: it may hold an end
        met_a = met_a or _within(cx, cy, dx, dy, ax, ay)
        met_b = met_b or _within(cx, cy, dx, dy, bx, by)
    return verdict, met_a, met_b


@numba.njit(cache=True, inline="always")
def _at_vertex(ax, ay, bx, by, k, wedge, pinch):
    """Segment a–b meets outline vertex k: towards each end it does not end at, it must go on
    into the vertex's free wedge (`_into_free`). At a pinch the free side is several wedges,
    some of one polygon's rings, some of another's: shapely decides."""
    wx, wy = wedge[k, 0], wedge[k, 1]
    at_a = wx == ax and wy == ay
    at_b = wx == bx and wy == by
    if pinch[k]:
        return _OPEN, at_a, at_b
    w = wedge[k]
    verdict = _FREE
    if not at_a:
        verdict = _into_free(w[0], w[1], w[2], w[3], w[4], w[5], ax, ay)
    if not at_b:
        verdict = max(verdict, _into_free(w[0], w[1], w[2], w[3], w[4], w[5], bx, by))
    return verdict, at_a, at_b


@numba.njit(cache=True, inline="always")
def _into_free(wx, wy, px, py, qx, qy, tx, ty):
    """Whether the direction from outline vertex w towards t lies in the closed free wedge there,
    the one from w–q counterclockwise to w–p (the free region lies left of p → w → q)."""
    turn = orient(px, py, wx, wy, qx, qy)
    s_q = orient(wx, wy, qx, qy, tx, ty)
    s_p = orient(wx, wy, px, py, tx, ty)
    if turn > 0:  # a wedge below 180°
        return _FREE if s_q >= 0 and s_p <= 0 else _BLOCKED
    if turn < 0:  # above 180°: all but the open wedge from w–p to w–q
        return _BLOCKED if s_p > 0 and s_q < 0 else _FREE
    if _within(px, py, qx, qy, wx, wy):  # straight on: the half-plane left of p → q
        return _FREE if s_q >= 0 else _BLOCKED
    return _OPEN  # a spike: the ring turns back on itself


@numba.njit(cache=True, inline="always")
def _within(ax, ay, bx, by, cx, cy):
    """Whether c, collinear with a and b, lies on the closed segment a–b (along its longer axis,
    on which collinear points are ordered exactly)."""
    if abs(bx - ax) >= abs(by - ay):
        return min(ax, bx) <= cx <= max(ax, bx)
    return min(ay, by) <= cy <= max(ay, by)


def against_optimum(scenario: Scenario, points: np.ndarray, d_min: float, *, arrived: bool) -> dict:
    """How a navigated path's length compares with the optimum, like with like: at clearance 0,
    and at the path's own clearance c (its d_min, capped by its points' distance to the walls,
    which the paper model's d_min does not count; shrunk by INFLATION and by _MARGIN so the
    reference never keeps more than the path did). The navigator stops within Tol of the goal,
    and there the reference too has arrived: it waives the clearance within Tol of the goal
    (`shortest_path`'s `arrival`), so a goal that lies closer than c to an obstacle is compared
    at c rather than at the goal's own clearance. The path's length counts its remaining gap:
    the shortest path from its last point to the goal (`goal_gap`, `goal_gap_same_clearance`).
    The path and its gap lie in the reference's free region, so by the triangle inequality a
    ratio is never below 1.

    For a robot with a body (`robot_radius` R) every reference is the disc's (`_for_disc`) and
    c counts from the disc, as d_min does.

    The ratios are None unless the path `arrived` (reached the goal without a collision): a
    failed path is not "close to the optimum". Other entries are None where they do not apply:
    a colliding path has no own clearance, nor has a "path" that is its start alone (a planner
    that found none), and where no reference path exists (the goal is walled off, or the
    clearance closes every passage, or the start is the goal) there is nothing to compare with.
    The reference never fails a run."""
    points = np.asarray(points, dtype=float)
    length = float(np.hypot(*np.diff(points, axis=0).T).sum())
    out = dict.fromkeys(
        (
            "optimal_length",
            "length_ratio",
            "goal_gap",
            "optimal_path",
            "reference_clearance",
            "optimal_length_same_clearance",
            "length_ratio_same_clearance",
            "goal_gap_same_clearance",
            "optimal_path_same_clearance",
        )
    )
    base = _reference(scenario, 0.0)
    if base is None:
        return out
    out.update(optimal_length=base.length, optimal_path=base.points.tolist())
    last = tuple(points[-1])
    if arrived and (gap := _reference(scenario, 0.0, start=last)) is not None:
        out.update(goal_gap=gap.length, length_ratio=_ratio(length + gap.length, base.length))
    xmin, ymin, xmax, ymax = scenario.bounds
    walls = float(
        np.min([points[:, 0] - xmin, xmax - points[:, 0], points[:, 1] - ymin, ymax - points[:, 1]])
    )
    c = min(d_min, walls - scenario.robot_radius) / INFLATION * (1 - _MARGIN)
    arrival = scenario.tolerance
    # A planner that found nothing returns its start alone: a point keeps no clearance of its
    # own, and on a large map that reference is the most expensive search of all.
    has_path = arrived or len(points) > 1
    same = _reference(scenario, c, arrival=arrival) if c > 0 and has_path else None
    if same is not None:
        out.update(
            reference_clearance=c,
            optimal_length_same_clearance=same.length,
            optimal_path_same_clearance=same.points.tolist(),
        )
        if arrived and (gap := _reference(scenario, c, start=last, arrival=arrival)) is not None:
            out.update(
                goal_gap_same_clearance=gap.length,
                length_ratio_same_clearance=_ratio(length + gap.length, same.length),
            )
    return out


def _ratio(length: float, optimum: float) -> float | None:
    return length / optimum if optimum > 0 else None  # start on the goal: nothing to compare


def _reference(
    scenario: Scenario, clearance: float, start=None, arrival: float = 0.0
) -> OptimalPath | None:
    try:
        return shortest_path(scenario, clearance, start, arrival=arrival)
    except ValueError:  # NoPathError, or start or goal nearer than `clearance` to a wall
        return None
