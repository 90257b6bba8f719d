"""What every map reader shares: the user-error type, the shapes a reader returns, and the repair
of rings that real exports break (self-touching, duplicated points, slivers)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

# Parts (and holes) smaller than this fraction of the map's area are slivers of the repair.
SLIVER = 1e-9
# Vertices are snapped to a power-of-ten grid near this fraction of the map's size, so that
# transform round-off (SVG px to user units, a ROS map's yaw) gives 10.0, not 10.000000000000002.
PRECISION = 1e-10

# limits: docs/import.md
MAX_COORDINATE = 1e9  # |x|, |y| of any vertex, stroke width and extent, in workspace units


class MapError(ValueError):
    """A map file that cannot be imported; the message names the file and what is wrong."""


@dataclass(frozen=True)
class MapShapes:
    """A reader's output in workspace units: the raw obstacle shapes (maybe invalid), the
    map's extent (xmin, ymin, xmax, ymax), and notes for the import summary (what was
    projected, made into walls or skipped)."""

    shapes: list[BaseGeometry]
    bounds: tuple[float, float, float, float]
    notes: tuple[str, ...] = ()


def read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise MapError(f"{path}: cannot read file: {exc.strerror or exc}") from None


def read_text(path: Path) -> str:
    try:
        return read_bytes(path).decode("utf-8")
    except UnicodeDecodeError:
        raise MapError(f"{path}: not a UTF-8 text file") from None


def clean_polygons(shapes: list[BaseGeometry], bounds) -> list[Polygon]:
    """Valid, disjoint polygons covering the shapes: each repaired with make_valid (keeping its
    area), all merged and snapped to the PRECISION grid, collinear and repeated vertices removed
    (a vertex goes only if it lies exactly on the line through its neighbours), slivers and
    sliver holes dropped."""
    xmin, ymin, xmax, ymax = bounds
    sliver = SLIVER * (xmax - xmin) * (ymax - ymin)
    grid = 10.0 ** math.floor(math.log10(PRECISION * max(xmax - xmin, ymax - ymin)))
    areas = [part for shape in shapes for part in _polygonal(shapely.make_valid(shape))]
    merged = shapely.set_precision(shapely.union_all(areas), grid) if areas else Polygon()
    out = []
    for poly in _polygonal(merged):
        poly = shapely.simplify(poly, 0.0, preserve_topology=True)
        holes = [h for h in poly.interiors if Polygon(h).area > sliver]
        poly = Polygon(poly.exterior, holes)
        if poly.area > sliver:
            out.append(poly)
    return out


def _polygonal(geom: BaseGeometry) -> list[Polygon]:
    """The polygons in a geometry (make_valid may add lines and points where a ring collapses)."""
    if isinstance(geom, Polygon):
        return [] if geom.is_empty else [geom]
    if isinstance(geom, MultiPolygon) or geom.geom_type == "GeometryCollection":
        return [p for part in geom.geoms for p in _polygonal(part)]
    return []
