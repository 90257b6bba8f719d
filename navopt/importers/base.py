"""What every map reader shares: the user-error type, the shapes a reader returns, and the repair
of rings that real exports break (self-touching, duplicated points, slivers)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from navopt import limits
from navopt.geometry.overlay import disjoint

# Parts (and holes) smaller than this fraction of the map's area are slivers of the repair.
SLIVER = 1e-9
# Vertices are snapped to a power-of-ten grid near this fraction of the map's size, so that
# transform round-off (SVG px to user units, a ROS map's yaw) gives 10.0, not 10.000000000000002.
PRECISION = 1e-10
# Up to this many polygons clean_polygons unions them in one overlay (a second at most) even when
# they are disjoint: the overlay's order of the obstacles is the order maps were imported in
# before, and the order of the edges is the order of the field's sums (their last bits).
OVERLAY_PARTS = 2000


class MapError(ValueError):
    """A map file that cannot be imported; the message names the file and what is wrong."""


@dataclass(frozen=True)
class MapShapes:
    """A reader's output in workspace units: the raw obstacle shapes (maybe invalid), the
    map's extent (xmin, ymin, xmax, ymax), and notes for the import summary (what was
    projected, made into walls or skipped), and for a grid map the side of its cells (a raster
    of that pixel size resolves every passage)."""

    shapes: list[BaseGeometry]
    bounds: tuple[float, float, float, float]
    notes: tuple[str, ...] = ()
    cell: float | None = None


def read_bytes(path: Path, limit: limits.Limit = limits.FILE_BYTES) -> bytes:
    """A regular file of at most `limit` bytes (a FIFO or a device is refused unread)."""
    return limits.read_bytes(path, MapError, limit)


def read_text(path: Path, limit: limits.Limit = limits.FILE_BYTES) -> str:
    return limits.read_text(path, MapError, limit)


def snap_grid(bounds) -> float:
    """The power-of-ten grid near PRECISION of the map's size that its vertices are snapped to."""
    xmin, ymin, xmax, ymax = bounds
    return 10.0 ** math.floor(math.log10(PRECISION * max(xmax - xmin, ymax - ymin)))


def snapped(values, grid: float) -> tuple[float, ...]:
    """`values` on the grid as GEOS snaps vertices to it (scaled by a power of ten, rounded half
    up, divided back), so that 604 pixels of 0.05 give 30.2, not 30.200000000000003."""
    if grid >= 1:
        return tuple(math.floor(v / grid + 0.5) * grid for v in values)
    scale = round(1 / grid)  # an exact power of ten
    return tuple(math.floor(v * scale + 0.5) / scale for v in values)


def repaired(shape: BaseGeometry, source: object) -> BaseGeometry:
    """The shape made valid (shapely.make_valid, keeping its area), refused as MapError naming
    `source` where that cuts it into more than limits.REPAIR_PARTS parts: a self-crossing ring
    is cut at every crossing, and make_valid and the union after it grow as the square of the
    parts (a zigzag of 12,000 segments whose closing segment crosses them all: 5,122 parts,
    11 s; of 99,000: past 300 s). The parts are counted first by make_valid's "structure"
    method, 0.07 s there, which cuts at the same crossings."""
    if shapely.is_valid(shape):
        return shape
    parts = len(shapely.get_parts(shapely.make_valid(shape, method="structure")))
    vertices = shapely.get_num_coordinates(shape)
    what = f"a self-crossing shape of {vertices:,} vertices, repaired"
    limits.REPAIR_PARTS.check(parts, source, what, MapError)
    return shapely.make_valid(shape)


def clean_polygons(
    shapes: list[BaseGeometry], bounds, source: object, grid: float | None = None
) -> list[Polygon]:
    """Valid, disjoint polygons covering the shapes: each `repaired` (keeping its
    area), all merged and snapped to `grid` (default: the PRECISION grid of `bounds`, the map's
    own extent), collinear and repeated vertices removed (a vertex goes only if it lies exactly
    on the line through its neighbours), slivers and sliver holes of the map's area dropped:
    of `bounds`, not of a workspace widened round it (--margin 30000 dropped a maze's walls)."""
    xmin, ymin, xmax, ymax = bounds
    sliver = SLIVER * (xmax - xmin) * (ymax - ymin)
    grid = snap_grid(bounds) if grid is None else grid
    areas = [part for shape in shapes for part in _polygonal(repaired(shape, source))]
    out = []
    for poly in _merged(areas, grid):
        poly = shapely.simplify(poly, 0.0, preserve_topology=True)
        holes = [h for h in poly.interiors if Polygon(h).area > sliver]
        poly = Polygon(poly.exterior, holes)
        if poly.area > sliver:
            out.append(poly)
    return out


def _merged(areas: list[Polygon], grid: float) -> list[Polygon]:
    """The union of valid polygons, snapped to `grid`. Past OVERLAY_PARTS polygons that stay
    disjoint once snapped one by one (a noise map's cell groups), the snapped polygons
    themselves, in their order: the same shapes without the overlay."""
    if not areas:
        return []
    if len(areas) > OVERLAY_PARTS:
        snapped = shapely.set_precision(np.array(areas, dtype=object), grid)
        if disjoint(snapped):
            return [p for part in snapped for p in _polygonal(part)]
    return _polygonal(shapely.set_precision(shapely.union_all(areas), grid))


def _polygonal(geom: BaseGeometry) -> list[Polygon]:
    """The polygons in a geometry (make_valid may add lines and points where a ring collapses)."""
    if isinstance(geom, Polygon):
        return [] if geom.is_empty else [geom]
    if isinstance(geom, MultiPolygon) or geom.geom_type == "GeometryCollection":
        return [p for part in geom.geoms for p in _polygonal(part)]
    return []
