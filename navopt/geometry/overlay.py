"""Unions of many polygons without the overlay of everything with everything, where the
polygons are already disjoint (a grid map's cell groups, scattered obstacles): GEOS's union of
12,000 disjoint polygons takes 10-30 s, the test that they are disjoint a fraction of a second."""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry


def disjoint(polygons) -> bool:
    """Whether no two of the polygons intersect (touching counts as intersecting)."""
    polygons = np.asarray(polygons, dtype=object)
    left, right = shapely.STRtree(polygons).query(polygons, predicate="intersects")
    return bool(np.all(left == right))


def union(polygons) -> BaseGeometry:
    """shapely.union_all of the polygons; where they are disjoint, simply their MultiPolygon."""
    polygons = np.asarray(polygons, dtype=object)
    if len(polygons) and disjoint(polygons):
        return shapely.multipolygons(polygons)
    return shapely.union_all(polygons)


def area_outside(box: BaseGeometry, polygons) -> float:
    """The area of `box` not covered by the polygons."""
    polygons = np.asarray(polygons, dtype=object)
    if len(polygons) and disjoint(polygons):
        return float(box.area - shapely.area(shapely.intersection(polygons, box)).sum())
    return float(box.difference(shapely.union_all(polygons)).area)
