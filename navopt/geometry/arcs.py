"""The shortest path in a buffered region, searched on a coarser outline first.

GEOS's buffer rounds every convex corner with QUAD_SEGS chords a quarter turn: at clearance c > 0
those arcs are most of the region's vertices (54,000 of Paris_1_256's, against 5,900 unbuffered)
and cost the mesh search twenty times the nodes (337,000 against 17,000, counted ad hoc in a copy
of the search), while a shortest path wraps only a few of them.
So the search runs first on the region with most of each arc's vertices left out, and puts an
arc's vertices back only where the path needs them.

Leaving out vertices where the outline turns away from the free side (a convex corner of what is
blocked) cuts the chord across that corner: the coarse region holds the true one, as long as it
is still a valid polygon, so its shortest path is never longer. If that path also lies in the true
region, it is the true region's shortest path. If it crosses the part a chord added (a left-out
corner), the arcs near the path get their vertices back and the search runs once more, then on
the full outline. The optimum at clearance 0, which the path follows closely, says where to put
arcs back before the first search. The result is the optimum of the full outline, the same
length as a search on it; only the work differs.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from navopt.geometry import mesh_search

# Of each arc's vertices one in _KEEP_EVERY stays in the coarse outline.
_KEEP_EVERY = 8
# Rounds of putting vertices back before the search falls back to the full outline: later
# rounds cost more than the full outline where a path winds through narrow aisles.
_ROUNDS = 2
# How much farther from the path each round puts vertices back.
_WIDEN = 4
# How far from the guide the arcs come back before the first round: this many times the first
# round's reach, or this share of the map's extent if more (on a grid of shelves, paths through
# rows of corners nearly tie, and which row wins turns on the arcs of all of them).
_GUIDE_REACH = 4
_GUIDE_SHARE = 0.01
# Meshes of the coarse outline kept per region (each query starts from the coarsest).
_MESHES = 8


class CoarseArcs:
    """Shortest paths in `free`, the free region of a buffer whose arcs have radius `radius`
    and chords of at most `chord`."""

    def __init__(self, free: BaseGeometry, radius: float, chord: float):
        self.free = free
        self.reach = 4 * radius  # how near the path an arc first gets its vertices back
        x0, y0, x1, y1 = free.bounds if not free.is_empty else (0.0,) * 4
        self.guide_reach = max(_GUIDE_REACH * self.reach, _GUIDE_SHARE * max(x1 - x0, y1 - y0))
        self._meshes: dict[bytes, mesh_search.Mesh] = {}
        self._full: mesh_search.Mesh | None = None
        xy, ring, self._part_of_ring = _rings(free)
        kept, chunk = _coarse(xy, ring, chord)
        self._xy, self._ring, self._kept, self._chunk = xy, ring, kept, chunk
        self._corner, self._corner_begin = _corners(xy, ring, chunk)
        self._chunks = len(self._corner_begin) - 1
        # The corners' boxes (their polygons are built only for the few near a path).
        corners = xy[self._corner]
        begins = self._corner_begin[:-1]
        low, high = (
            (np.minimum.reduceat(corners, begins), np.maximum.reduceat(corners, begins))
            if self._chunks
            else (np.empty((0, 2)),) * 2
        )
        self._tree = shapely.STRtree(shapely.box(low[:, 0], low[:, 1], high[:, 0], high[:, 1]))
        self._coarse_valid: bool | None = None

    def shortest_path(self, start, goal, guide: np.ndarray | None = None) -> np.ndarray | None:
        """As mesh_search.shortest_path on the full outline. The arcs within guide_reach of
        `guide` (a polyline: the optimum without clearance, which the path follows closely) get
        their vertices back first. Each query starts from the coarse outline, so its result
        does not depend on what was asked before."""
        straight = np.array([start, goal], dtype=float)
        if shapely.covers(self.free, shapely.linestrings(straight)):
            return straight  # in sight (a path's last point near the goal): no mesh needed
        if not self._chunks or not self._valid():
            return mesh_search.shortest_path(self._full_mesh(), start, goal)
        back = np.zeros(self._chunks, dtype=bool)
        if guide is not None and len(guide) > 1:
            back[self._near(guide, self.guide_reach)] = True
        for round_ in range(_ROUNDS):
            path = mesh_search.shortest_path(self._mesh(back), start, goal)
            if path is None:
                return None  # no path in the coarse region, which holds the true one: none there
            near = self._near(path, self.reach * _WIDEN**round_)
            near = near[~back[near]]
            if not self._crosses(path, near):
                return path
            back[near] = True
        return mesh_search.shortest_path(self._full_mesh(), start, goal)

    def _near(self, polyline: np.ndarray, distance: float) -> np.ndarray:
        """The arcs (their chunks) within `distance` of a polyline, leg by leg (a whole path's
        box would hold most of the map)."""
        legs = shapely.linestrings(np.stack([polyline[:-1], polyline[1:]], axis=1))
        return np.unique(self._tree.query(legs, predicate="dwithin", distance=distance)[1])

    def _crosses(self, path: np.ndarray, chunks: np.ndarray) -> bool:
        """Whether the path goes through one of these chunks' corners or along its chord: then
        it leaves the true region."""
        if not len(chunks):
            return False
        line, corners = shapely.linestrings(path), self._corner_polygons(chunks)
        inside = shapely.relate_pattern(corners, line, "T********")
        along = shapely.relate_pattern(corners, line, "***1*****")
        return bool((inside | along).any())

    def _corner_polygons(self, chunks: np.ndarray) -> np.ndarray:
        begin, end = self._corner_begin[chunks], self._corner_begin[chunks + 1]
        size = end - begin
        at = np.repeat(begin - np.cumsum(size) + size, size) + np.arange(size.sum())
        rings = shapely.linearrings(
            self._xy[self._corner[at]], indices=np.repeat(np.arange(len(chunks)), size)
        )
        return shapely.polygons(rings)

    def _valid(self) -> bool:
        """Whether the coarse outline is a valid polygon: then it holds the true region."""
        if self._coarse_valid is None:
            nothing_back = np.zeros(self._chunks, dtype=bool)
            self._coarse_valid = bool(shapely.is_valid(self._outline(nothing_back)))
        return self._coarse_valid

    def _mesh(self, back: np.ndarray) -> mesh_search.Mesh:
        key = np.packbits(back).tobytes()
        if key not in self._meshes:
            if len(self._meshes) >= _MESHES:
                self._meshes.pop(next(iter(self._meshes)))
            self._meshes[key] = mesh_search.triangulate(self._outline(back))
        return self._meshes[key]

    def _outline(self, back: np.ndarray) -> BaseGeometry:
        """The region with the left-out vertices of the arcs not in `back` left out."""
        kept = self._kept.copy()
        kept[~kept] = back[self._chunk[~kept]]
        rings = shapely.linearrings(self._xy[kept], indices=self._ring[kept])
        polygons = shapely.polygons(rings, indices=self._part_of_ring)
        return polygons[0] if len(polygons) == 1 else shapely.multipolygons(polygons)

    def _full_mesh(self) -> mesh_search.Mesh:
        if self._full is None:
            self._full = mesh_search.triangulate(self.free)
        return self._full


def _rings(free: BaseGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The vertices of every ring (the closing one dropped) with the free side on their left, each
    one's ring, and each ring's polygon."""
    parts = shapely.get_parts(shapely.orient_polygons(free))
    parts = parts[~shapely.is_empty(parts)]
    part_of_ring = np.repeat(np.arange(len(parts)), shapely.get_num_interior_rings(parts) + 1)
    xy, ring = shapely.get_coordinates(shapely.get_rings(parts), return_index=True)
    closing = np.r_[ring[1:] != ring[:-1], True][: len(ring)]  # none for an empty region
    return xy[~closing], ring[~closing], part_of_ring


