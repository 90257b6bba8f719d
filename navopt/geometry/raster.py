"""A regular raster over a scenario's bounds, for the two places navopt measures the free space
on a grid: the guided model's guide (fast marching over grid nodes, navopt.models.guided) and an
imported map's fitted settings (bottleneck and route length over pixels,
navopt.importers.fitting). Both lay samples over the bounds, say which are free, and take each
free sample's clearance to the nearest blocked one or wall (a Euclidean distance transform);
they differ only in where the samples sit and what blocks them, so each has its constructor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from scipy.ndimage import distance_transform_edt


@dataclass(frozen=True)
class Raster:
    """Samples at (gx[j, i], gy[j, i]) spaced hx by hy, and which of them are free."""

    gx: np.ndarray
    gy: np.ndarray
    hx: float
    hy: float
    free: np.ndarray

    @classmethod
    def nodes(cls, bounds, cells: int, blocked) -> Raster:
        """`cells` nodes along the bounds' longer side, the outer ones on the walls. The walls'
        nodes are blocked, and so is any node within half a cell of `blocked` (a geometry), so
        that a wall thinner than a cell (a ROS map's one-pixel walls) still blocks a row of nodes
        the marching cannot cross; a gap narrower than about a cell closes."""
        xmin, ymin, xmax, ymax = bounds
        width, height = xmax - xmin, ymax - ymin
        cell = max(width, height) / (cells - 1)
        nx = max(int(round(width / cell)) + 1, 3)
        ny = max(int(round(height / cell)) + 1, 3)
        hx, hy = width / (nx - 1), height / (ny - 1)
        gx, gy = np.meshgrid(xmin + hx * np.arange(nx), ymin + hy * np.arange(ny))
        free = np.ones((ny, nx), dtype=bool)
        free[[0, -1], :] = False
        free[:, [0, -1]] = False
        if not blocked.is_empty:
            free &= ~_near(blocked, 0.5 * max(hx, hy), gx, gy, (hx, hy))
        return cls(gx, gy, hx, hy, free)

    @classmethod
    def pixels(cls, bounds, pixels: int, region, blocked=None) -> Raster:
        """Pixel centres, `pixels` along the bounds' longer side; free where inside `region`
        (a prepared geometry: the free space) and, given `blocked` (a geometry), less than
        half a pixel from it: then a wall thinner than a pixel still blocks a row of pixels
        (as `nodes` does), where centres alone would fall on either side of it. Just less, so
        that a wall along pixel borders (a grid map whose cells are whole pixels) blocks the pixels
        whose centres it holds and no more."""
        xmin, ymin, xmax, ymax = bounds
        pixel = max(xmax - xmin, ymax - ymin) / pixels
        nx, ny = (max(1, math.ceil(side / pixel)) for side in (xmax - xmin, ymax - ymin))
        hx, hy = (xmax - xmin) / nx, (ymax - ymin) / ny
        gx, gy = np.meshgrid(xmin + hx * (np.arange(nx) + 0.5), ymin + hy * (np.arange(ny) + 0.5))
        free = shapely.contains_xy(region, gx, gy)
        if blocked is not None and not blocked.is_empty:
            free &= ~_near(blocked, 0.5 * max(hx, hy) * (1 - 1e-9), gx, gy, (hx, hy))
        return cls(gx, gy, hx, hy, free)

    def clearance(self) -> np.ndarray:
        """Each sample's distance to the nearest blocked sample or to a frame of blocked samples
        just outside the raster (the walls); 0 at blocked samples."""
        framed = np.zeros((self.free.shape[0] + 2, self.free.shape[1] + 2), dtype=bool)
        framed[1:-1, 1:-1] = self.free
        return distance_transform_edt(framed, sampling=(self.hy, self.hx))[1:-1, 1:-1]


def _near(blocked, radius: float, gx: np.ndarray, gy: np.ndarray, spacing) -> np.ndarray:
    """Which nodes of the regular grid (gx, gy) meet `blocked` buffered by `radius`: each part
    buffered on its own and tested on the nodes in its box only. The buffer of the whole union,
    one GEOS call, is the same set (a union's buffer is the union of its parts') but costs far
    more than linear time: 81 s on a 512² noise map's 12,529 parts, where this takes seconds.
    A part of more than _BUFFERED_VERTICES vertices is not buffered (GEOS's buffer of one
    spiky polygon grows with the square of its vertices: 2.3 GB at 36,000): its nodes are
    those within `radius` of it, a few more than its polygonal buffer holds."""
    parts = shapely.get_parts(blocked)
    large = shapely.get_num_coordinates(parts) > _BUFFERED_VERTICES
    shapes = parts.copy()
    shapes[~large] = shapely.buffer(parts[~large], radius)
    shapely.prepare(shapes)
    x0, y0 = gx[0, 0], gy[0, 0]
    (ny, nx), (hx, hy) = gx.shape, spacing
    # Index ranges a node wider on each side than the boxes: the exact test below decides.
    boxes = shapely.bounds(shapes) + np.where(large, radius, 0.0)[:, None] * [-1, -1, 1, 1]
    i0 = np.clip(np.floor((boxes[:, 0] - x0) / hx).astype(np.int64) - 1, 0, nx)
    i1 = np.clip(np.ceil((boxes[:, 2] - x0) / hx).astype(np.int64) + 2, 0, nx)
    j0 = np.clip(np.floor((boxes[:, 1] - y0) / hy).astype(np.int64) - 1, 0, ny)
    j1 = np.clip(np.ceil((boxes[:, 3] - y0) / hy).astype(np.int64) + 2, 0, ny)
    hit = np.zeros(gx.shape, dtype=bool)
    for shape, whole, a, b, c, d in zip(shapes, large, i0, i1, j0, j1, strict=True):
        window = (slice(c, d), slice(a, b))
        if whole:
            nodes = shapely.points(gx[window], gy[window])
            hit[window] |= shapely.dwithin(shape, nodes, radius)
        else:
            hit[window] |= shapely.intersects_xy(shape, gx[window], gy[window])
    return hit


# Vertices of one blocked part above which `_near` measures distances instead of buffering.
_BUFFERED_VERTICES = 20_000
