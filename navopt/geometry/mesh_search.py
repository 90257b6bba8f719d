"""Shortest paths in a polygonal region as an interval search on a triangulation of it (Polyanya:
Cui, Harabor and Grastien, "Compromise-free pathfinding on a navigation mesh", IJCAI 2017).

A search node is a root (the start, or an outline vertex where the path bends) and an interval of
a triangle edge that the root sees whole, with the triangle beyond it. Expanding a node projects
the interval through that triangle onto its other edges; the root stays. The path bends only at
a vertex at an end of the interval, and then only round the obstacle there (a taut path turns
no further): the vertex opens as a new root for the sector between the line from the old root
through it and the first outline edge on the turning side, in every triangle round it. Opening
every triangle round a vertex, not only those reached edge to edge, and a vertex inside the cone
where the outline passes it twice, lets a path go through points where obstacles touch. The
f-value of a node, its root's distance plus the shortest
distance from the root through the interval to the goal, never overestimates, and a node in the
goal's triangle is a whole path of its f, so the first such node popped is a shortest path.
A root reached again at no better distance is not expanded again.

Unlike a visibility graph, the work is local: a root's interval goes only as far as its f-value
stays below the optimum, and an edge is crossed, never tested against the whole outline.
Orientations with a computed point (an interval's end) are decided with a relative tolerance of
_TOLERANCE, on the generous side: an end found collinear with a vertex is taken to be that vertex,
so a ray along a wall of a pixel map stays in the wall's triangles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mapbox_earcut
import numba
import numba.experimental
import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from shapely.geometry.base import BaseGeometry

from navopt.geometry.predicates import orient

_TOLERANCE = 1e-12
# A region of more holes than _FEW_HOLES is cut into pieces of about _PIECE_VERTICES vertices
# before it is triangulated, at irrational fractions of its extent (_CUT_OFFSET).
_PIECE_VERTICES = 2000
_FEW_HOLES = 16
# Pieces of at most so many vertices, and no hole, are triangulated together.
_SMALL_PIECE = 64
_CUT_OFFSET = (math.sqrt(5) - 1) / 2
# Rounds of splitting earcut's triangles at stray vertices before the pieces go to GEOS.
_REPAIRS = 1
# Nodes the search has room for before its arrays double.
_FIRST_ROOM = 1024
# Slack of the angles that bound a bend's sector, in radians: generous, as a wider sector costs
# only nodes.
_ANGLE_SLACK = 1e-9


@dataclass(frozen=True)
class Mesh:
    """A triangulation of a region: `xy` its vertices, `triangles` three vertex indices each,
    counterclockwise, `across[t, j]` the triangle beyond edge j (vertex j to vertex j + 1) or −1
    on the outline, `entry[t, j]` that edge's index in it, `bends` the vertices a shortest path
    may bend at (the outline's convex ones, and `pinches`, where it passes more than once),
    `fan_start` and `fan` the triangles round each vertex, `part` each triangle's connected
    part (triangles that share a vertex are connected, as the region's closure is there),
    `boxes` each one's bounding box (x min, y min, x max, y max)."""

    xy: np.ndarray
    triangles: np.ndarray
    across: np.ndarray
    entry: np.ndarray
    bends: np.ndarray
    pinches: np.ndarray
    fan_start: np.ndarray
    fan: np.ndarray
    part: np.ndarray
    boxes: np.ndarray


def triangulate(region: BaseGeometry) -> Mesh:
    """A triangulation of a polygonal region with no vertex added but where cut lines cross its
    outline, and the adjacency the search walks.

    A region of more than _PIECE_VERTICES vertices and _FEW_HOLES holes is first cut along a grid
    into pieces (the outline and the cut lines noded together, so neighbouring pieces share
    their vertices exactly); earcut triangulates each piece, as GEOS's constrained Delaunay
    triangulation grows with vertices times holes (27 s for a map of 18,672 obstacles) and is ten
    times slower per vertex. A piece whose triangles do not add up to its area is left to GEOS;
    triangles that do not meet edge to edge (earcut drops a vertex that lines up with its
    neighbours on one side of an edge) are split until they do. If a crack remains (where a
    piece's outline touches itself earcut can overlap its triangles and leave a gap of the same
    area), every piece goes to GEOS, and if one still remains, the whole region does."""
    region = _without_slivers(region)
    pieces = _pieces(region)
    # Small pieces without holes (a pixel map's pockets, a cut's slivers) go to GEOS at once: a
    # call each costs more than their triangles.
    small = (shapely.get_num_coordinates(pieces) <= _SMALL_PIECE) & (
        shapely.get_num_interior_rings(pieces) == 0
    )
    together = [shapely.multipolygons(pieces[small])] if small.any() else []
    for by_earcut in (True, False):
        triangles = [_triangles(piece, by_earcut) for piece in pieces[~small]]
        triangles += [_triangles(pockets, earcut=False) for pockets in together]
        mesh = _mesh(np.concatenate([np.empty((0, 3, 2)), *triangles]))
        for _ in range(_REPAIRS if by_earcut else 0):
            if _outline_matches(mesh, region):
                return mesh
            split = _split_at_junctions(mesh, region)
            if split is None:
                break
            mesh = _mesh(split)
        if _outline_matches(mesh, region):
            return mesh
    return _mesh(_triangles(region, earcut=False))


def _without_slivers(region: BaseGeometry) -> BaseGeometry:
    """The region less its parts narrower (2·area / perimeter) than the search's tolerance: float
    noise between a wall and the bounds (60.8 against 60.800000000000004) leaves such a part,
    whose triangles have no area, so that no mesh would match the region's outline."""
    parts = shapely.get_parts(region)
    parts = parts[~shapely.is_empty(parts)]
    if not len(parts):
        return region
    slack = _slack(np.reshape(region.bounds, (2, 2)))
    narrow = 2 * shapely.area(parts) <= shapely.length(parts) * slack
    if not narrow.any():
        return region
    return shapely.multipolygons(parts[~narrow])


def _slack(xy: np.ndarray) -> float:
    """The search's tolerance in the units of a region spanning these points."""
    return _TOLERANCE * float(np.ptp(xy, axis=0).max())


def _pieces(region: BaseGeometry) -> np.ndarray:
    polygons = shapely.get_parts(region)
    polygons = polygons[~shapely.is_empty(polygons)]
    k = math.ceil(math.sqrt(shapely.get_num_coordinates(region) / _PIECE_VERTICES))
    if k <= 1 or shapely.get_num_interior_rings(polygons).sum() <= _FEW_HOLES:
        return polygons  # cutting a spiky outline makes many pieces, and saves nothing here
    # Cut at irrational fractions of the extent, so that no cut runs along a pixel map's grid:
    # (j + offset) / k, none of them 1/2. (Offset on both sides, (j + offset) / (k + 2·offset),
    # the middle cut of an even count is the centre line, a grid line of a map of an even width:
    # the cut then ran an ulp beside Willow Garage's walls, noding left vertices 4e-15 apart,
    # and the search did not pass the slivers between them.)
    x0, y0, x1, y1 = region.bounds
    at = (np.arange(k - 1) + _CUT_OFFSET) / k
    cuts = [shapely.linestrings([(x, y0), (x, y1)]) for x in x0 + at * (x1 - x0)]
    cuts += [shapely.linestrings([(x0, y), (x1, y)]) for y in y0 + at * (y1 - y0)]
    noded = shapely.union_all(np.concatenate([shapely.get_rings(polygons), cuts]))
    faces = shapely.get_parts(shapely.polygonize(shapely.get_parts(noded)))
    shapely.prepare(region)
    faces = faces[shapely.contains(region, shapely.point_on_surface(faces))]
    # Noding can snap vertices that lie closer than rounding can tell (a pixel map's walls at
    # multiples of 0.05): then the pieces are not the region, and it is triangulated uncut.
    if not math.isclose(shapely.area(faces).sum(), region.area, rel_tol=1e-9):
        return polygons
    return faces


def _triangles(polygon: BaseGeometry, earcut: bool = True) -> np.ndarray:
    """The triangles of a polygon as corner coordinates, shape (n, 3, 2), in any orientation."""
    if earcut:
        rings = [shapely.get_coordinates(ring)[:-1] for ring in shapely.get_rings(polygon)]
        xy = np.vstack(rings)
        ends = np.cumsum([len(ring) for ring in rings]).astype(np.uint32)
        corners = xy[mapbox_earcut.triangulate_float64(xy, ends).reshape(-1, 3)]
        if math.isclose(np.abs(_twice_area(corners)).sum() / 2, polygon.area, rel_tol=1e-9):
            return corners
    triangles = shapely.get_parts(shapely.constrained_delaunay_triangles(polygon))
    return shapely.get_coordinates(shapely.get_exterior_ring(triangles)).reshape(-1, 4, 2)[:, :3]


def _split_at_junctions(mesh: Mesh, region: BaseGeometry) -> np.ndarray | None:
    """The mesh's triangles, each split at the vertices that lie inside one of its edges but are
    not its own (earcut drops a vertex that its hole bridges make collinear, on one side of an
    edge only), so that neighbours meet edge to edge. Such an edge and the edges along it on the
    other side have no neighbour, and none of them is a segment of the region's outline. None
    if there is no such vertex."""
    t, j, head, tail = _loose_edges(mesh, region)
    edges = shapely.linestrings(np.stack([mesh.xy[head], mesh.xy[tail]], axis=1))
    ends = np.unique(np.concatenate([head, tail]))
    slack = _slack(mesh.xy)
    edge, point = shapely.STRtree(shapely.points(mesh.xy[ends])).query(
        edges, predicate="dwithin", distance=slack
    )
    vertex = ends[point]
    on = (vertex != head[edge]) & (vertex != tail[edge])
    edge, vertex = edge[on], vertex[on]
    if not len(edge):
        return None
    # Each such edge a–b with vertices v1..vk along it becomes the chain a, v1, ..., vk, b, and
    # its triangle the fan of the chain's links round the triangle's third vertex.
    a, b = mesh.xy[head[edge]], mesh.xy[tail[edge]]
    order = np.lexsort((((mesh.xy[vertex] - a) * (b - a)).sum(axis=1), edge))
    edge, vertex = edge[order], vertex[order]
    first = np.r_[True, edge[1:] != edge[:-1]]
    last = np.r_[edge[1:] != edge[:-1], True]
    links_from = np.where(first, head[edge], np.r_[-1, vertex[:-1]])
    links_from = np.concatenate([links_from, vertex[last]])
    links_to = np.concatenate([vertex, tail[edge[last]]])
    owner = np.concatenate([edge, edge[last]])
    apex = mesh.triangles[t[owner], (j[owner] + 2) % 3]
    split = np.stack([mesh.xy[links_from], mesh.xy[links_to], mesh.xy[apex]], axis=1)
    kept = np.delete(mesh.xy[mesh.triangles], t[np.unique(edge)], axis=0)
    return np.concatenate([kept, split])


def _loose_edges(mesh: Mesh, region: BaseGeometry) -> tuple[np.ndarray, ...]:
    """The edges with no neighbour that are not one segment of the region's outline exactly (a
    junction's, a crack's, or an outline segment split by a cut or spanning a dropped vertex):
    their triangle, index in it, and end vertices."""
    t, j = np.nonzero(mesh.across < 0)
    head, tail = mesh.triangles[t, j], mesh.triangles[t, (j + 1) % 3]
    rings = shapely.get_rings(shapely.get_parts(region))
    xy, ring = shapely.get_coordinates(rings, return_index=True)
    same_ring = ring[1:] == ring[:-1]
    loose = ~np.isin(_segment_keys(mesh.xy[head], mesh.xy[tail]),
                     _segment_keys(xy[:-1][same_ring], xy[1:][same_ring]))  # fmt: skip
    return t[loose], j[loose], head[loose], tail[loose]


def _segment_keys(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """One key per segment a–b, whichever way round, equal for equal end coordinates."""
    a, b = a + 0.0, b + 0.0  # -0.0 becomes 0.0, whose bytes differ
    swap = (a[:, 0] > b[:, 0]) | ((a[:, 0] == b[:, 0]) & (a[:, 1] > b[:, 1]))
    ends = np.where(swap[:, None], np.hstack([b, a]), np.hstack([a, b]))
    return np.ascontiguousarray(ends).view(np.dtype((np.void, 32))).ravel()


def _twice_area(corners: np.ndarray) -> np.ndarray:
    """Each triangle's area, doubled and signed: positive if its corners run counterclockwise."""
    u, w = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    return u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]


def _outline_matches(mesh: Mesh, region: BaseGeometry) -> bool:
    """Whether the mesh's outline edges are the region's outline, not also a crack along a cut."""
    head = mesh.xy[mesh.triangles[mesh.across < 0]]
    tail = mesh.xy[np.roll(mesh.triangles, -1, axis=1)[mesh.across < 0]]
    length = np.hypot(*(tail - head).T).sum()
    return math.isclose(length, region.boundary.length, rel_tol=1e-9)


def _mesh(corners: np.ndarray) -> Mesh:
    turn = _twice_area(corners)
    corners = np.where((turn < 0)[:, None, None], corners[:, ::-1], corners)[turn != 0]
    # Merge equal vertices: as complex numbers, the pairs sort in one dimension (+0.0 and -0.0
    # are equal, as they should be).
    points, index = np.unique(
        np.ascontiguousarray(corners.reshape(-1, 2)).view(np.complex128), return_inverse=True
    )
    xy = np.column_stack([points.real, points.imag])
    tri = index.reshape(-1, 3).astype(np.int64)
    n = len(tri)
    # Edge j of triangle t runs from vertex j to j + 1; the same edge, the other way round, is
    # the neighbour's. Sorting the undirected edges pairs them.
    head, tail = tri, np.roll(tri, -1, axis=1)
    key = (np.minimum(head, tail) * len(xy) + np.maximum(head, tail)).ravel()
    order = np.argsort(key, kind="stable")
    twin = np.flatnonzero(key[order][1:] == key[order][:-1])
    across = np.full(3 * n, -1, dtype=np.int64)
    entry = np.full(3 * n, -1, dtype=np.int64)
    first, second = order[twin], order[twin + 1]
    across[first], across[second] = second // 3, first // 3
    entry[first], entry[second] = second % 3, first % 3
    across, entry = across.reshape(n, 3), entry.reshape(n, 3)
    bends, pinches, fan_start, fan, part, boxes, shortest = _around_vertices(xy, tri, across)
    if shortest < np.inf and shortest <= _slack(xy):  # none where there are no triangles
        return _mesh(xy[_onto_near_neighbours(xy, tri)][tri])
    return Mesh(xy, tri, across, entry, bends, pinches, fan_start, fan, part, boxes)


def _onto_near_neighbours(xy: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """For each vertex, the one it is moved onto where the ends of an edge lie within the
    search's tolerance in x and y (noding can leave vertices 4e-15 apart, and the search, which
    takes such points for one, does not pass the slivers between them): the first of each
    cluster; the mesh is then built again, without the triangles left with no area."""
    ends = np.roll(tri, -1, axis=1)
    short = np.abs(xy[ends] - xy[tri]).reshape(-1, 2).max(axis=1) <= _slack(xy)
    a, b = tri.ravel()[short], ends.ravel()[short]
    links = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(xy),) * 2)
    label = connected_components(links, directed=False)[1]
    first = np.full(label.max() + 1, len(xy))
    np.minimum.at(first, label, np.arange(len(xy)))
    return first[label]


@numba.njit(cache=True)
def _around_vertices(xy, tri, across):
    """What the search needs round each vertex and triangle: the bends (a free angle above π
    is a convex corner of the outline, or of no obstacle at all; a vertex on more than two
    outline edges is passed twice, a pinch), the triangles round each vertex (in corner order),
    each triangle's connected part (triangles that share a vertex are connected) and box, and
    the shortest edge (the larger of its lengths in x and y)."""
    n, m = len(tri), len(xy)
    shortest = np.inf
    free_angle = np.zeros(m)
    outline = np.zeros(m, dtype=np.int64)
    count = np.zeros(m + 1, dtype=np.int64)
    boxes = np.empty((n, 4))
    for t in range(n):
        for j in range(3):
            a, b, c = tri[t, j], tri[t, (j + 1) % 3], tri[t, (j + 2) % 3]
            abx, aby = xy[b, 0] - xy[a, 0], xy[b, 1] - xy[a, 1]
            acx, acy = xy[c, 0] - xy[a, 0], xy[c, 1] - xy[a, 1]
            shortest = min(shortest, max(abs(abx), abs(aby)))
            free_angle[a] += np.arctan2(abs(abx * acy - aby * acx), abx * acx + aby * acy)
            count[a + 1] += 1
        for j in range(3):
            if across[t, j] < 0:
                outline[tri[t, j]] += 1
                outline[tri[t, (j + 1) % 3]] += 1
        corners = xy[tri[t]]
        boxes[t, 0], boxes[t, 1] = corners[:, 0].min(), corners[:, 1].min()
        boxes[t, 2], boxes[t, 3] = corners[:, 0].max(), corners[:, 1].max()
    pinches = outline > 2
    bends = (free_angle > np.pi * (1 + 1e-9)) | pinches
    fan_start = np.cumsum(count)
    fill = fan_start[:-1].copy()
    fan = np.empty(3 * n, dtype=np.int64)
    root = np.arange(n)  # union-find of the triangles round each vertex
    for t in range(n):
        for j in range(3):
            v = tri[t, j]
            fan[fill[v]] = t
            fill[v] += 1
    for v in range(m):
        first = fan[fan_start[v]] if fan_start[v] < fan_start[v + 1] else -1
        for k in range(fan_start[v] + 1, fan_start[v + 1]):
            _unite(root, first, fan[k])
    part = np.empty(n, dtype=np.int64)
    for t in range(n):
        part[t] = _find(root, t)
    return bends, pinches, fan_start, fan, part, boxes, shortest


@numba.njit(cache=True, inline="always")
def _find(root, t):
    while root[t] != t:
        root[t] = root[root[t]]
        t = root[t]
    return t


@numba.njit(cache=True, inline="always")
def _unite(root, a, b):
    a, b = _find(root, a), _find(root, b)
    if a != b:
        root[max(a, b)] = min(a, b)


def shortest_path(mesh: Mesh, start, goal) -> np.ndarray | None:
    """The shortest path in the mesh's region (its closure: outline touching allowed) from `start`
    to `goal`, as a polyline, or None if they lie in different parts of it. Both must lie in it."""
    sx, sy = map(float, start)
    gx, gy = map(float, goal)
    start_in, goal_in = (_containing(mesh, x, y) for x, y in ((sx, sy), (gx, gy)))
    if not (start_in.any() and goal_in.any()):
        raise ValueError("start and goal must lie in the meshed region")
    if not np.isin(mesh.part[start_in], mesh.part[goal_in]).any():
        return None
    pred = np.full(len(mesh.xy), -2, dtype=np.int64)
    found, root, bend = _search(
        mesh.xy, mesh.triangles, mesh.across, mesh.entry, mesh.bends, mesh.pinches,
        mesh.fan_start, mesh.fan, np.flatnonzero(start_in), goal_in, sx, sy, gx, gy,
        _slack(mesh.xy), pred, _FIRST_ROOM,
    )  # fmt: skip
    if not found:
        return None
    path = [(gx, gy)]
    if np.isfinite(bend[0]):
        path.append((bend[0], bend[1]))
    while root >= 0:
        path.append(tuple(mesh.xy[root]))
        root = int(pred[root])
    path.append((sx, sy))
    return np.array(path[::-1])


def _containing(mesh: Mesh, x: float, y: float) -> np.ndarray:
    """Which triangles hold the point, boundary included (decided exactly)."""
    box = mesh.boxes
    near = np.flatnonzero((box[:, 0] <= x) & (x <= box[:, 2]) & (box[:, 1] <= y) & (y <= box[:, 3]))
    inside = np.zeros(len(mesh.triangles), dtype=bool)
    inside[near] = _holds(mesh.xy[mesh.triangles[near]], x, y)
    return inside


@numba.njit(cache=True)
def _holds(corners, x, y):
    out = np.ones(len(corners), dtype=np.bool_)
    for t in range(len(corners)):
        for j in range(3):
            p, q = corners[t, j], corners[t, (j + 1) % 3]
            if orient(p[0], p[1], q[0], q[1], x, y) < 0:
                out[t] = False
    return out


@numba.njit(cache=True, inline="always")
def _side(ox, oy, px, py, qx, qy, tol):
    """1 if q lies left of the line from o through p, −1 if right, 0 within the tolerance."""
    ux, uy, wx, wy = px - ox, py - oy, qx - ox, qy - oy
    cross = ux * wy - uy * wx
    bound = tol * (abs(ux) + abs(uy)) * (abs(wx) + abs(wy))
    if cross > bound:
        return 1
    if cross < -bound:
        return -1
    return 0


@numba.njit(cache=True, inline="always")
def _hit(ox, oy, px, py, ax, ay, bx, by):
    """Where the line from o through p meets the segment a–b (clamped to it)."""
    dx, dy, ex, ey = px - ox, py - oy, bx - ax, by - ay
    den = dx * ey - dy * ex
    if den == 0.0:
        return ax, ay
    s = min(max(((ax - ox) * dy - (ay - oy) * dx) / den, 0.0), 1.0)
    return ax + s * ex, ay + s * ey


@numba.njit(cache=True)
def _estimate(ox, oy, lx, ly, rx, ry, gx, gy):
    """The shortest distance from o through the segment l–r to g, o not on its line: straight if
    the line o–g (g mirrored to the far side) crosses the segment, else by its nearer end."""
    ex, ey = rx - lx, ry - ly
    root_side = ex * (oy - ly) - ey * (ox - lx)
    goal_side = ex * (gy - ly) - ey * (gx - lx)
    if (root_side > 0) == (goal_side > 0) and goal_side != 0.0:
        length2 = ex * ex + ey * ey
        if length2 > 0:
            t = ((gx - lx) * ex + (gy - ly) * ey) / length2
            gx, gy = 2 * (lx + t * ex) - gx, 2 * (ly + t * ey) - gy
    dx, dy = gx - ox, gy - oy
    den = dx * ey - dy * ex
    if den != 0.0:
        s = ((lx - ox) * dy - (ly - oy) * dx) / den
        if 0.0 <= s <= 1.0:
            return np.hypot(dx, dy)
    via_l = np.hypot(lx - ox, ly - oy) + np.hypot(gx - lx, gy - ly)
    via_r = np.hypot(rx - ox, ry - oy) + np.hypot(gx - rx, gy - ry)
    return min(via_l, via_r)


_LEFT, _RIGHT = 1, 2
# Kinds of node, in the triangle column: a node in the goal's triangle is the whole path; a bend
# opens a vertex as a root.
_FINAL, _BEND = -1, -2


@numba.njit(cache=True)
def _search(xy, tri, across, entry, bends, pinches, fan_start, fan, start_tris, goal_in, sx, sy,
            gx, gy, tol, pred, first_room):  # fmt: skip
    """A* over interval nodes. Returns whether the goal was reached, the last root before it
    (−1: the start) and the point the last leg bends at on an interval's end (nan if none);
    `pred` is filled with each root's own root (−1: the start).

    A node is a row of `ints` (root, triangle or _FINAL or _BEND, entry edge or side or bend
    flag) and of `floats` (left x, y, right x, y: the interval seen from the root; the root's
    distance g). A bend's vertex is in its left x, as an integer."""
    q = _Queue(first_room)
    best = np.full(len(xy), np.inf)
    # Decided exactly (_containing), as whether the start lies on an edge must be: a float
    # cross product that rounds to 0 where the start lies an ulp inside one triangle left the
    # triangle beyond unsearched, and with it every path through that edge.
    holds_start = np.zeros(len(tri), dtype=np.bool_)
    holds_start[start_tris] = True
    opened = np.full((len(xy), 2), -3, dtype=np.int64)  # the root each side was opened from
    bend = np.array([np.nan, np.nan])
    for t in start_tris:
        if goal_in[t]:
            return True, -1, bend
        for j in range(3):
            p0, p1 = tri[t, j], tri[t, (j + 1) % 3]
            # Every vertex round the start may be where the path first bends, on either side.
            for side in (_LEFT, _RIGHT):
                _push_bend(q, -1, sx, sy, 0.0, p0, side, xy, gx, gy, best, tol)
            if across[t, j] < 0:
                continue
            if holds_start[across[t, j]]:
                continue  # the start is on this edge: the triangle beyond is a start's too
            _push_interval(q, -1, across[t, j], entry[t, j], xy[p1, 0], xy[p1, 1],
                           xy[p0, 0], xy[p0, 1], 0.0, sx, sy, gx, gy)  # fmt: skip
    while q.size:
        i = q.pop()
        root, t, k = q.ints[i, 0], q.ints[i, 1], q.ints[i, 2]
        lx, ly, rx, ry, g = (
            q.floats[i, 0],
            q.floats[i, 1],
            q.floats[i, 2],
            q.floats[i, 3],
            q.floats[i, 4],
        )
        if t == _FINAL:
            if k == 1:
                bend[0], bend[1] = lx, ly
            return True, root, bend
        if root >= 0:
            if g > best[root] + tol:
                continue  # the root was reached by a shorter way since
            ox, oy = xy[root, 0], xy[root, 1]
        else:
            ox, oy = sx, sy
        if t == _BEND:
            _open(q, int(lx), k, root, ox, oy, g, xy, tri, across, entry, bends, fan_start, fan,
                  goal_in, gx, gy, tol, best, opened, pred)  # fmt: skip
        elif goal_in[t]:
            # The goal's triangle: the rest is straight, or bends at an end of the interval.
            f = g + _estimate(ox, oy, lx, ly, rx, ry, gx, gy)
            if _side(ox, oy, lx, ly, gx, gy, tol) > 0:
                q.push(f, np.inf, root, _FINAL, 1, lx, ly, 0.0, 0.0, g)
            elif _side(ox, oy, rx, ry, gx, gy, tol) < 0:
                q.push(f, np.inf, root, _FINAL, 1, rx, ry, 0.0, 0.0, g)
            else:
                q.push(f, np.inf, root, _FINAL, 0, 0.0, 0.0, 0.0, 0.0, g)
        else:
            while t >= 0:  # along a chain of single successors
                t, k, lx, ly, rx, ry = _expand(
                    q, root, ox, oy, t, k, lx, ly, rx, ry, g, xy, tri, across, entry, pinches,
                    goal_in, gx, gy, tol, best,
                )  # fmt: skip
    return False, -1, bend


@numba.njit(cache=True)
def _expand(q, root, ox, oy, t, k, lx, ly, rx, ry, g, xy, tri, across, entry, pinches, goal_in,
            gx, gy, tol, best):  # fmt: skip
    """Project the interval l–r, seen from o, through triangle t (entered by edge k, from its
    vertex a to b, so that a is on the left) onto its other edges, and queue the bends at the
    vertices o sees there that no successor has as its own end. Where that leaves one interval
    and no bend, outside the goal's triangle, the interval is returned (its triangle, entry edge
    and ends) for the caller to expand at once rather than queued: it is the only successor,
    and its f is no less (Polyanya's intermediate pruning). Else the triangle returned is −1."""
    a, b, c = tri[t, k], tri[t, (k + 1) % 3], tri[t, (k + 2) % 3]
    ax, ay, bx, by, cx, cy = xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], xy[c, 0], xy[c, 1]
    e_bc, e_ca = (k + 1) % 3, (k + 2) % 3
    left_is_a = lx == ax and ly == ay
    right_is_b = rx == bx and ry == by
    side_l = _side(ox, oy, lx, ly, cx, cy, tol)
    side_r = _side(ox, oy, rx, ry, cx, cy, tol)
    # Which ends a successor takes over (it opens them when expanded), so they wait for it.
    a_waits = b_waits = c_left_waits = c_right_waits = c_seen = False
    # The successors: up to two intervals, each its triangle, entry edge and ends.
    u1 = u2 = -1
    e1 = e2 = 0
    l1x = l1y = r1x = r1y = l2x = l2y = r2x = r2y = 0.0
    if side_l > 0:  # both rays cross b–c
        l1x, l1y = _hit(ox, oy, lx, ly, bx, by, cx, cy)
        r1x, r1y = (bx, by) if right_is_b else _hit(ox, oy, rx, ry, bx, by, cx, cy)
        u1, e1 = across[t, e_bc], entry[t, e_bc]
        b_waits = right_is_b and u1 >= 0
    elif side_r < 0:  # both rays cross c–a
        l1x, l1y = (ax, ay) if left_is_a else _hit(ox, oy, lx, ly, cx, cy, ax, ay)
        r1x, r1y = _hit(ox, oy, rx, ry, cx, cy, ax, ay)
        u1, e1 = across[t, e_ca], entry[t, e_ca]
        a_waits = left_is_a and u1 >= 0
    else:  # c lies in the cone
        c_seen = True
        if side_r > 0:
            l1x, l1y = cx, cy
            r1x, r1y = (bx, by) if right_is_b else _hit(ox, oy, rx, ry, bx, by, cx, cy)
            u1, e1 = across[t, e_bc], entry[t, e_bc]
            b_waits = right_is_b and u1 >= 0
            c_left_waits = u1 >= 0
        if side_l < 0:
            l2x, l2y = (ax, ay) if left_is_a else _hit(ox, oy, lx, ly, cx, cy, ax, ay)
            r2x, r2y = cx, cy
            u2, e2 = across[t, e_ca], entry[t, e_ca]
            a_waits = left_is_a and u2 >= 0
            c_right_waits = u2 >= 0
    bent = False
    if left_is_a and not a_waits:
        bent |= _push_bend(q, root, ox, oy, g, a, _LEFT, xy, gx, gy, best, tol)
    if right_is_b and not b_waits:
        bent |= _push_bend(q, root, ox, oy, g, b, _RIGHT, xy, gx, gy, best, tol)
    # A vertex inside the cone is a bend only where the outline passes it twice: a path goes
    # straight on through it into the triangles beyond. Elsewhere a turn there is not taut
    # (the successor on its other side turns there if one should), and opening it anyway made
    # millions of nodes on a street grid.
    if c_seen and pinches[c] and not c_left_waits:
        bent |= _push_bend(q, root, ox, oy, g, c, _LEFT, xy, gx, gy, best, tol)
    if c_seen and pinches[c] and not c_right_waits:
        bent |= _push_bend(q, root, ox, oy, g, c, _RIGHT, xy, gx, gy, best, tol)
    if u1 < 0:  # the one successor, if any, in the second slot
        u1, e1, l1x, l1y, r1x, r1y, u2 = u2, e2, l2x, l2y, r2x, r2y, -1
    if u1 >= 0 and u2 < 0 and not bent and not goal_in[u1]:
        return u1, e1, l1x, l1y, r1x, r1y
    _push_interval(q, root, u1, e1, l1x, l1y, r1x, r1y, g, ox, oy, gx, gy)
    _push_interval(q, root, u2, e2, l2x, l2y, r2x, r2y, g, ox, oy, gx, gy)
    return -1, 0, 0.0, 0.0, 0.0, 0.0


