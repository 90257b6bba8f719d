"""The reference optimum a navigated path is compared against: the shortest collision-free path from
start to goal, optionally keeping a clearance c from every obstacle and from the bounds walls.

The free region is triangulated and searched by navopt.geometry.mesh_search: an interval search
on the triangles (Polyanya) that gives the exact shortest path of the polygonal region, the same
as Dijkstra on its whole visibility graph, with work that stays near the path rather than growing
with every corner of the map. The closure of the region counts: a path may touch the outline,
and pass where two obstacles touch at a point.

With c > 0 the obstacles are buffered with QUAD_SEGS segments per quarter circle, the walls move in
by c, and the buffer distance is c·INFLATION rather than c so that every chord of the buffered
outline, not just its vertices, keeps at least c from the obstacle. GEOS splits a corner's arc into
round(angle / quantum) equal chords (quantum = π / (2·QUAD_SEGS)), so one chord can span up to 1.5
quanta, not 1; a chord spanning φ dips to r·cos(φ / 2), hence
INFLATION = 1 / cos(3π / (8·QUAD_SEGS)). The optimum then exceeds the true one, which follows
circular arcs, by at most what the 0.27 % larger radius adds. Those arcs are most of the buffered
region's vertices; navopt.geometry.arcs searches it with most of them left out first, guided by
the optimum at clearance 0, and gives the same optimum. A judged path's own length bounds the
optimum at its clearance, and the obstacles that no path so short comes near (outside the ellipse
with start and goal as foci, as informed RRT* samples: Gammell, Srinivasa and Barfoot, IROS 2014)
are left out of that region; the optimum found is checked to lie inside, where the region is the
same. A smaller ellipse is tried first, of the length the optimum at clearance 0 grows to when
kept c from the corners it turns round.

Start and goal must lie in that free region: one closer than c to an obstacle (or within the
buffer's 0.27 % overshoot) or to a wall raises `ValueError` rather than silently leaving the start
region through the margin, because such a reference would not honour the clearance it claims.
With an `arrival` radius the clearance is waived within that distance of the goal (a navigated
path stops within Tol of it), so there the goal needs only to be outside the obstacles.
"""

from __future__ import annotations

import gc
import math
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from shapely.geometry.base import BaseGeometry

from navopt import limits
from navopt.geometry import arcs, mesh_search

if TYPE_CHECKING:  # the scenario is built above the geometry; only its type is named here
    from navopt.scenario import Scenario

QUAD_SEGS = 16
# Buffer distance per unit of clearance: the outline then circumscribes the true offset curve.
INFLATION = 1.0 / math.cos(3 * math.pi / (8 * QUAD_SEGS))
# Relative shrink of the clearance a path is compared at, so that rounding never puts the path's
# own nearest point inside the buffered outline (against_optimum).
_MARGIN = 1e-9
# Vertices of a large part: `_near` queries with it rather than puts it in the tree, and
# `_Ellipse.kept` cuts it to the ellipse rather than keeping it whole.
_LARGE_PART = 256


class NoPathError(ValueError):
    """Start and goal lie in different components of the free region."""


class TooCostly(ValueError):
    """The buffer a reference needs is over navopt.limits.BUFFER_PAIRS: not tried (`affordable`)."""


@dataclass(frozen=True)
class OptimalPath:
    """The optimum as a polyline from start to goal; `clearance` is measured on `points`, the least
    distance to any obstacle (inf without obstacles), not the clearance that was asked for."""

    points: np.ndarray
    length: float
    clearance: float


