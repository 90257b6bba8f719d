"""GeoJSON (`.geojson`) and WKT (`.wkt`) maps: every Polygon and MultiPolygon is an obstacle.

GeoJSON coordinates are longitude, latitude (RFC 7946): they are projected to metres in the UTM
zone of the map's centre (pyproj), unless `crs` says otherwise (the option, or the file's
pre-RFC `crs` member naming a projected CRS: planar coordinates, taken as they are). WKT has no
CRS and is planar unless the option says lon/lat. A GeoJSON `bbox` is the extent (projected
too); without one the extent is the shapes' bounding box widened by MARGIN of its larger side
on every side, so the robot can go round the outermost shapes. Any other geometry type is an
error rather than silently dropped, and so is an empty one."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import shapely
from shapely import affinity
from shapely.errors import GEOSException
from shapely.geometry import shape
from shapely.geometry.base import BaseGeometry

from navopt import limits
from navopt.importers.base import MapError, MapShapes, read_text

MARGIN = 0.05
AREAS = ("Polygon", "MultiPolygon")
PLANAR, LONLAT = "planar", "lonlat"  # the two named values of the crs option
WGS84_LONLAT = "OGC:CRS84"  # GeoJSON's CRS: WGS 84, longitude first


def read_geojson(path: Path, resolution: float | None, crs: str | None = None) -> MapShapes:
    data = limits.load_json(path, MapError)
    geometries = _geometries(data)
    _check_vertices(path, sum(_positions(g) for _, g in geometries))
    located = [(where, _area(path, where, g, lambda g: shape(g))) for where, g in geometries]
    bbox = data.get("bbox") if isinstance(data, dict) else None
    if bbox is not None and not (
        isinstance(bbox, list)
        and len(bbox) == 4
        and all(_finite(v) for v in bbox)
        and bbox[0] < bbox[2]
        and bbox[1] < bbox[3]
    ):
        raise MapError(
            f"{path}: bbox: must be [xmin, ymin, xmax, ymax] with xmin < xmax and ymin < ymax, "
            f"got {json.dumps(bbox)[:80]}"
        )
    member = data.get("crs") if isinstance(data, dict) else None
    source = _source(path, crs, member, lonlat=True)
    return _placed(path, located, bbox, resolution, source)


def read_wkt(path: Path, resolution: float | None, crs: str | None = None) -> MapShapes:
    text = read_text(path)
    try:
        geometries = [("the file", shapely.from_wkt(text))]
    except GEOSException:  # or one geometry per line
        lines = [(n, line) for n, line in enumerate(text.splitlines(), 1) if line.strip()]
        geometries = [(f"line {n}", _wkt(path, n, line)) for n, line in lines]
    located = []
    for where, geometry in geometries:
        collection = geometry.geom_type == "GeometryCollection" and not geometry.is_empty
        parts = shapely.get_parts(geometry) if collection else [geometry]
        located += [(where, _area(path, where, part, lambda g: g)) for part in parts]
    return _placed(path, located, None, resolution, _source(path, crs, None, lonlat=False))


def _wkt(path: Path, number: int, line: str) -> BaseGeometry:
    try:
        return shapely.from_wkt(line)
    except GEOSException as exc:
        raise MapError(f"{path}: line {number}: invalid WKT: {exc}") from None


def _geometries(data) -> list[tuple[str, object]]:
    """(where, geometry object) for every geometry of a GeoJSON document."""
    if not isinstance(data, dict):
        return [("top level", data)]
    kind = data.get("type")
    if kind == "FeatureCollection":
        features = data.get("features")
        if not isinstance(features, list):
            return [("features", features)]
        return [(f"features[{i}].geometry", _geometry_of(f)) for i, f in enumerate(features)]
    if kind == "Feature":
        return [("geometry", _geometry_of(data))]
    if kind == "GeometryCollection" and isinstance(data.get("geometries"), list):
        return [(f"geometries[{i}]", g) for i, g in enumerate(data["geometries"])]
    return [("top level", data)]


def _geometry_of(feature):
    return feature.get("geometry") if isinstance(feature, dict) else feature


def _area(path: Path, where: str, geometry, build) -> BaseGeometry:
    if isinstance(geometry, dict):
        kind = geometry.get("type")
    else:
        kind = getattr(geometry, "geom_type", None)
    if kind not in AREAS:
        what = kind or type(geometry).__name__
        raise MapError(f"{path}: {where}: {what} is not a Polygon or MultiPolygon")
    try:
        built = build(geometry)
    except (GEOSException, ValueError, TypeError, KeyError, IndexError) as exc:
        raise MapError(f"{path}: {where}: invalid {kind}: {exc}") from None
    if built.is_empty:
        raise MapError(f"{path}: {where}: empty {kind}")
    return built


def _finite(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _positions(geometry) -> int:
    """The positions a GeoJSON Polygon or MultiPolygon lists, counted before shapely builds it
    (0 for anything malformed, which building then reports)."""
    if not isinstance(geometry, dict):
        return 0
    polygons = geometry.get("coordinates")
    if geometry.get("type") == "Polygon":
        polygons = [polygons]
    if not (geometry.get("type") in AREAS and isinstance(polygons, list)):
        return 0
    return sum(
        len(ring)
        for polygon in polygons
        if isinstance(polygon, list)
        for ring in polygon
        if isinstance(ring, list)
    )


def _check_vertices(path: Path, vertices: int) -> None:
    if vertices > limits.MAP_VERTICES:
        most = limits.MAP_VERTICES
        raise MapError(f"{path}: {vertices} vertices, above the limit of {most}")


def _source(path: Path, option: str | None, member, lonlat: bool):
    """The geographic CRS to project from, or None for planar coordinates: the crs option
    (planar, lonlat, or any CRS pyproj knows), else the GeoJSON `crs` member, else lon/lat
    for GeoJSON and planar for WKT. A projected CRS means planar."""
    if option == PLANAR or (option is None and member is None and not lonlat):
        return None
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    if option is not None:
        field, name = "--crs", WGS84_LONLAT if option == LONLAT else option
    elif member is not None:
        field, name = "crs", _member_name(path, member)
    else:
        field, name = "", WGS84_LONLAT
    try:
        found = CRS.from_user_input(name)
    except CRSError:
        raise MapError(f"{path}: {field}: unknown coordinate reference system {name!r}") from None
    if found.is_projected:
        return None
    if not found.is_geographic:
        raise MapError(f"{path}: {field}: {name!r} is neither geographic nor projected")
    return found


def _member_name(path: Path, member) -> str:
    """The CRS a pre-RFC 7946 `crs` member names: {"type": "name", "properties": {"name": …}}."""
    name = member.get("properties", {}).get("name") if isinstance(member, dict) else None
    if not (isinstance(member, dict) and member.get("type") == "name" and isinstance(name, str)):
        raise MapError(f'{path}: crs: must be {{"type": "name", "properties": {{"name": CRS}}}}')
    return name


def _placed(path: Path, located, bbox, resolution: float | None, source) -> MapShapes:
    """The shapes and extent in workspace units: projected from `source` (if any) to metres,
    then scaled by the resolution."""
    for where, geometry in located:
        if not np.isfinite(shapely.get_coordinates(geometry)).all():
            raise MapError(f"{path}: {where}: a coordinate is not a finite number")
    _check_vertices(path, sum(int(shapely.get_num_coordinates(g)) for _, g in located))
    notes = ()
    if source is not None and (located or bbox is not None):  # nothing to project: no shapes
        located, bbox, notes = _projected(path, located, bbox, source)
    scale = 1.0 if resolution is None else resolution
    shapes = [affinity.scale(g, scale, scale, origin=(0, 0)) for _, g in located]
    if bbox is not None:
        xmin, ymin, xmax, ymax = (float(v) * scale for v in bbox)
    elif shapes:
        xmin, ymin, xmax, ymax = map(float, shapely.total_bounds(shapes))
        pad = MARGIN * max(xmax - xmin, ymax - ymin)
        xmin, ymin, xmax, ymax = xmin - pad, ymin - pad, xmax + pad, ymax + pad
    else:
        xmin, ymin, xmax, ymax = 0.0, 0.0, 1.0, 1.0
    return MapShapes(shapes, (xmin, ymin, xmax, ymax), notes)


def _projected(path: Path, located, bbox, source):
    """Lon/lat shapes and bbox in metres of the UTM zone (WGS 84) of the map's centre."""
    from pyproj import Transformer

    for where, geometry in located:
        lon, lat = shapely.get_coordinates(geometry).T
        outside = (np.abs(lon) > 180) | (np.abs(lat) > 90)
        if outside.any():
            k = int(np.argmax(outside))
            raise MapError(
                f"{path}: {where}: ({lon[k]:g}, {lat[k]:g}) is not a longitude, latitude "
                "(GeoJSON is lon/lat, RFC 7946); for planar coordinates pass --crs planar"
            )
    if bbox is not None:
        west, south, east, north = bbox
    else:
        west, south, east, north = shapely.total_bounds([g for _, g in located])
    if not (abs(west) <= 180 and abs(east) <= 180 and abs(south) <= 90 and abs(north) <= 90):
        raise MapError(f"{path}: bbox: not longitudes and latitudes; for planar pass --crs planar")
    lon, lat = (west + east) / 2, (south + north) / 2
    zone = min(60, int((lon + 180) // 6) + 1)
    epsg = (32600 if lat >= 0 else 32700) + zone
    to_metres = Transformer.from_crs(source, f"EPSG:{epsg}", always_xy=True)

    def transform(xy: np.ndarray) -> np.ndarray:
        return np.column_stack(to_metres.transform(xy[:, 0], xy[:, 1]))

    located = [(where, shapely.transform(g, transform)) for where, g in located]
    if bbox is not None:
        bbox = to_metres.transform_bounds(*bbox, densify_pts=21)
    for where, geometry in located:
        if not np.isfinite(shapely.get_coordinates(geometry)).all():
            raise MapError(f"{path}: {where}: cannot be projected to EPSG:{epsg}")
    hemisphere = "N" if lat >= 0 else "S"
    return located, bbox, (f"projected lon/lat to EPSG:{epsg} (UTM zone {zone}{hemisphere})",)
