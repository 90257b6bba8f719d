"""What the fitted settings of an imported map are measured from: whether start and goal are
connected, the bottleneck of the best route between them, and that route's length.

Connection is decided exactly, on the free region (the bounds minus the obstacles). The other
two are measured on a raster of RASTER pixels along the map's longer side, so that a map of
thousands of edges costs a fraction of a second: a pixel is free if its centre is more than
half a pixel from the obstacles (so that a wall thinner than a pixel still blocks a row of
them), then the clearance of every free pixel (a Euclidean distance transform, walls
included), then

- the bottleneck c: the largest clearance at which the pixels that keep at least c form one
  connected part coming within c of both start and goal (bisection) — the half-width of the
  narrowest passage the best route must take, to about a pixel. Where that is under
  EXACT_PIXELS pixels (a warehouse's one-cell aisles are 1.6 pixels wide on a 321-cell map), a
  pixel is too coarse to tell: c is measured again on the exact free region (the bounds shrunk
  and the obstacles buffered by c, bisection), then snapped to the half-distance of the two
  edges (or edge and wall) that close the passage, so that an aisle of width 1 measures 0.5;
- the shortest route: the geodesic distance from the goal at the start, by fast marching
  (scikit-fmm), to a few pixels, over the pixels the robot's disc fits in (`robot_radius`);
  where a passage is too narrow for the raster, navopt.geometry.optimum's exact shortest path
  instead. On a grid map of more than EXACT_EDGES edges, where that takes minutes (a 1024² noise
  map's 881,020 edges had not finished after ten), a raster of two pixels a cell (at most FINEST
  along the longer side) first: there every wall and passage of a cell is one on the raster
  too. Such a map's bottleneck is the raster's (its exact re-measure would buffer every edge).

The bottleneck is the centre's; the importer takes the disc's off it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
import skfmm
from scipy.ndimage import label

from navopt.geometry.optimum import (
    NoPathError,
    TooCostly,
    free_part,
    free_region,
    grown,
    optimal_length,
)
from navopt.geometry.overlay import union
from navopt.geometry.raster import Raster
from navopt.geometry.workspace import AX, AY, BX, BY
from navopt.scenario import Scenario

RASTER = 512  # pixels along the longer side of the bounds
EXACT_EDGES = 20_000  # above this, finer rasters before the exact shortest path
FINEST = 4096  # pixels along the longer side: the cell limit's side, 16 M pixels
BISECTIONS = 12
EXACT_PIXELS = 3  # a bottleneck under this many pixels is measured again on the exact region
EXACT_BISECTIONS = 8


@dataclass(frozen=True)
class Measures:
    bottleneck: float  # half-width of the narrowest passage on the best route
    shortest: float  # length of the shortest route from start to goal (inf: the disc is stuck)


def measure(scenario: Scenario, cell: float | None = None) -> Measures:
    """Raises NoPathError if the goal cannot be reached from the start. `cell` is a grid map's
    cell side, for the finer raster of a large map."""
    blocked, region = _region(scenario)
    pixels = Raster.pixels(scenario.bounds, RASTER, region, blocked)
    gx, gy, hx, hy = pixels.gx, pixels.gy, pixels.hx, pixels.hy
    clearance = np.maximum(pixels.clearance() - 0.5 * max(hx, hy), 0.0)  # centres to walls
    start, goal = (
        _pixel(p, scenario.bounds, hx, hy, clearance.shape) for p in (scenario.start, scenario.goal)
    )
    # a passage narrower than a pixel leaves no clearance to measure: call it a quarter pixel
    bottleneck = max(_widest(clearance, start, goal, max(hx, hy)), 0.25 * min(hx, hy))
    large = bool(cell) and scenario.edges.count > EXACT_EDGES
    if bottleneck < EXACT_PIXELS * max(hx, hy) and not large:
        bottleneck = _exact_widest(scenario, blocked, bottleneck, bottleneck + 2 * max(hx, hy))
    if not bottleneck > scenario.robot_radius:
        return Measures(bottleneck, math.inf)  # the robot's disc cannot pass: no route
    fits = pixels.free if scenario.robot_radius == 0 else clearance >= scenario.robot_radius
    shortest = _geodesic(fits, gx, gy, scenario.goal, start, max(hx, hy))
    if not math.isfinite(shortest) and large and scenario.robot_radius == 0:
        shortest = _finer_geodesic(scenario, region, cell)
    if not math.isfinite(shortest):
        shortest = optimal_length(scenario)
    return Measures(bottleneck, shortest)


def _region(scenario: Scenario):
    """The obstacles' union, and the part of the free region that holds the start; NoPathError
    if the goal is elsewhere."""
    blocked = union(scenario.obstacles)
    part = free_part(scenario.bounds, blocked, scenario.start, scenario.goal)
    if part is None:
        raise NoPathError(f"goal {scenario.goal} cannot be reached from start {scenario.start}")
    shapely.prepare(part)
    return blocked, part


def _exact_widest(scenario: Scenario, blocked, guess: float, high: float) -> float:
    """The bottleneck on the exact free region, searched below `high` (the raster's `guess` plus
    its error): the largest c at which a part of the bounds shrunk by c, less the obstacles
    buffered by c, comes within c of both start and goal. Connection is lost where two edges'
    buffers meet, at half their distance: the bisection's last interval is snapped to the least
    such half-distance in it. The buffers are the reference's (optimum.grown: Willow Garage's
    walls at 0.2 m 1.0 s against GEOS's 1.3 s, its `measure` 16 -> 12 s, ad hoc); where one
    is over its limit (a spiky map, optimum.TooCostly), the raster's `guess` stands."""
    xmin, ymin, xmax, ymax = scenario.bounds
    ends = shapely.points([scenario.start, scenario.goal])

    def joined(c: float) -> bool:
        if 2 * c >= min(xmax - xmin, ymax - ymin):
            return False
        room = shapely.box(xmin + c, ymin + c, xmax - c, ymax - c)
        parts = shapely.get_parts(free_region(room, grown(blocked, c)))
        near = shapely.distance(parts[:, None], ends[None, :]) <= c
        return bool(near.all(axis=1).any())

    try:
        if joined(high):
            return high
        low = guess if joined(guess) else 0.0
        for _ in range(EXACT_BISECTIONS):
            c = 0.5 * (low + high)
            low, high = (c, high) if joined(c) else (low, c)
    except TooCostly:
        return guess
    closing = _half_gaps(scenario, low, high)
    return float(closing.min()) if len(closing) else low