@numba.njit(cache=True)
def _open(q, v, side, root, ox, oy, g, xy, tri, across, entry, bends, fan_start, fan, goal_in,
          gx, gy, tol, best, opened, pred):  # fmt: skip
    """Open vertex v, seen from o (the root, at distance g), as a root for what lies beyond the
    line o–v on `side`: an interval on the far edge of each triangle round v within the turn."""
    vx, vy = xy[v, 0], xy[v, 1]
    gv = g + np.hypot(vx - ox, vy - oy)
    if gv > best[v] + tol:
        return
    if gv < best[v] - tol:
        best[v] = gv
        pred[v] = root
        opened[v, 0] = opened[v, 1] = -3
    elif opened[v, side - 1] == root:
        return
    opened[v, side - 1] = root
    gv = best[v]
    # A taut path turns round the obstacle: from the line o–v up to the first outline edge on
    # the turning side. Beyond it, or with none within a half-turn, it would not be shortest.
    sign = 1 if side == _LEFT else -1
    fx, fy = vx - ox, vy - oy
    ahead = fx != 0.0 or fy != 0.0  # else the root is the vertex: it sees all round
    limit = 2 * np.pi
    if ahead:
        for m in range(fan_start[v], fan_start[v + 1]):
            u = fan[m]
            j = _corner_index(tri, u, v)
            outline = across[u, (j + 2) % 3] < 0 if side == _LEFT else across[u, j] < 0
            if outline:
                w = tri[u, (j + 2) % 3] if side == _LEFT else tri[u, (j + 1) % 3]
                limit = min(limit, _turn(fx, fy, xy[w, 0] - vx, xy[w, 1] - vy, sign))
        if limit > np.pi + _ANGLE_SLACK:
            return
    for m in range(fan_start[v], fan_start[v + 1]):
        u = fan[m]
        j = _corner_index(tri, u, v)
        p0, p1 = tri[u, (j + 1) % 3], tri[u, (j + 2) % 3]  # the far edge's right and left ends
        if ahead:
            near, far = (p0, p1) if side == _LEFT else (p1, p0)
            begin = _turn(fx, fy, xy[near, 0] - vx, xy[near, 1] - vy, sign)
            end = _turn(fx, fy, xy[far, 0] - vx, xy[far, 1] - vy, sign)
            if begin > end:
                begin -= 2 * np.pi  # the sector holds the line's own direction
            if end < -_ANGLE_SLACK or begin > limit + _ANGLE_SLACK:
                continue
        if goal_in[u]:
            q.push(gv + np.hypot(gx - vx, gy - vy), np.inf, v, _FINAL, 0, 0.0, 0.0, 0.0, 0.0, gv)
            continue
        rx, ry, lx, ly = xy[p0, 0], xy[p0, 1], xy[p1, 0], xy[p1, 1]
        keep_r = sign * _side(ox, oy, vx, vy, rx, ry, tol) >= 0
        keep_l = sign * _side(ox, oy, vx, vy, lx, ly, tol) >= 0
        if not (keep_r or keep_l):
            continue
        e = (j + 1) % 3
        if across[u, e] < 0:
            # No interval beyond: its ends, seen along the triangle's sides, bend here.
            if keep_l and bends[p1]:
                _push_bend(q, v, vx, vy, gv, p1, _LEFT, xy, gx, gy, best, tol)
            if keep_r and bends[p0]:
                _push_bend(q, v, vx, vy, gv, p0, _RIGHT, xy, gx, gy, best, tol)
            continue
        if not keep_r:
            rx, ry = _hit(ox, oy, vx, vy, rx, ry, lx, ly)
        elif not keep_l:
            lx, ly = _hit(ox, oy, vx, vy, lx, ly, rx, ry)
        _push_interval(q, v, across[u, e], entry[u, e], lx, ly, rx, ry, gv, vx, vy, gx, gy)