def shortest_path(
    scenario: Scenario,
    clearance: float = 0.0,
    start=None,
    *,
    arrival: float = 0.0,
    within: float = math.inf,
    likely: float = math.inf,
) -> OptimalPath:
    """The shortest path inside the bounds that keeps at least `clearance` from obstacles and walls
    (touching them when `clearance` is 0), from `start` (default: the scenario's) to the goal.
    Within `arrival` of the goal the clearance is waived (only the obstacles themselves block):
    a robot that comes that close has arrived, and a goal nearer than `clearance` to an obstacle
    is still reachable. Results are cached per scenario data, start, clearance, arrival and
    (above clearance 0) `within` and `likely`.

    `within` is the length of a path the caller knows, from the scenario's start through `start`
    to the goal: above clearance 0, where a query's region is its own anyway, the obstacles that
    no path so short can come near are left out of it (`_Ellipse`). The result is the same, as
    the optimum found is checked to lie in that ellipse; if it does not (a `within` that was
    wrong), the whole region is searched. `likely` is a shorter length the optimum likely keeps
    under (judging's `_likely_length`): its smaller ellipse is tried first, then `within`'s."""
    for name, value in (("clearance", clearance), ("arrival", arrival)):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {value}")
    for name, value in (("within", within), ("likely", likely)):
        if not value >= 0:  # NaN too; inf: no length known
            raise ValueError(f"{name} must be >= 0 (inf if unknown), got {value}")
    bounds, obstacles_wkb = _for_disc(scenario)
    key = (
        bounds,
        tuple(map(float, scenario.start if start is None else start)),
        tuple(map(float, scenario.goal)),
        obstacles_wkb,
    )
    lengths = sorted({float(within), min(float(likely), float(within))} - {math.inf})
    origin = tuple(map(float, scenario.start))
    ellipses = tuple(_Ellipse(origin, key[2], n) for n in lengths) if clearance > 0 else ()
    with _cycles_uncollected():
        return _solve(*key, float(clearance), float(arrival) if clearance > 0 else 0.0, ellipses)


