"""The guided model (`"model": "guided"`): the paper's repulsion around a guide free of traps.

The guide is a travel time T to the goal, solved once per scenario by fast marching (scikit-fmm)
on a grid over the bounds (GUIDE_CELLS nodes along the longer side; the cell is halved, up to
REFINEMENTS times, while the grid closes every way from start to goal that the exact free region
has, such as a door narrower than a cell), with a speed that slows near obstacles and walls:

    |∇T| = 1 / F,   F = clip((clearance / margin)², SPEED_FLOOR, 1)

The margin is a quarter of the gene D2 (MARGIN_PER_D2), the range the repulsion acts within,
rounded to one of MARGIN_LEVELS margins spaced geometrically over the scenario's D2 bounds: one
T per level is solved, and each path follows the level nearest its own D2/4, so the optimiser
tunes how far the guide keeps from walls. The margins stop at the scenario's reach, the most
clearance any path can keep (its start's, or the goal's plus Tol, since the robot stops within
Tol of the goal): a wider margin could not raise d_min, only take a longer way round. (A margin
fixed per scenario was too timid for narrow gaps or too bold for open maps; D1 would tie it to
eq. 12's f4 = 1/D1, which rewards a large D1 and so a wide berth whatever the length;
docs/model.md has the measurements.)

T has no local minimum other than the goal in the goal's component of the free space (every
point has a downhill optimal path), it prefers passages at least a margin from every wall (a
passage narrower than 2·margin is slow, so it is taken only when nothing wider reaches the goal),
and it is sampled in O(1) per step whatever the size of the map. At the robot's position r the
guide direction g points to the least T on a circle of radius LOOKAHEAD cells around r
(semi-Lagrangian: a ridge of T, where two ways round an obstacle tie, picks one side instead of
averaging them away, as a gradient would), each sample read from the free nodes around it only
(`sample_free`: in a one-cell aisle every sample touches blocked nodes).

The field the robot follows is E = k1·Q_G·g + R, with R the paper's repulsion (the closed-form
edge integral, navopt.models.paper.edge_integral) summed over every edge whose own distance lies in
(D1, D2], the four workspace walls included; the step turns at most CONE away from g, so the
repulsion bends the path but never cancels its progress in T. docs/model.md has the reasoning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import NamedTuple

import numba
import numpy as np
import shapely
import skfmm
from scipy.ndimage import distance_transform_edt, label, map_coordinates

from navopt.geometry.optimum import free_part
from navopt.geometry.overlay import union
from navopt.geometry.raster import Raster
from navopt.geometry.spatial import edges_near
from navopt.geometry.workspace import pack_edges, point_edge_dist_sq
from navopt.models.base import (
    D1,
    D2,
    D_MIN_FLOOR,
    K1,
    K2,
    PARALLEL_ROWS,
    Q_GOAL,
    Q_OBS,
    STEP,
    STUCK_WINDOW,
    FieldModel,
    edge_integral,
    goal_offset,
    query_chunks,
    row_by_row,
    split_queries,
    stalled,
)

GUIDE_CELLS = 512  # grid nodes along the longer side of the bounds, unless model_options say
CELLS_RANGE = (32, 512)  # what model_options' "cells" may say
REFINEMENTS = 2  # times the grid may be halved to join a start the exact free region joins
MARGIN_LEVELS = 6  # guide margins over the D2 bounds (one fast-marching solve each)
MARGIN_PER_D2 = 0.25  # a path's guide margin is this share of its D2
SPEED_FLOOR = 1e-3  # least speed of the travel time, at a wall
LOOKAHEAD = 2.0  # radius of the guide's look-ahead circle, in grid cells
DIRECTIONS = 32  # directions sampled on that circle
CONE = math.radians(45.0)  # the most the repulsion may turn a step away from the guide
DEAD_BAND = math.radians(1.0)  # a smaller change of heading is not taken
BLOCKED = 1e12  # T at grid nodes in obstacles, on walls, or cut off from the goal
UNKNOWN = BLOCKED / 10  # Guide.near_goal beyond its band: larger than any distance, not blocked
_ANGLES = 2.0 * np.pi * np.arange(DIRECTIONS) / DIRECTIONS
_CIRCLE = np.column_stack([np.cos(_ANGLES), np.sin(_ANGLES)])  # the look-ahead's unit offsets


@dataclass(frozen=True, eq=False)
class Guide:
    """The guide of one scenario: T for each level (`times[level]`, BLOCKED where the goal cannot
    be reached; `levels[level]` is the D2 it serves, its margin MARGIN_PER_D2 times that, spaced
    from the least D2 up to the scenario's reach or the largest D2) and
    the plain geodesic distance to the goal (`distance`, for the fitness of unfinished paths and
    the last step's line of sight; where the goal cannot be reached, that of the nearest node
    that can) on nodes origin + (i·hx, j·hy), `[j, i]`. `walls` holds the bounds' four edges in
    `navopt.geometry.workspace.Edges.segments` form.

    Each array is solved on first use: a query navigated with one parameter row needs one level's
    T (`times_for`) and the distance only near the goal (`near_goal`), not the six solves of a
    population's guide; what they hold is the same either way."""

    origin: tuple[float, float]
    spacing: tuple[float, float]
    levels: np.ndarray
    walls: np.ndarray
    phi: np.ma.MaskedArray  # the goal's front (signed distance to its circle), masked where blocked
    clearance: np.ndarray  # each node's clearance, which sets the speed of each level
    radius: float  # the front circle's radius
    goal: tuple[float, float]
    near: float  # the distance from the goal within which `near_goal` is solved
    solved: dict = field(default_factory=dict, repr=False)  # what has been solved, by key

    @property
    def margins(self) -> np.ndarray:
        return MARGIN_PER_D2 * self.levels

    def time(self, level: int) -> np.ndarray:
        """T of one level (equal margins share one solve)."""
        margin = float(self.margins[level])
        if ("time", margin) not in self.solved:
            speed = np.clip((self.clearance / margin) ** 2, SPEED_FLOOR, 1.0)
            solution = _marched(skfmm.travel_time, self.phi, speed, dx=self.spacing[::-1])
            self.solved["time", margin] = _filled(solution, self.phi)
        return self.solved["time", margin]

    @property
    def times(self) -> np.ndarray:
        """T of every level, stacked."""
        if "times" not in self.solved:
            self.solved["times"] = np.stack([self.time(k) for k in range(len(self.levels))])
        return self.solved["times"]

    def times_for(self, d2) -> tuple[np.ndarray, np.ndarray]:
        """(times, levels) for rows of these D2 values: the one level they all follow, as a
        view, if they follow one (a query's single row), else every level (a population uses
        most of them; `margin_level` picks the same level from either)."""
        if "times" not in self.solved:
            used = {margin_level(float(v), self.levels) for v in np.atleast_1d(d2)}
            if len(used) == 1:
                (k,) = used
                return self.time(k)[None], self.levels[[k]]
        return self.times, self.levels

    @property
    def distance(self) -> np.ndarray:
        if "distance" not in self.solved:
            solution = _marched(skfmm.distance, self.phi, dx=self.spacing[::-1])
            self.solved["distance"] = _spread(_filled(solution, self.phi) + self.radius)
        return self.solved["distance"]

    @property
    def near_goal(self) -> np.ndarray:
        """`distance` where it is at most `near` from the goal, UNKNOWN beyond; the whole
        `distance` once that is solved. The last step's line-of-sight test reads nothing
        farther, so this is solved in a narrow band on a window of nodes around the goal, wide
        enough that a node it reads takes the value of the same nearest reachable node as in
        the whole (`_spread`)."""
        if "distance" in self.solved:
            return self.solved["distance"]
        if "near" not in self.solved:
            reach = 2.0 * self.near + self.radius + 3.0 * max(self.spacing)
            window = _window(self.phi.shape, self.origin, self.spacing, self.goal, reach)
            phi = np.ma.MaskedArray(  # skfmm misreads a strided slice: copy it
                np.ascontiguousarray(self.phi.data[window]),
                mask=np.ascontiguousarray(np.ma.getmaskarray(self.phi)[window]),
            )
            band = _marched(skfmm.distance, phi, dx=self.spacing[::-1], narrow=self.near)
            part = _filled(band, phi) + self.radius
            part[np.ma.getmaskarray(band) & ~np.ma.getmaskarray(phi)] = UNKNOWN
            values = np.full(self.phi.shape, UNKNOWN)
            values[window] = _spread(part) if (part < BLOCKED).any() else UNKNOWN
            self.solved["near"] = values
        return self.solved["near"]

    def remaining(self, points) -> np.ndarray:
        """Geodesic distance to the goal at each of `points` ((n, 2)), bilinear on the grid; in an
        obstacle or cut off from the goal, that of the nearest grid node that reaches it."""
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        at = [
            (pts[:, 1] - self.origin[1]) / self.spacing[1],
            (pts[:, 0] - self.origin[0]) / self.spacing[0],
        ]
        return map_coordinates(self.distance, at, order=1, mode="nearest")


@dataclass(frozen=True, eq=False)
class _Map:
    """What the guide needs of a map whatever the query: its walls and obstacles, and for each
    grid size the raster of nodes, their clearance and their connected parts (solved once)."""

    bounds: tuple[float, float, float, float]
    frame: shapely.LinearRing
    blocked: shapely.Geometry
    grids: dict = field(default_factory=dict, repr=False)

    def grid(self, cells: int) -> tuple[Raster, np.ndarray, np.ndarray]:
        if cells not in self.grids:
            raster = Raster.nodes(self.bounds, cells, self.blocked)
            self.grids[cells] = (raster, raster.clearance(), label(raster.free)[0])
        return self.grids[cells]

    def clearance(self, xy) -> float:
        """The exact distance from `xy` to the walls and obstacles."""
        point = shapely.Point(xy)
        return min(
            shapely.distance(self.frame, point),
            shapely.distance(self.blocked, point) if not self.blocked.is_empty else math.inf,
        )


@lru_cache(maxsize=4)
def _map(bounds, obstacles_wkb) -> _Map:
    # empty without obstacles; imported ones are disjoint: their MultiPolygon, no union to
    # compute (112 s of a 1024² noise map's 147 s guide)
    blocked = union(shapely.from_wkb(list(obstacles_wkb)))
    if obstacles_wkb:
        shapely.prepare(blocked)
    return _Map(bounds, shapely.box(*bounds).exterior, blocked)


def guide_of(scenario) -> Guide:
    """The scenario's guide, built on first use and cached per geometry (like
    navopt.geometry.optimum); what does not depend on the query is cached per map."""
    return _build(
        tuple(map(float, scenario.bounds)),
        tuple(map(float, scenario.start)),
        tuple(map(float, scenario.goal)),
        float(scenario.tolerance),
        tuple(shapely.to_wkb(scenario.obstacles)),
        tuple(map(float, scenario.param_bounds["d2"])),
        float(scenario.param_bounds["step"][1]),
        int(scenario.model_options.get("cells", GUIDE_CELLS)),
        float(scenario.robot_radius),
    )


@lru_cache(maxsize=8)
def _build(
    bounds, start, goal, tolerance, obstacles_wkb, d2_bounds, step, base, robot_radius
) -> Guide:
    xmin, ymin, xmax, ymax = bounds
    width, height = xmax - xmin, ymax - ymin
    room = _map(bounds, obstacles_wkb)
    arrival = min(tolerance / 2, 0.5 * min(width, height))
    cells = base
    while True:
        grid, clearance, parts = room.grid(cells)
        # The front starts on a circle inside the goal's Tol disc, at least a cell wide.
        radius = max(arrival, 1.5 * max(grid.hx, grid.hy))
        # a coarse base may refine as far as the default's finest grid
        if cells >= max(base, GUIDE_CELLS) << REFINEMENTS or _joined(
            grid, parts, start, goal, radius
        ):
            break
        if cells == base and free_part(bounds, room.blocked, start, goal) is None:
            break  # no finer grid joins what the exact free region does not
        cells *= 2
    # No path keeps more clearance than its start has, or than a point within Tol of the goal.
    # Clearances count from the robot's disc (radius 0: a point).
    reach = min(room.clearance(start), room.clearance(goal) + tolerance) - robot_radius
    if robot_radius > 0:
        clearance = np.maximum(clearance - robot_radius, 0.0)
    phi = np.ma.MaskedArray(
        np.hypot(grid.gx - goal[0], grid.gy - goal[1]) - radius, mask=~grid.free
    )
    # A margin above the reach would lengthen the route and could not raise d_min.
    top = min(d2_bounds[1], max(d2_bounds[0], reach / MARGIN_PER_D2))
    levels = np.geomspace(d2_bounds[0], top, MARGIN_LEVELS)
    # The last step's test reads the distance within a step and Tol of the goal, a cell around.
    near = step + tolerance + 4.0 * (grid.hx + grid.hy)
    walls = pack_edges([shapely.box(*bounds)]).segments
    return Guide(
        (xmin, ymin), (grid.hx, grid.hy), levels, walls, phi, clearance, radius, goal, near
    )


def _joined(grid: Raster, parts, start, goal, front) -> bool:
    """Whether the grid joins the start to the goal: a free node the look-ahead can see from the
    start lies in one connected part (4-neighbour, as the marching spreads) with a node of the
    goal's front circle."""
    cell = max(grid.hx, grid.hy)
    seen = _around(grid, parts, start, (LOOKAHEAD + 1.0) * cell, inclusive=True)
    return np.intersect1d(seen, _around(grid, parts, goal, front, inclusive=False)).size > 0


def _around(grid: Raster, parts, xy, radius, inclusive) -> np.ndarray:
    """The parts of the free nodes within `radius` of `xy` (or closer than it, not `inclusive`)."""
    origin = (grid.gx[0, 0], grid.gy[0, 0])
    window = _window(grid.free.shape, origin, (grid.hx, grid.hy), xy, radius)
    gap = np.hypot(grid.gx[window] - xy[0], grid.gy[window] - xy[1])
    inside = (gap <= radius) if inclusive else (gap < radius)
    return parts[window][inside & grid.free[window]]


def _window(shape, origin, spacing, xy, radius) -> tuple[slice, slice]:
    """The slices `[j, i]` of a grid's nodes that hold every node within `radius` of `xy`."""
    return tuple(
        slice(max(int((c - radius - o) / h) - 1, 0), min(int((c + radius - o) / h) + 2, n))
        for c, o, h, n in zip(xy[::-1], origin[::-1], spacing[::-1], shape, strict=True)
    )


def _marched(solver, phi, *args, **kwargs):
    """`solver(phi, ...)` (skfmm), or phi all masked where no free node lies inside the goal's
    front circle (a goal no grid node reaches, in a passage narrower than the finest cell):
    nothing reaches the goal, so every node is BLOCKED."""
    inside = np.ma.filled(phi < 0, False)
    if not inside.any():
        return np.ma.masked_all(phi.shape)
    return solver(phi, *args, **kwargs)


def _filled(solution, phi) -> np.ndarray:
    """A fast-marching solution as a plain array: negative inside the start circle (so T keeps
    falling towards the goal itself), BLOCKED where the marching did not reach."""
    values = np.ma.filled(np.ma.asarray(solution, dtype=np.float64), BLOCKED)
    inside = np.ma.filled(phi < 0, False)
    values = np.where(inside, np.ma.filled(phi, 0.0), values)
    values[np.ma.getmaskarray(phi)] = BLOCKED
    return np.ascontiguousarray(values)


def _spread(distance: np.ndarray) -> np.ndarray:
    """`distance` with every BLOCKED node given the value of its nearest unblocked node, so that
    bilinear samples near walls stay finite and smooth."""
    blocked = distance >= BLOCKED
    if blocked.all():
        return np.zeros_like(distance)
    rows, cols = distance_transform_edt(blocked, return_distances=False, return_indices=True)
    return np.ascontiguousarray(distance[rows, cols])


@numba.njit(cache=True, inline="always")
def _cell(grid, x, y, x0, y0, hx, hy):
    """The grid cell (column i, row j) that holds (x, y), clamped to the grid, and the point's
    place in it (tx, ty in [0, 1]): what a bilinear sample weighs its four corners by."""
    ny, nx = grid.shape
    fx = min(max((x - x0) / hx, 0.0), nx - 1.0)
    fy = min(max((y - y0) / hy, 0.0), ny - 1.0)
    i = min(int(fx), nx - 2)
    j = min(int(fy), ny - 2)
    return i, j, fx - i, fy - j


@numba.njit(cache=True, inline="always")
def sample(grid, x, y, x0, y0, hx, hy):
    """Bilinear interpolation of `grid` at (x, y), clamped to the grid."""
    i, j, tx, ty = _cell(grid, x, y, x0, y0, hx, hy)
    return _bilinear(grid, i, j, tx, ty)


@numba.njit(cache=True, inline="always")
def _bilinear(grid, i, j, tx, ty):
    return (1.0 - ty) * ((1.0 - tx) * grid[j, i] + tx * grid[j, i + 1]) + ty * (
        (1.0 - tx) * grid[j + 1, i] + tx * grid[j + 1, i + 1]
    )


@numba.njit(cache=True)
def margin_level(value, levels):
    """The level nearest `value` in ratio (the levels are geometric): a path's D2 against the
    guide's `levels`, or equally a margin against its `margins`."""
    best = 0
    for k in range(1, levels.shape[0]):
        if abs(math.log(value / levels[k])) < abs(math.log(value / levels[best])):
            best = k
    return best


@numba.njit(cache=True, inline="always")
def sample_free(grid, x, y, x0, y0, hx, hy):
    """T at (x, y) read from the free corners of its cell: `sample` itself, to the bit, where
    no blocked corner carries weight; else the free corners' bilinear weights renormalised, plus
    the blocked corners' share of the weight times one cell of travel at full speed; BLOCKED
    where no free corner carries weight. `sample` mixes in BLOCKED, so in a passage about a
    cell wide (one row of free nodes between blocked ones) that share, not T, would order the
    look-ahead's samples (docs/model.md, "One-cell aisles")."""
    i, j, tx, ty = _cell(grid, x, y, x0, y0, hx, hy)
    free = 0.0
    total = 0.0
    clean = True
    for dj in range(2):
        for di in range(2):
            w = (tx if di else 1.0 - tx) * (ty if dj else 1.0 - ty)
            t = grid[j + dj, i + di]
            if w > 0.0 and t < BLOCKED:
                free += w
                total += w * t
            elif w > 0.0:
                clean = False
    if clean:  # `sample` itself, to the bit
        return _bilinear(grid, i, j, tx, ty)
    if free == 0.0:
        return BLOCKED
    return total / free + (1.0 - free) * max(hx, hy)


@numba.njit(cache=True, error_model="numpy")
def guide_direction(x, y, time, x0, y0, hx, hy):
    """Unit direction to the least T (`sample_free`) on the look-ahead circle around (x, y),
    refined between the two sampled neighbours by a parabola; (0, 0) when every sample is
    blocked."""
    radius = LOOKAHEAD * max(hx, hy)
    best = 0
    best_t = math.inf
    for k in range(DIRECTIONS):
        px, py = x + radius * _CIRCLE[k, 0], y + radius * _CIRCLE[k, 1]
        t = sample_free(time, px, py, x0, y0, hx, hy)
        if t < best_t:
            best_t = t
            best = k
    if best_t >= BLOCKED:
        return 0.0, 0.0
    left = _CIRCLE[(best - 1) % DIRECTIONS]
    right = _CIRCLE[(best + 1) % DIRECTIONS]
    tl = sample_free(time, x + radius * left[0], y + radius * left[1], x0, y0, hx, hy)
    tr = sample_free(time, x + radius * right[0], y + radius * right[1], x0, y0, hx, hy)
    a = 2.0 * math.pi * best / DIRECTIONS
    curvature = tl - 2.0 * best_t + tr
    if curvature > 0.0 and tl < BLOCKED and tr < BLOCKED:
        a += math.pi / DIRECTIONS * (tl - tr) / curvature  # the parabola's vertex, ≤ half a sample
    return math.cos(a), math.sin(a)


@numba.njit(cache=True, error_model="numpy")
def guided_repulsion_at(x, y, repulse, d1, d2, seg, walls, grid, near):
    """The paper's edge integrals, `repulse` = k2·Q_o, over every obstacle edge and wall whose own
    distance lies in (D1, D2]. Obstacle edges are read through `grid` (the scenario's
    navopt.geometry.spatial index of `seg`), only those near the point; `near` is scratch room for
    every
    edge's index."""
    ex = 0.0
    ey = 0.0
    d1sq = d1 * d1
    d2sq = d2 * d2
    for s in range(edges_near(grid, x, y, d2, near)):
        j = near[s]
        dsq = point_edge_dist_sq(x, y, seg, j)
        if d1sq < dsq <= d2sq:
            fx, fy = edge_integral(x, y, seg, j, d1sq)
            ex += fx
            ey += fy
    for j in range(walls.shape[0]):
        dsq = point_edge_dist_sq(x, y, walls, j)
        if d1sq < dsq <= d2sq:
            fx, fy = edge_integral(x, y, walls, j, d1sq)
            ex += fx
            ey += fy
    return repulse * ex, repulse * ey


@numba.njit(cache=True, error_model="numpy")
def within_cone(vx, vy, gx, gy):
    """The angle of (vx, vy) turned back to at most CONE from the unit guide (gx, gy)."""
    along = vx * gx + vy * gy
    across = gx * vy - gy * vx
    if along == 0.0 and across == 0.0:
        return math.atan2(gy, gx)
    if along > 0.0 and abs(across) <= along * math.tan(CONE):
        return math.atan2(vy, vx)
    turn = CONE if across >= 0.0 else -CONE
    return math.atan2(gy, gx) + turn


class Inputs(NamedTuple):
    """What the guided kernels read of a scenario and its guide (built by `inputs`). The levels
    come as D2 values, so the kernel holds no module constant whose change numba's cache would
    not see. The scenario's edge grid (`EdgeGrid.arrays`) travels beside it: numba cannot hand a
    tuple nested in a named tuple to a parallel loop."""

    start: np.ndarray  # (2,)
    goal: np.ndarray  # (2,)
    tol: float
    max_steps: int
    seg: np.ndarray  # navopt.geometry.workspace.Edges.segments
    times: np.ndarray  # Guide.times
    levels: np.ndarray  # Guide.levels
    distance: np.ndarray  # Guide.distance
    x0: float  # Guide.origin and Guide.spacing
    y0: float
    hx: float
    hy: float
    walls: np.ndarray  # Guide.walls


def inputs(scenario, X, whole: bool = False) -> Inputs:
    """The kernels' inputs for the rows of X: the levels of T they follow, and the distance near
    the goal only, or (`whole`) the whole of both."""
    guide = scenario.precomputed
    times, levels = (guide.times, guide.levels) if whole else guide.times_for(X[:, D2])
    return Inputs(
        np.asarray(scenario.start, dtype=np.float64),
        np.asarray(scenario.goal, dtype=np.float64),
        float(scenario.tolerance),
        int(scenario.max_steps),
        scenario.edges.segments,
        times,
        levels,
        guide.distance if whole else guide.near_goal,
        *guide.origin,
        *guide.spacing,
        guide.walls,
    )


@numba.njit(cache=True, error_model="numpy")
def read_unknown(points, steps, X, s):
    """Whether each path's last-step test (in `heading`) read a node of `s.distance` that is
    UNKNOWN (beyond Guide.near_goal's band): only then could the whole distance have changed it."""
    out = np.zeros(points.shape[0], dtype=np.bool_)
    ny, nx = s.distance.shape
    for r in range(points.shape[0]):
        reach = X[r, STEP] + s.tol
        for k in range(steps[r]):
            x, y = points[r, k, 0], points[r, k, 1]
            if math.hypot(x - s.goal[0], y - s.goal[1]) >= reach:
                continue
            i = min(int(min(max((x - s.x0) / s.hx, 0.0), nx - 1.0)), nx - 2)
            j = min(int(min(max((y - s.y0) / s.hy, 0.0), ny - 1.0)), ny - 2)
            if max(s.distance[j, i], s.distance[j, i + 1], s.distance[j + 1, i],
                   s.distance[j + 1, i + 1]) >= UNKNOWN:  # fmt: skip
                out[r] = True
                break
    return out


@numba.njit(cache=True, error_model="numpy")
def heading(x, y, dgx, dgy, gap, p, s, grid, time, near):
    """(α, guided) at (x, y), with (dgx, dgy, gap) its offset to the goal and `time` the guide's
    level for p's D2: the direction of E = k1·Q_G·g + R kept within CONE of the guide g, and
    whether it was (the dead band applies to it); or, within a step of the goal and in its line
    of sight (its geodesic distance is the straight one), straight at it, since with S_w ≤ 2·Tol
    that step lands within Tol, where a step turned by the repulsion could circle the goal for
    ever. `near` is guided_repulsion_at's scratch."""
    step = p[STEP]
    if gap < step + s.tol and sample(s.distance, x, y, s.x0, s.y0, s.hx, s.hy) < gap + 2.0 * (
        s.hx + s.hy
    ):
        return math.atan2(dgy, dgx), False
    ux, uy = guide_direction(x, y, time, s.x0, s.y0, s.hx, s.hy)
    if ux == 0.0 and uy == 0.0:  # off the guide's grid of free space: head for the goal
        ux, uy = dgx / gap, dgy / gap
    attract = p[K1] * p[Q_GOAL]
    rx, ry = guided_repulsion_at(x, y, p[K2] * p[Q_OBS], p[D1], p[D2], s.seg, s.walls, grid, near)
    return within_cone(attract * ux + rx, attract * uy + ry, ux, uy), True


@numba.njit(cache=True, error_model="numpy")
def navigate_into(out, p, s, grid):
    """Fill `out` with the path for parameter row `p` through the scenario `s` (`Inputs`, with
    its edge grid `grid`);
    return (steps, reached, stuck_at): steps of S_w along `heading`. A change of heading smaller
    than DEAD_BAND is not taken: the sampled guide dithers by a fraction of a degree, and eq. 12
    would count every change of turning sense as a reversal."""
    x, y = s.start[0], s.start[1]
    gx, gy = s.goal[0], s.goal[1]
    step = p[STEP]
    time = s.times[margin_level(p[D2], s.levels)]  # the guide whose margin suits this D2
    near = np.empty(s.seg.shape[0], dtype=np.int64)  # guided_repulsion_at's scratch
    before = 0.0
    out[0, 0] = x
    out[0, 1] = y
    k = 0
    stuck_at = -1
    dgx, dgy, gap = goal_offset(x, y, gx, gy)
    reached = gap < s.tol
    while not reached and k < s.max_steps:
        alpha, guided = heading(x, y, dgx, dgy, gap, p, s, grid, time, near)
        if guided and k > 0:
            turn = (alpha - before + math.pi) % (2.0 * math.pi) - math.pi
            if abs(turn) < DEAD_BAND:
                alpha = before
        before = alpha
        x += step * math.cos(alpha)
        y += step * math.sin(alpha)
        k += 1
        out[k, 0] = x
        out[k, 1] = y
        dgx, dgy, gap = goal_offset(x, y, gx, gy)
        reached = gap < s.tol
        if stuck_at < 0 and k >= STUCK_WINDOW and stalled(out, k, step):
            stuck_at = k
    return k, reached, stuck_at


@numba.njit(cache=True, parallel=True, error_model="numpy")
def navigate_many(X, s, grid):
    n = X.shape[0]
    points = np.empty((n, s.max_steps + 1, 2))
    steps = np.empty(n, dtype=np.int64)
    reached = np.empty(n, dtype=np.bool_)
    stuck_at = np.empty(n, dtype=np.int64)
    for k in numba.prange(n):
        steps[k], reached[k], stuck_at[k] = navigate_into(points[k], X[k], s, grid)
    return points, steps, reached, stuck_at


@numba.njit(cache=True, parallel=True, error_model="numpy")
def navigate_queries_many(X, cases, grid):
    """navigate_many of X for each query's inputs in `cases` (a typed list of `Inputs` of one
    map, whose edge grid is `grid`), queries × rows in one parallel loop."""
    m, n = len(cases), X.shape[0]
    points = np.empty((m, n, cases[0].max_steps + 1, 2))
    steps = np.empty((m, n), dtype=np.int64)
    reached = np.empty((m, n), dtype=np.bool_)
    stuck_at = np.empty((m, n), dtype=np.int64)
    for k in numba.prange(m * n):
        q, r = k // n, k % n
        done = navigate_into(points[q, r], X[r], cases[q], grid)
        steps[q, r], reached[q, r], stuck_at[q, r] = done
    return points, steps, reached, stuck_at


@numba.njit(cache=True, error_model="numpy")
def _field_points(points, p, s, grid):
    """The field at each point: the unit step direction `heading` (without the dead band, which
    depends on the heading before) scaled by |k1·Q_G·g + R|, or by k1·Q_G on the last step."""
    out = np.empty_like(points)
    time = s.times[margin_level(p[D2], s.levels)]
    near = np.empty(s.seg.shape[0], dtype=np.int64)
    attract = p[K1] * p[Q_GOAL]
    for k in range(points.shape[0]):
        x, y = points[k, 0], points[k, 1]
        dgx, dgy, gap = goal_offset(x, y, s.goal[0], s.goal[1])
        if gap == 0.0:
            out[k, 0] = 0.0
            out[k, 1] = 0.0
            continue
        alpha, guided = heading(x, y, dgx, dgy, gap, p, s, grid, time, near)
        size = attract
        if guided:
            ux, uy = guide_direction(x, y, time, s.x0, s.y0, s.hx, s.hy)
            if ux == 0.0 and uy == 0.0:
                ux, uy = dgx / gap, dgy / gap
            rx, ry = guided_repulsion_at(
                x, y, p[K2] * p[Q_OBS], p[D1], p[D2], s.seg, s.walls, grid, near
            )
            size = math.hypot(attract * ux + rx, attract * uy + ry)
        out[k, 0] = size * math.cos(alpha)
        out[k, 1] = size * math.sin(alpha)
    return out


class GuidedModel(FieldModel):
    """The guide of fast marching, the paper's repulsion within CONE of it, and eq. 12 read for
    a field that may leave D1 (docs/model.md)."""

    name = "guided"
    walls_count = True  # the walls repel, so they count for clearance too
    # A map-level tuning's guide: on 128 nodes a query takes a tenth of its time on 512, and
    # on most maps the tuned fields reach as many held-out queries; where streets are a few
    # 128-node cells wide they do not, and the tuning doubles the grid (`finer`; docs/model.md).
    query_options = {"cells": 128}

    def finer(self, options):
        cells = 2 * options.get("cells", GUIDE_CELLS)
        return {**options, "cells": cells} if cells <= GUIDE_CELLS else None

    def check_options(self, options):
        """`cells`: the guide's grid nodes along the longer side of the bounds, an integer in
        CELLS_RANGE (GUIDE_CELLS unless set; refined as always where a door needs it). What is
        set is kept, so a scenario that says 512 keeps it when a tuning would choose less."""
        unknown = sorted(set(options) - {"cells"})
        if unknown:
            raise ValueError(f"unknown option {unknown[0]!r} of model 'guided' (known: cells)")
        cells = options.get("cells", GUIDE_CELLS)
        low, high = CELLS_RANGE
        if isinstance(cells, bool) or not isinstance(cells, int) or not low <= cells <= high:
            raise ValueError(f"cells: must be an integer from {low} to {high}, got {cells!r}")
        return {"cells": cells} if "cells" in options else {}

    def prepare(self, scenario) -> Guide:
        return guide_of(scenario)

    def field(self, scenario, params, points):
        row = params.to_array()
        s = inputs(scenario, row[None], whole=True)
        return _field_points(points, row, s, scenario.edge_grid.arrays)

    def navigate_batch(self, scenario, X, escape):  # no local minima: escape does not apply
        s = inputs(scenario, X)
        return _checked(scenario, X, s, _navigate(scenario, X, s))

    def navigate_queries(self, cases, X, escape):
        if len(X) < PARALLEL_ROWS:  # small populations: a serial batch per query is faster
            return super().navigate_queries(cases, X, escape)
        out = []
        for chunk in query_chunks(cases, X):
            some = cases[chunk]
            lazy = numba.typed.List([inputs(case, X) for case in some])
            batch = split_queries(*navigate_queries_many(X, lazy, some[0].edge_grid.arrays))
            out += map(_checked, some, [X] * len(some), lazy, batch)
        return out

    def navigate_one(self, scenario, row, escape):
        points, steps, reached, stuck_at = self.navigate_batch(scenario, row[None], escape)
        return points[0, : steps[0] + 1].copy(), int(steps[0]), bool(reached[0]), int(stuck_at[0])

    def fitness_terms(self, scenario, X, paths, metrics):
        """The paper's terms with two departures: an unfinished path's f1 grows by the geodesic
        distance it has left, so that failures still point to the goal and a population of
        failures can improve; and f4 credits D1 only as far as the path keeps it, 1 / min(D1,
        max(d_min, D_MIN_FLOOR)), since the guide may carry a path inside D1."""
        terms = super().fitness_terms(scenario, X, paths, metrics)
        short = ~paths.reached  # the whole distance is solved only for a path that needs it
        if short.any():
            terms[short, 0] += scenario.precomputed.remaining(paths.last[short])
        kept = np.maximum(np.asarray(metrics["d_min"], dtype=float), D_MIN_FLOOR)
        terms[:, 3] = 1.0 / np.minimum(X[:, D1], kept)
        return terms


def _checked(scenario, X, s, paths):
    """`paths` navigated on inputs `s`, or, if a last-step test read beyond the band of
    Guide.near_goal, the paths navigated again on the whole distance."""
    whole = scenario.precomputed.solved.get("distance")
    if s.distance is not whole and read_unknown(paths[0], paths[1], X, s).any():
        return _navigate(scenario, X, inputs(scenario, X, whole=True))
    return paths


def _navigate(scenario, X, s):
    grid = scenario.edge_grid.arrays
    if len(X) < PARALLEL_ROWS:
        return row_by_row(navigate_into, scenario, X, s, grid)
    return navigate_many(X, s, grid)


MODEL = GuidedModel()