def _ring_walk(ring: np.ndarray) -> tuple[np.ndarray, ...]:
    """For vertices listed ring by ring (`ring` each one's ring): each ring's first vertex and
    size, and each vertex's ring's first vertex and size, its place in its ring, and the
    vertices before and after it round the ring."""
    first = np.flatnonzero(np.r_[True, ring[1:] != ring[:-1]])
    size = np.diff(np.r_[first, len(ring)])
    begin, count = np.repeat(first, size), np.repeat(size, size)
    local = np.arange(len(ring)) - begin
    before, after = begin + (local - 1) % count, begin + (local + 1) % count
    return first, size, begin, count, local, before, after


def _coarse(xy: np.ndarray, ring: np.ndarray, chord: float) -> tuple[np.ndarray, np.ndarray]:
    """Which vertices the coarse outline keeps, and the arc piece (chunk) each left-out one is
    in (−1 if kept). A vertex may be left out where the outline turns a little away from the free
    side between two chords of an arc; of each run of such vertices one in _KEEP_EVERY stays. A
    chunk is a run of left-out vertices between two kept ones."""
    n = len(xy)
    if not n:  # a clearance that closes every passage leaves no region
        return np.zeros(0, dtype=bool), np.zeros(0, dtype=np.int64)
    first, size, begin, count, local, before, after = _ring_walk(ring)
    u, w = xy - xy[before], xy[after] - xy
    turn = np.arctan2(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0], (u * w).sum(axis=1))
    # At most π/16 a vertex: a chunk of _KEEP_EVERY − 1 then turns less than a half-turn, so its
    # corner is a convex polygon.
    leavable = (
        (turn < 0) & (turn > -math.pi / 16) & (np.hypot(*u.T) <= chord) & (np.hypot(*w.T) <= chord)
    )
    # Walk each ring from a vertex that stays (its first that cannot be left out, else its first).
    stays = np.where(leavable, n, local)
    offset = np.minimum.reduceat(stays, first)
    offset[offset == n] = 0
    order = begin + (local + np.repeat(offset, size)) % count
    walked = leavable[order]
    reset = ~walked | (local == 0)
    position = np.arange(n) - np.maximum.accumulate(np.where(reset, np.arange(n), 0))
    kept_walked = ~walked | (position % _KEEP_EVERY == 0)
    chunk_walked = np.where(kept_walked, -1, np.cumsum(kept_walked) - 1)
    kept, chunk = np.empty(n, dtype=bool), np.empty(n, dtype=np.int64)
    kept[order], chunk[order] = kept_walked, chunk_walked
    # Number the chunks 0, 1, ... (a kept vertex followed by another starts none).
    _, chunk[~kept] = np.unique(chunk[~kept], return_inverse=True)
    return kept, chunk


