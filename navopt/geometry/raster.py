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
            free &= ~shapely.intersects_xy(shapely.buffer(blocked, 0.5 * max(hx, hy)), gx, gy)
        return cls(gx, gy, hx, hy, free)

    @classmethod
    def pixels(cls, bounds, pixels: int, region) -> Raster:
        """Pixel centres, `pixels` along the bounds' longer side; free where inside `region`
        (a prepared geometry: the free space)."""
        xmin, ymin, xmax, ymax = bounds
        pixel = max(xmax - xmin, ymax - ymin) / pixels
        nx, ny = (max(1, math.ceil(side / pixel)) for side in (xmax - xmin, ymax - ymin))
        hx, hy = (xmax - xmin) / nx, (ymax - ymin) / ny
        gx, gy = np.meshgrid(xmin + hx * (np.arange(nx) + 0.5), ymin + hy * (np.arange(ny) + 0.5))
        return cls(gx, gy, hx, hy, shapely.contains_xy(region, gx, gy))

    def clearance(self) -> np.ndarray:
        """Each sample's distance to the nearest blocked sample or to a frame of blocked samples
        just outside the raster (the walls); 0 at blocked samples."""
        framed = np.zeros((self.free.shape[0] + 2, self.free.shape[1] + 2), dtype=bool)
        framed[1:-1, 1:-1] = self.free
        return distance_transform_edt(framed, sampling=(self.hy, self.hx))[1:-1, 1:-1]