@contextmanager
def _cycles_uncollected():
    """Python's cycle collector paused: a reference builds thousands of GEOS geometries, each
    allocation counts towards a full collection, and in a process that holds OMPL's and numba's
    155,000 objects each one costs 20-30 ms (60 of the 370 ms of judging the warehouse's
    RRT-Connect path in a new process, measured ad hoc by wrapping against_optimum). Nothing here
    makes cycles; the collector resumes after."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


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
    obstacles = shapely.from_wkb(list(obstacles_wkb))
    affordable(obstacles, r, f"the disc's reference (robot_radius {r / (1 - _MARGIN):g})")
    grown = shapely.buffer(obstacles, r, quad_segs=QUAD_SEGS)
    return (xmin + r, ymin + r, xmax - r, ymax - r), tuple(shapely.to_wkb(grown))


def free_part(bounds, blocked: BaseGeometry, start, goal) -> BaseGeometry | None:
    """The part of the free region (the bounds minus `blocked`) that holds `start`, or None if
    `goal` lies in another part: whether the goal can be reached at all, decided exactly."""
    a, b = shapely.points([start, goal])
    for part in shapely.get_parts(free_region(shapely.box(*bounds), blocked)):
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
    ellipses: tuple[_Ellipse, ...],
) -> OptimalPath:
    """The optimum (shortest_path's), searched in the region pruned to the first of `ellipses`,
    else to the next where its optimum does not lie inside, last in the whole region. Every
    call passes all arguments in place, as lru_cache keys a call by how they are passed."""
    ellipse = ellipses[0] if ellipses else None
    # Only the arrival disc is the goal's: without it, every query on the map shares a region.
    region = _region(
        bounds, goal if arrival > 0 else None, obstacles_wkb, clearance, arrival, ellipse
    )
    for name, xy in (("start", start), ("goal", goal)):
        _check_free(name, xy, region, clearance)
    path = region.shortest_path(start, goal, _guide(bounds, start, goal, obstacles_wkb, clearance))
    if path is None:
        raise NoPathError(
            f"no path from start {start} to goal {goal} keeps clearance {clearance} "
            "from the obstacles and walls"
        )
    length = _polyline_length(path)
    if ellipse is not None and not ellipse.holds(start, length):
        return _solve(bounds, start, goal, obstacles_wkb, clearance, arrival, ellipses[1:])
    path.setflags(write=False)  # the cached result is shared between callers
    return OptimalPath(
        points=path,
        length=length,
        clearance=float(shapely.distance(shapely.linestrings(path), region.obstacles))
        if not region.obstacles.is_empty
        else math.inf,
    )


def _guide(bounds, start, goal, obstacles_wkb, clearance) -> np.ndarray | None:
    """Above clearance 0, the optimum without it: the search at c follows it closely
    (navopt.geometry.arcs). None at clearance 0, or where there is none."""
    if clearance == 0:
        return None
    try:
        return _solve(bounds, start, goal, obstacles_wkb, 0.0, 0.0, ()).points
    except NoPathError:
        return None  # then there is none with clearance either, as the search finds at once


@dataclass(frozen=True)
class _Ellipse:
    """The points whose distances to `origin` and `goal` sum to at most `length`: every path from
    the one to the other no longer than that lies inside (informed sampling's ellipse, here
    for a search). A region less the obstacles that keep out of it is larger, so its optimum is
    never longer; if that optimum lies inside, where the two regions are the same, it is the
    region's own."""

    origin: tuple[float, float]
    goal: tuple[float, float]
    length: float

    def holds(self, start: tuple[float, float], length: float) -> bool:
        """Whether a path of `length` from `start` to the goal lies inside: its points are no
        farther from `origin` than `start` is, plus the way along it, and no farther from the
        goal than the rest of the way."""
        return math.dist(self.origin, start) + length <= self.length

    def kept(self, obstacles: BaseGeometry, reach: float) -> BaseGeometry:
        """What of `obstacles` comes within `reach` of the ellipse (the rest's buffer by `reach`
        keeps out of it): the parts that do, the large ones (a map's outer wall) cut to where
        they do; `obstacles` itself if that is all of it."""
        parts = shapely.get_parts(obstacles)
        polygon = self._polygon(reach)
        shapely.prepare(polygon)
        near = shapely.intersects(polygon, parts)
        cut = near & (shapely.get_num_coordinates(parts) > _LARGE_PART)
        cut[cut] = ~shapely.contains_properly(polygon, parts[cut])
        if near.all() and not cut.any():
            return obstacles
        pieces = shapely.get_parts(shapely.intersection(parts[cut], polygon))
        pieces = pieces[shapely.get_type_id(pieces) == 3]  # where a wall only touches: no area
        return shapely.multipolygons(np.concatenate([parts[near & ~cut], pieces]))

    def _polygon(self, reach: float) -> BaseGeometry:
        """A polygon holding every point within `reach` of the ellipse: that of length + 2·reach
        (a point moved by `reach` is at most that much farther from each focus), circumscribed
        (64 vertices on a 1 / cos(π / 64) larger ellipse: the affine image of a circle's
        circumscribed polygon) and a little larger still, against rounding."""
        (ax, ay), (bx, by) = self.origin, self.goal
        major = (self.length + 2 * reach) / 2 * (1 + 1e-9)
        focal = math.dist(self.origin, self.goal) / 2
        minor = math.sqrt(max(major * major - focal * focal, 0.0)) + 1e-9 * major
        turn = np.linspace(0, 2 * math.pi, 64, endpoint=False)
        u, v = major * np.cos(turn), minor * np.sin(turn)
        axis = math.atan2(by - ay, bx - ax)
        scale = 1 / math.cos(math.pi / 64)
        x = (ax + bx) / 2 + scale * (u * math.cos(axis) - v * math.sin(axis))
        y = (ay + by) / 2 + scale * (u * math.sin(axis) + v * math.cos(axis))
        return shapely.Polygon(np.column_stack([x, y]))


@dataclass(frozen=True)
class _Region:
    """The free region of one clearance and what searches it: what every start shares
    (against_optimum asks from the scenario's start and from a path's last point), and without
    an arrival disc every goal too (a tuning's training queries on one map). At clearance
    0 that is its triangulation; above, the coarse outline of navopt.geometry.arcs, as the
    buffer's arcs would multiply the mesh's vertices by nine and the search's nodes by twenty."""

    obstacles: BaseGeometry
    room: BaseGeometry
    blocked: BaseGeometry
    free: BaseGeometry
    searched: mesh_search.Mesh | arcs.CoarseArcs

    def shortest_path(self, start, goal, guide: np.ndarray | None) -> np.ndarray | None:
        if isinstance(self.searched, arcs.CoarseArcs):
            return self.searched.shortest_path(start, goal, guide)
        return mesh_search.shortest_path(self.searched, start, goal)


@lru_cache(maxsize=16)
def _region(
    bounds: tuple[float, ...],
    goal: tuple[float, float] | None,
    obstacles_wkb: tuple[bytes, ...],
    clearance: float,
    arrival: float,
    ellipse: _Ellipse | None,
) -> _Region:
    """The free region; with an `ellipse`, less the obstacles whose buffer keeps out of it."""
    obstacles = _union(obstacles_wkb)
    room = _shrunk_box(bounds, clearance)
    kept = obstacles if ellipse is None else ellipse.kept(obstacles, clearance * INFLATION)
    blocked = grown(kept, clearance * INFLATION) if clearance > 0 else kept
    if clearance > 0 and arrival > 0:
        # The arrival disc, circumscribed like the buffer (INFLATION), so that it holds the
        # true disc and a path that arrives within `arrival` lies in the free region.
        disc = shapely.buffer(shapely.Point(goal), arrival * INFLATION, quad_segs=QUAD_SEGS)
        blocked = _opened(blocked, kept, disc)
        room = shapely.union(room, shapely.intersection(disc, shapely.box(*bounds)))
    free = free_region(room, blocked)
    if clearance == 0:
        return _Region(obstacles, room, blocked, free, mesh_search.triangulate(free))
    radius = clearance * INFLATION
    chord = 2 * radius * math.sin(3 * math.pi / (8 * QUAD_SEGS)) * (1 + 1e-6)
    return _Region(obstacles, room, blocked, free, arcs.CoarseArcs(free, radius, chord))


@lru_cache(maxsize=4)
def _union(obstacles_wkb: tuple[bytes, ...]) -> BaseGeometry:
    """The obstacles as one geometry: the same for every clearance asked of a map. Valid
    obstacles that form a valid multipolygon (they meet at most at points) are their own union,
    as a map's importer leaves them: GEOS takes 8 s to unite one spiky polygon of 99,000
    vertices and 0.13 s for Willow Garage's 371 separate walls, whose validity as one
    multipolygon takes 0.02 s (pairwise intersection tests of their boxes' overlaps, 0.08 s)."""
    obstacles = shapely.from_wkb(list(obstacles_wkb))
    obstacles = obstacles[~shapely.is_empty(obstacles)]
    polygons = (shapely.get_type_id(obstacles) == 3).all() and shapely.is_valid(obstacles).all()
    if len(obstacles) == 1 and polygons:
        return obstacles[0]
    if len(obstacles) and polygons:
        joined = shapely.multipolygons(obstacles)
        if shapely.is_valid(joined):
            return joined
    return shapely.union_all(obstacles)


def affordable(obstacles, distance: float, what: str) -> None:
    """Raise TooCostly naming `what` if GEOS's buffer of `obstacles` by `distance` would cost
    more than navopt.limits.BUFFER_PAIRS allows (`buffer_pairs`)."""
    pairs = buffer_pairs(obstacles, distance)
    limits.BUFFER_PAIRS.check(pairs, what, "the obstacles' buffer", TooCostly)


def buffer_pairs(obstacles, distance: float) -> int:
    """What GEOS's buffer of `obstacles` by `distance` grows with: the outline's pieces within
    2·distance of each other, whose offsets cross. Counted as the outline's points 2·distance
    apart that lie within 2·distance of each other, estimated as vertex pairs (a k-d tree's
    count, 0.1 s for 99,000 vertices) times the vertices' mean spacing over 2·distance.
    Measured (benchmarks/reference_geometry.py, CPU s; peak memory ad hoc): the real maps of
    docs/import.md count at most 1.3 M (Willow Garage at 1 m: 5 s, the 512² tiling at 1: 4 s);
    a star of 12,000 spikes 9.6 M (5 s, 0.6 GB), of 24,000 41 M (19 s, 2 GB), of 49,500 173 M
    (past 5 GB, then out of memory)."""
    xy = shapely.get_coordinates(obstacles)
    if len(xy) < 2 or distance <= 0:
        return 0
    tree = cKDTree(xy)
    pairs = (int(tree.count_neighbors(tree, 2 * distance)) - len(xy)) // 2
    return int(pairs * max(1.0, _spacing(obstacles) / (2 * distance)))


def _spacing(obstacles) -> float:
    """The mean distance between the outline's consecutive vertices."""
    count = int(np.sum(shapely.get_num_coordinates(obstacles)))
    return float(np.sum(shapely.length(obstacles))) / max(count, 1)


def grown(obstacles: BaseGeometry, distance: float, what: str | None = None) -> BaseGeometry:
    """The obstacles buffered by `distance`, each group of parts that lie within 2·distance of
    each other on its own: GEOS buffers a multipolygon as one, 0.33 s against 0.24 s for Willow
    Garage's walls at 0.05 m, 23 s against 0.6 s for the 512² tiling's 18,672 obstacles
    (benchmarks/reference_geometry.py). Beyond the outline's mean vertex spacing a group's
    parts are buffered one by one and united, the same region: GEOS's buffer of them as one then
    nodes every offset curve that crosses another, navigation2's depot at 0.41 m 0.51 against
    0.23 s (benchmarks/reference_geometry.py); below it, uniting costs more (Willow at 0.05 m,
    0.26 against 0.38 s, measured ad hoc). TooCostly
    where `affordable` says so, naming `what` (by default the reference at the clearance
    `distance` circumscribes)."""
    affordable(obstacles, distance, what or f"the reference at clearance {distance / INFLATION:g}")
    parts = shapely.get_parts(obstacles)
    first, second = _near(parts, 2 * distance)
    meets = coo_matrix((np.ones(len(first)), (first, second)), shape=(len(parts),) * 2)
    groups = connected_components(meets, directed=False)[1]
    alone = np.bincount(groups)[groups] == 1
    one_by_one = distance > _spacing(parts)
    single = alone | one_by_one
    holed = single & (shapely.get_num_interior_rings(parts) > 0)
    each = np.empty(len(parts), dtype=object)
    each[single & ~holed] = shapely.buffer(parts[single & ~holed], distance, quad_segs=QUAD_SEGS)
    each[holed] = [_dilated(p, distance) for p in parts[holed]]
    labels = groups[~alone]
    order = np.argsort(labels, kind="stable")
    members = np.split(np.flatnonzero(~alone)[order], np.flatnonzero(np.diff(labels[order])) + 1)
    grown = [each[alone]] + [
        [shapely.union_all(each[m])]
        if one_by_one
        else [shapely.buffer(shapely.multipolygons(parts[m]), distance, quad_segs=QUAD_SEGS)]
        for m in members
        if len(m)
    ]
    grown = shapely.get_parts(np.concatenate([np.asarray(g, dtype=object) for g in grown]))
    return grown[0] if len(grown) == 1 else shapely.multipolygons(grown)


def _near(parts: np.ndarray, distance: float) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of parts within `distance` of each other, in both orders. STRtree's query
    prepares the geometries it is given, not the tree's, so the large parts are queried against
    all and the rest among themselves: Willow Garage's outer wall, most of its 17,000 vertices,
    takes 0.10 s as a tree geometry against its 370 other walls and 0.016 s as a query."""
    large = shapely.get_num_coordinates(parts) > _LARGE_PART
    big, small = np.flatnonzero(large), np.flatnonzero(~large)
    a, b = shapely.STRtree(parts).query(parts[big], predicate="dwithin", distance=distance)
    c, d = shapely.STRtree(parts[small]).query(parts[small], predicate="dwithin", distance=distance)
    return np.concatenate([big[a], b, small[c]]), np.concatenate([b, big[a], small[d]])


def _dilated(polygon: BaseGeometry, distance: float) -> BaseGeometry:
    """A polygon with holes buffered by `distance`: its shell grown, its holes shrunk as much. The
    points of a hole within `distance` of the polygon are those within it of the hole's own
    outline, so that is GEOS's buffer, which is slow for a polygon with holes below half a pixel:
    Willow Garage's walls at 0.0144 m take 1.0 s, 0.1 s this way
    (benchmarks/reference_geometry.py)."""
    shell = shapely.buffer(shapely.polygons(polygon.exterior), distance, quad_segs=QUAD_SEGS)
    holes = shapely.polygons(list(polygon.interiors))
    holes = shapely.buffer(holes, -distance, quad_segs=QUAD_SEGS)
    holes = shapely.get_parts(holes[~shapely.is_empty(holes)])
    return shapely.polygons(
        shell.exterior, holes=[*shell.interiors, *shapely.get_exterior_ring(holes)] or None
    )


def _opened(blocked: BaseGeometry, obstacles: BaseGeometry, disc: BaseGeometry) -> BaseGeometry:
    """What blocks a path that may waive its clearance inside `disc`: `blocked` less the disc,
    but the obstacles there. Only the parts that meet the disc are cut (the obstacles lie
    inside them): GEOS's overlay on every part costs 30 ms on Paris_1_256 and 2 s on the 512²
    tiling (benchmarks/reference_geometry.py)."""
    parts = shapely.get_parts(blocked)
    meets = shapely.intersects(parts, disc)
    if not meets.any():
        return blocked
    inside = shapely.intersection(obstacles, disc)
    cut = shapely.union(shapely.difference(shapely.union_all(parts[meets]), disc), inside)
    kept = np.concatenate([parts[~meets], shapely.get_parts(cut)])
    kept = kept[~shapely.is_empty(kept)]
    return kept[0] if len(kept) == 1 else shapely.multipolygons(kept)


def free_region(room: BaseGeometry, blocked: BaseGeometry) -> BaseGeometry:
    """The room less what blocks it. Where every blocked part lies inside the room, none with a
    hole, that is the room with their outlines as its holes, if that is a valid polygon: GEOS's
    overlay takes 10 s on one spiky polygon of 99,000 vertices to find the same."""
    parts = shapely.get_parts(blocked)
    parts = parts[~shapely.is_empty(parts)]
    shapely.prepare(room)
    if (
        shapely.get_num_interior_rings(parts).any()
        or not shapely.contains_properly(room, parts).all()
    ):
        return room.difference(blocked)
    free = shapely.polygons(shapely.get_exterior_ring(room), holes=shapely.get_exterior_ring(parts))
    # Parts that touch twice enclose a pocket, a part of its own: then the overlay splits it.
    # One validity check finds that faster than testing the parts pairwise where their boxes
    # overlap (Willow Garage's buffered walls, apart: 0.005 s against 0.13 s, ad hoc).
    return free if shapely.is_valid(free) else room.difference(blocked)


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


# What against_optimum gives, the entries of every result: navopt solve's, plan's, go's.
REFERENCE_KEYS = (
    "optimal_length",
    "length_ratio",
    "goal_gap",
    "optimal_path",
    "reference_clearance",
    "optimal_length_same_clearance",
    "length_ratio_same_clearance",
    "goal_gap_same_clearance",
    "optimal_path_same_clearance",
    "reference_skipped",
)


def not_compared(why: str) -> dict:
    """against_optimum's entries where the reference was not computed: None, and why."""
    return {**dict.fromkeys(REFERENCE_KEYS), "reference_skipped": why}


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
    The reference never fails a run. One whose buffer is over navopt.limits.BUFFER_PAIRS is
    not tried: `reference_skipped` then says which and why, and what it would give is None."""
    points = np.asarray(points, dtype=float)
    out = dict.fromkeys(REFERENCE_KEYS)
    try:
        _compare(out, scenario, points, d_min, arrived)
    except TooCostly as exc:
        out["reference_skipped"] = str(exc)
    return out


def _compare(out: dict, scenario: Scenario, points: np.ndarray, d_min: float, arrived: bool):
    """Fill `out` (against_optimum's entries) as far as the references go."""
    length = _polyline_length(points)
    base = _reference(scenario, 0.0)
    if base is None:
        return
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
    # The path and the straight way from its end (if free) are a path of that length at c.
    within = length + math.dist(last, scenario.goal) if arrived else math.inf
    likely = _likely_length(base, c)
    same = _reference(scenario, c, None, arrival, within, likely) if c > 0 and has_path else None
    if same is not None:
        out.update(
            reference_clearance=c,
            optimal_length_same_clearance=same.length,
            optimal_path_same_clearance=same.points.tolist(),
        )
        gap = _reference(scenario, c, last, arrival, within, likely) if arrived else None
        if gap is not None:
            out.update(
                goal_gap_same_clearance=gap.length,
                length_ratio_same_clearance=_ratio(length + gap.length, same.length),
            )


def _likely_length(base: OptimalPath, clearance: float) -> float:
    """A length the optimum at `clearance` likely keeps under: the optimum without clearance
    plus 1.5·r per radian it turns, plus 2·r (r = clearance·INFLATION). Kept from a corner by r,
    a path that turns there by θ grows by about r·θ: of 40 planner paths on 5 maps (the
    warehouse, Willow Garage, the depot, AWS's small warehouse 002 and 005: 4 drawn queries
    each, both planners), the optimum at the path's clearance exceeded the one without by 1.00
    to 1.24 times r·Σθ where it kept to the same way round the obstacles. Two took another way
    (6.4 and 7.5 times), which the check of the ellipse finds (`_solve`)."""
    legs = np.diff(base.points, axis=0)
    heading = np.arctan2(legs[:, 1], legs[:, 0])
    turns = np.abs((np.diff(heading) + math.pi) % (2 * math.pi) - math.pi)
    radius = clearance * INFLATION
    return base.length + radius * (1.5 * float(turns.sum()) + 2)


def _polyline_length(points: np.ndarray) -> float:
    return float(np.hypot(*np.diff(points, axis=0).T).sum())


def _ratio(length: float, optimum: float) -> float | None:
    return length / optimum if optimum > 0 else None  # start on the goal: nothing to compare


def _reference(
    scenario: Scenario,
    clearance: float,
    start=None,
    arrival: float = 0.0,
    within: float = math.inf,
    likely: float = math.inf,
) -> OptimalPath | None:
    try:
        return shortest_path(
            scenario, clearance, start, arrival=arrival, within=within, likely=likely
        )
    except TooCostly:
        raise
    except ValueError:  # NoPathError, or start or goal nearer than `clearance` to a wall
        return None