def _corners(xy: np.ndarray, ring: np.ndarray, chunk: np.ndarray) -> tuple[np.ndarray, ...]:
    """Each chunk's corner, the polygon of its left-out vertices and the kept ones either side,
    as the vertices of all corners one after the other and where each one's begin (one more,
    the end of the last)."""
    n = len(xy)
    _, _, _, count, local, before, after = _ring_walk(ring)
    inside = np.flatnonzero(chunk >= 0)
    # A chunk's ends: the kept vertex before its first member and the one after its last.
    starts = inside[chunk[before[inside]] != chunk[inside]]
    stops = inside[chunk[after[inside]] != chunk[inside]]
    ids = np.concatenate([chunk[starts], chunk[inside], chunk[stops]])
    # Order within a chunk by the walk from its first member (which may wrap round the ring).
    start_of = np.zeros(chunk.max(initial=-1) + 1, dtype=np.int64)
    start_of[chunk[starts]] = local[starts]
    step = (local[inside] - start_of[chunk[inside]]) % count[inside]
    rank = np.concatenate([np.full(len(starts), -1), step, np.full(len(stops), n)])
    vertex = np.concatenate([before[starts], inside, after[stops]])
    order = np.lexsort((rank, ids))
    return vertex[order], np.searchsorted(ids[order], np.arange(len(start_of) + 1))
