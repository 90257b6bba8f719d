"""Map importers: a map file in, a scenario dict out that plain `navopt solve` can run.

The reader is chosen by the file's extension (READERS, one module per format). Its shapes are
repaired and merged (base.clean_polygons), start and goal are checked by the scenario loader, and
the task settings are fitted to the map (docs/import.md):

- u, the map's length unit, is the paper's 40 × 40 workspace scaled to the map (its larger side
  / 40) and shrunk to the bottleneck c — the largest clearance a start–goal route can keep from
  obstacles and walls (navopt.importers.fitting), from the robot's disc of radius R (0 by
  default, `robot_radius`) — where passages are narrower, rounded down to two significant digits;
- tolerance = u / 2, step in [u / 5, u] (at most 2·tolerance), D1 in [R + u / 10,
  R + min(3u, 0.9·c)] (the robot passes a gap only if D1 is below its half-width), D2 in
  [R + u / 2, R + 10u]: the field's ranges count from the centre, so the disc's are shifted by R;
- max_steps = 1.5 · (shortest path length) / (least step): even at its least step the robot can
  walk 1.5 times the shortest path;
- eq. 12's weights in units of u: the default weights with w1 (on the length f1) divided by u and
  w3, w4 (on 1/d_min and 1/D1) multiplied by u, so that a map that is the paper's workspace
  scaled by u is scored as the paper's is (rd_back, f2, has no unit);
- the guided model.

The extent is the reader's (a viewBox, a bbox, the image or grid), widened by `bounds` and
`margin` where starts and goals lie on or beyond the drawing's edge (Bench-MR's polygon
worlds). The reader's notes (what was projected, made into walls, skipped) end the description.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import shapely

from navopt import limits, models
from navopt.geometry.optimum import NoPathError
from navopt.importers import geo, movingai, ros, svg
from navopt.importers.base import MapError, MapShapes, clean_polygons, snap_grid, snapped
from navopt.importers.fitting import measure
from navopt.scenario import (
    DEFAULT_TOLERANCE,
    DEFAULT_WEIGHTS,
    Scenario,
    ScenarioError,
    default_param_bounds,
)

__all__ = ["READERS", "MapError", "import_map"]

READERS = {
    ".svg": svg.read,
    ".map": movingai.read,
    ".yaml": ros.read,
    ".yml": ros.read,
    ".geojson": geo.read_geojson,
    ".wkt": geo.read_wkt,
}
# the options only some readers take, by extension
READER_OPTIONS = {".svg": ("strokes",), ".geojson": ("crs",), ".wkt": ("crs",)}
PAPER_SIDE = 40.0  # the paper's workspaces are 40 × 40, the default settings' scale
MAX_STEPS_LIMIT = 100_000  # the scenario loader's limit

# limits: docs/import.md


def import_map(
    path: str | Path,
    start: tuple[float, float],
    goal: tuple[float, float],
    *,
    name: str | None = None,
    tolerance: float | None = None,
    resolution: float | None = None,
    bounds: tuple[float, float, float, float] | None = None,
    margin: float | None = None,
    strokes: str | None = None,
    crs: str | None = None,
    robot_radius: float = 0.0,
) -> dict:
    """The scenario (as `Scenario.to_dict` writes it) for navigating the map at `path` from
    `start` to `goal`, in workspace units. `resolution` overrides the size of one map unit (a
    grid cell, an image pixel, an SVG user unit); `tolerance` overrides the fitted one.
    `bounds` (x0, y0, x1, y1) replaces the map's extent and `margin` widens it on every side.
    `strokes` ("walls", the default, or "ignore") is for SVG; `crs` ("planar", "lonlat" or a
    CRS pyproj knows) for GeoJSON and WKT. `robot_radius` makes the robot a disc (docs/import.md).
    Raises MapError for a file, option, start or goal
    that cannot be used; the message names the file and the field or option."""
    path = Path(path)
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise MapError(
            f"{path}: unknown map format {path.suffix or '(no extension)'!r} "
            f"(known: {', '.join(READERS)})"
        )
    for option, value in (("resolution", resolution), ("tolerance", tolerance)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise MapError(f"{path}: --{option} must be a positive number, got {value}")
    if not (math.isfinite(robot_radius) and robot_radius >= 0):
        raise MapError(f"{path}: --robot-radius must be a number >= 0, got {robot_radius}")
    given = {k: v for k, v in (("strokes", strokes), ("crs", crs)) if v is not None}
    for option in given.keys() - set(READER_OPTIONS.get(path.suffix.lower(), ())):
        formats = [ext for ext, names in READER_OPTIONS.items() if option in names]
        raise MapError(f"{path}: --{option} applies to {', '.join(formats)} maps only")
    _check_file(path)
    shapes: MapShapes = reader(path, resolution, **given)
    _check_coordinates(path, shapes)
    extent = _extent(path, shapes.bounds, bounds, margin)
    grid = snap_grid(extent)  # the grid of the bounds and of the obstacles
    extent = snapped(extent, grid)
    obstacles = clean_polygons(shapes.shapes, shapes.bounds, path, grid)
    if not obstacles:
        raise MapError(f"{path}: no shapes: the map has no obstacle")
    for key, point in (("start", start), ("goal", goal)):
        x, y = map(float, point)
        if not (extent[0] < x < extent[2] and extent[1] < y < extent[3]):
            raise MapError(
                f"{path}: {key}: ({x:.10g}, {y:.10g}) is not strictly inside the map's extent "
                f"{_rounded(extent)}; widen it with --bounds X0,Y0,X1,Y1 or --margin D"
            )
    gap = math.dist(start, goal)
    if gap == 0:
        raise MapError(f"{path}: --start and --goal: the same point, so nothing to navigate")
    # The draft's tolerance, only to be valid: the robot may not arrive before its first step.
    draft_tolerance = min(DEFAULT_TOLERANCE, gap / 2)
    draft = _checked(
        path,
        Scenario(
            name=name or path.stem,
            bounds=extent,
            start=tuple(map(float, start)),
            goal=tuple(map(float, goal)),
            tolerance=draft_tolerance,
            param_bounds=default_param_bounds(draft_tolerance),
            obstacles=tuple(obstacles),
            model=models.FOR_MAPS,
            robot_radius=float(robot_radius),
        ).to_dict(),
    )
    try:
        measures = measure(draft, cell=shapes.cell)
    except NoPathError:
        raise MapError(f"{path}: goal {goal} cannot be reached from start {start}") from None
    if not measures.bottleneck > robot_radius:
        raise MapError(
            f"{path}: --robot-radius: a disc of radius {robot_radius:g} cannot pass from start "
            f"to goal: the best route's narrowest passage has half-width "
            f"{measures.bottleneck:.4g}"
        )
    xmin, ymin, xmax, ymax = draft.bounds
    bottleneck, shortest = _two_digits(measures.bottleneck - robot_radius), measures.shortest
    unit = _two_digits(min(max(xmax - xmin, ymax - ymin) / PAPER_SIDE, bottleneck))
    tol = unit / 2 if tolerance is None else tolerance
    given = "--tolerance" if tolerance is not None else "the fitted tolerance"
    if gap < tol:  # as the scenario refuses: a path that never moved would score as the optimum
        raise MapError(
            f"{path}: {given} {tol:g} reaches from the goal to the start ({gap:.4g} apart): the "
            f"robot would arrive without a step; give --tolerance below {gap:.4g}, or a start "
            "farther from the goal"
        )
    data = draft.to_dict()
    data["description"] = (
        f"Imported from {path.name}: {len(obstacles)} obstacles, unit u = {unit:.4g}, "
        f"bottleneck clearance {bottleneck:.4g}, shortest path {shortest:.4g}"
        + (f" for a robot of radius {robot_radius:g}." if robot_radius > 0 else ".")
        + "".join(f" {note[0].upper()}{note[1:]}." for note in shapes.notes)
    )
    data["tolerance"] = tol
    step = [min(unit / 5, tol), min(unit, 2 * tol)]
    if 1.5 * shortest > MAX_STEPS_LIMIT * step[1]:  # no step it may take reaches the goal
        least = _two_digits(0.75 * shortest / MAX_STEPS_LIMIT, math.ceil)
        raise MapError(
            f"{path}: {given} {tol:g}: steps of at most {step[1]:g} cannot cover 1.5 times the "
            f"shortest path ({shortest:.4g}) in {MAX_STEPS_LIMIT:,} steps, max_steps' limit; "
            f"give --tolerance {least:g} or more"
        )
    data["max_steps"] = min(MAX_STEPS_LIMIT, max(50, math.ceil(1.5 * shortest / step[0])))
    data["weights"] = _weights_in(unit)
    data["param_bounds"] = {
        **data["param_bounds"],
        "step": step,
        "d1": [robot_radius + unit / 10, robot_radius + min(3 * unit, 0.9 * bottleneck)],
        "d2": [robot_radius + unit / 2, robot_radius + 10 * unit],
    }
    return _checked(path, data).to_dict()


def read_besides(path: str | Path) -> tuple[Path, ...]:
    """The files an import of `path` reads besides it (a ROS map's image): an output must be
    none of them. Raises MapError as the import would for a YAML it cannot read."""
    path = Path(path)
    image = ros.image_of(path) if READERS.get(path.suffix.lower()) is ros.read else None
    return () if image is None else (image,)


def _check_file(path: Path) -> None:
    """A map must be a regular file within limits.FILE_BYTES (a FIFO or a device would hang or
    never end), checked before any reader opens it."""
    os.close(limits.regular_file(path, MapError))


def _check_coordinates(path: Path, shapes: MapShapes) -> None:
    """Refuses coordinates beyond limits.MAP_COORDINATE: GEOS's noding hangs or fails on them.
    Every vertex counts: a polygon's bounds are its shell's, and a hole may lie beyond them."""
    worst = max(abs(v) for v in shapes.bounds)
    if shapes.shapes:
        worst = max(worst, float(np.abs(shapely.get_coordinates(shapes.shapes)).max(initial=0)))
    if not worst <= limits.MAP_COORDINATE:
        raise MapError(
            f"{path}: a coordinate of magnitude {worst:g} (workspace units), "
            f"above the limit of {limits.MAP_COORDINATE:g}"
        )


def _extent(path: Path, drawn, bounds, margin) -> tuple[float, float, float, float]:
    """The drawn extent, or `bounds` in its place, widened by `margin` on every side."""
    extent = tuple(map(float, drawn if bounds is None else bounds))
    if bounds is not None and not (
        len(extent) == 4
        and all(abs(v) <= limits.MAP_COORDINATE for v in extent)
        and extent[0] < extent[2]
        and extent[1] < extent[3]
    ):
        raise MapError(
            f"{path}: --bounds must be X0,Y0,X1,Y1 with X0 < X1, Y0 < Y1 and "
            f"|values| <= {limits.MAP_COORDINATE:g}, got {','.join(f'{v:g}' for v in extent)}"
        )
    if margin is not None:
        if not (0 <= margin <= limits.MAP_COORDINATE):
            raise MapError(f"{path}: --margin must be a number >= 0, got {margin:g}")
        extent = (extent[0] - margin, extent[1] - margin, extent[2] + margin, extent[3] + margin)
    if not (extent[0] < extent[2] and extent[1] < extent[3]):
        raise MapError(
            f"{path}: the map's extent {_rounded(extent)} has no area; "
            "give it with --bounds X0,Y0,X1,Y1 or --margin D"
        )
    side, magnitude = min(extent[2] - extent[0], extent[3] - extent[1]), max(map(abs, extent))
    if not side >= max(limits.SMALLEST, limits.RESOLVABLE * magnitude):  # as a scenario's bounds
        raise MapError(  # refused before GEOS snaps the shapes to a grid finer than round-off
            f"{path}: the map's extent {_rounded(extent)} is too small, a side of {side:.3g} at "
            f"coordinates of {magnitude:.3g}: each side must be at least {limits.SMALLEST:g} and "
            f"{limits.RESOLVABLE:g} of them (scale it with --resolution, or give --bounds)"
        )
    return extent


def _rounded(extent) -> str:
    return "[" + ", ".join(f"{v:.10g}" for v in extent) + "]"


def _weights_in(unit: float) -> dict[str, float]:
    """The default weights of eq. 12 with lengths measured in `unit`: f1 is a length, f3 and f4
    are inverse lengths, f2 is a count."""
    scale = {"length": 1 / unit, "smoothness": 1.0, "min_distance": unit, "safety_distance": unit}
    return {name: weight * scale[name] for name, weight in DEFAULT_WEIGHTS.items()}


def _two_digits(x: float, rounding=math.floor) -> float:
    """x rounded down (or up, with math.ceil) to two significant digits (0.99975 → 0.99), for
    readable settings."""
    magnitude = 10.0 ** (math.floor(math.log10(x)) - 1)
    return rounding(x / magnitude) * magnitude


def _checked(path: Path, data: dict) -> Scenario:
    """The scenario loader's verdict, as a MapError (start or goal in an obstacle or outside)."""
    try:
        return Scenario.from_dict(data, source=str(path))
    except ScenarioError as exc:
        raise MapError(str(exc)) from None