@numba.njit(cache=True, inline="always")
def _push_interval(q, root, t, k, lx, ly, rx, ry, g, ox, oy, gx, gy):
    if t >= 0:
        q.push(g + _estimate(ox, oy, lx, ly, rx, ry, gx, gy), g, root, t, k, lx, ly, rx, ry, g)


@numba.njit(cache=True, inline="always")
def _push_bend(q, root, ox, oy, g, v, side, xy, gx, gy, best, tol):
    vx, vy = xy[v, 0], xy[v, 1]
    gv = g + np.hypot(vx - ox, vy - oy)
    if gv > best[v] + tol:
        return False  # reached by a shorter way already
    q.push(gv + np.hypot(gx - vx, gy - vy), gv, root, _BEND, side, float(v), 0.0, 0.0, 0.0, g)
    return True


@numba.experimental.jitclass(
    [
        ("ints", numba.int64[:, :]),
        ("floats", numba.float64[:, :]),
        ("heap_f", numba.float64[:]),
        ("heap_g", numba.float64[:]),
        ("heap_n", numba.int64[:]),
        ("size", numba.int64),
        ("count", numba.int64),
    ]
)
class _Queue:
    """The nodes, and a binary min-heap of them by f (at equal f, larger g first: nearer the
    goal; a final node's is inf). Both double when full."""

    def __init__(self, room):
        self.ints = np.empty((room, 3), dtype=np.int64)
        self.floats = np.empty((room, 5), dtype=np.float64)
        self.heap_f = np.empty(room, dtype=np.float64)
        self.heap_g = np.empty(room, dtype=np.float64)
        self.heap_n = np.empty(room, dtype=np.int64)
        self.size = 0
        self.count = 0

    def push(self, f, key_g, root, t, k, lx, ly, rx, ry, g):
        if self.count == len(self.ints):
            n = len(self.ints)
            ints, floats = np.empty((2 * n, 3), dtype=np.int64), np.empty((2 * n, 5))
            ints[:n], floats[:n] = self.ints, self.floats
            self.ints, self.floats = ints, floats
        if self.size == len(self.heap_f):
            n = len(self.heap_f)
            hf, hg, hn = np.empty(2 * n), np.empty(2 * n), np.empty(2 * n, dtype=np.int64)
            hf[:n], hg[:n], hn[:n] = self.heap_f, self.heap_g, self.heap_n
            self.heap_f, self.heap_g, self.heap_n = hf, hg, hn
        i = self.count
        self.ints[i, 0], self.ints[i, 1], self.ints[i, 2] = root, t, k
        self.floats[i, 0], self.floats[i, 1], self.floats[i, 2] = lx, ly, rx
        self.floats[i, 3], self.floats[i, 4] = ry, g
        self.count += 1
        at = self.size
        self.heap_f[at], self.heap_g[at], self.heap_n[at] = f, key_g, i
        self.size += 1
        while at > 0:
            parent = (at - 1) // 2
            if not self._before(at, parent):
                break
            self._swap(at, parent)
            at = parent

    def pop(self):
        top = self.heap_n[0]
        self.size -= 1
        last = self.size
        self.heap_f[0], self.heap_g[0], self.heap_n[0] = (
            self.heap_f[last],
            self.heap_g[last],
            self.heap_n[last],
        )
        at = 0
        while True:
            low, left, right = at, 2 * at + 1, 2 * at + 2
            if left < self.size and self._before(left, low):
                low = left
            if right < self.size and self._before(right, low):
                low = right
            if low == at:
                return top
            self._swap(at, low)
            at = low

    def _before(self, i, j):
        return self.heap_f[i] < self.heap_f[j] or (
            self.heap_f[i] == self.heap_f[j] and self.heap_g[i] > self.heap_g[j]
        )

    def _swap(self, i, j):
        self.heap_f[i], self.heap_f[j] = self.heap_f[j], self.heap_f[i]
        self.heap_g[i], self.heap_g[j] = self.heap_g[j], self.heap_g[i]
        self.heap_n[i], self.heap_n[j] = self.heap_n[j], self.heap_n[i]


@numba.njit(cache=True, inline="always")
def _corner_index(tri, u, v):
    j = 0
    while tri[u, j] != v:
        j += 1
    return j


@numba.njit(cache=True, inline="always")
def _turn(fx, fy, wx, wy, sign):
    """The angle in [0, 2π) from direction f to direction w, counterclockwise for sign 1,
    clockwise for −1."""
    angle = np.arctan2(sign * (fx * wy - fy * wx), fx * wx + fy * wy)
    return angle if angle >= 0.0 else angle + 2 * np.pi