def _half_gaps(scenario: Scenario, low: float, high: float) -> np.ndarray:
    """Half the distances in [low, high] between two obstacle edges, or an edge and a wall."""
    seg = scenario.edges.segments
    frame = shapely.get_coordinates(shapely.box(*scenario.bounds).exterior)
    ends = np.concatenate(
        [
            np.stack([seg[:, [AX, AY]], seg[:, [BX, BY]]], axis=1),
            np.stack([frame[:-1], frame[1:]], axis=1),
        ]
    )
    lines = shapely.linestrings(ends)
    i, j = shapely.STRtree(lines).query(lines, predicate="dwithin", distance=2 * high)
    half = shapely.distance(lines[i[i < j]], lines[j[i < j]]) / 2
    return half[(half >= low) & (half <= high)]


def _finer_geodesic(scenario: Scenario, region, cell: float) -> float:
    """The route's length on a raster of pixels half a cell wide (at most FINEST along the
    longer side): every cell then holds a pixel centre, so a wall or a passage one cell wide is
    one on the raster too. Coarser rasters can both close a passage and step over a wall."""
    xmin, ymin, xmax, ymax = scenario.bounds
    pixels = min(FINEST, math.ceil(2 * max(xmax - xmin, ymax - ymin) / cell))
    if pixels <= RASTER:
        return math.inf
    fine = Raster.pixels(scenario.bounds, pixels, region)
    start = _pixel(scenario.start, scenario.bounds, fine.hx, fine.hy, fine.free.shape)
    return _geodesic(fine.free, fine.gx, fine.gy, scenario.goal, start, max(fine.hx, fine.hy))


def _pixel(xy, bounds, hx, hy, shape) -> tuple[int, int]:
    row = min(int((xy[1] - bounds[1]) // hy), shape[0] - 1)
    return row, min(int((xy[0] - bounds[0]) // hx), shape[1] - 1)


def _widest(clearance: np.ndarray, start, goal, pixel: float) -> float:
    low, high = 0.0, float(clearance.max())
    for _ in range(BISECTIONS):
        c = 0.5 * (low + high)
        parts, _ = label(clearance >= c)
        near_start = _labels_near(parts, start, c + pixel, pixel)
        near_goal = _labels_near(parts, goal, c + pixel, pixel)
        low, high = (c, high) if np.intersect1d(near_start, near_goal).size else (low, c)
    return low if low > 0 else high


def _labels_near(parts: np.ndarray, at: tuple[int, int], radius: float, pixel: float):
    """The labelled parts with a pixel within `radius` of pixel `at`."""
    r = math.ceil(radius / pixel)
    j, i = at
    window = parts[max(0, j - r) : j + r + 1, max(0, i - r) : i + r + 1]
    dj, di = np.ogrid[max(0, j - r) - j : min(parts.shape[0], j + r + 1) - j,
                      max(0, i - r) - i : min(parts.shape[1], i + r + 1) - i]  # fmt: skip
    found = window[(dj * dj + di * di) * pixel * pixel <= radius * radius]
    return np.unique(found[found > 0])


def _geodesic(inside: np.ndarray, gx, gy, goal, start, pixel: float) -> float:
    """Geodesic distance from the goal to the start pixel; inf if the raster cannot tell."""
    radius = 1.5 * pixel
    phi = np.ma.MaskedArray(np.hypot(gx - goal[0], gy - goal[1]) - radius, mask=~inside)
    if not (phi < 0).any() or np.ma.is_masked(phi[start]):
        return math.inf
    try:
        distance = skfmm.distance(phi, dx=(gy[1, 0] - gy[0, 0], gx[0, 1] - gx[0, 0]))
    except ValueError:  # no zero contour in the unmasked part
        return math.inf
    value = np.ma.filled(distance, np.inf)[start]
    return float(value + radius) if np.isfinite(value) else math.inf
