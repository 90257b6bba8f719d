"""Map importers: a map file in, a scenario dict out that plain `navopt solve` can run.

The reader is chosen by the file's extension (READERS, one module per format). Its shapes are
repaired and merged (base.clean_polygons), start and goal are checked by the scenario loader, and
the task settings are fitted to the map (docs/import.md):

- u, the map's length unit, is the paper's 40 × 40 workspace scaled to the map (its larger side
  / 40) and shrunk to the bottleneck c — the largest clearance a start–goal route can keep from
  obstacles and walls (navopt.importers.fitting) — where passages are narrower, rounded down to
  two significant digits;
- tolerance = u / 2, step in [u / 5, u] (at most 2·tolerance), D1 in [u / 10, min(3u, 0.9·c)]
  (the robot passes a gap only if D1 is below its half-width), D2 in [u / 2, 10u];
- max_steps = 1.5 · (shortest path length) / (least step): even at its least step the robot can
  walk 1.5 times the shortest path;
- eq. 12's weights in units of u: the default weights with w1 (on the length f1) divided by u and
  w3, w4 (on 1/d_min and 1/D1) multiplied by u, so that a map that is the paper's workspace
  scaled by u is scored as the paper's is (rd_back, f2, has no unit);
- the guided model.
"""

from __future__ import annotations

import math
from pathlib import Path

from navopt import models
from navopt.geometry.optimum import NoPathError
from navopt.importers import geo, movingai, ros, svg
from navopt.importers.base import MapError, MapShapes, clean_polygons
from navopt.importers.fitting import measure
from navopt.scenario import DEFAULT_WEIGHTS, Scenario, ScenarioError

__all__ = ["READERS", "MapError", "import_map"]

READERS = {
    ".svg": svg.read,
    ".map": movingai.read,
    ".yaml": ros.read,
    ".yml": ros.read,
    ".geojson": geo.read_geojson,
    ".wkt": geo.read_wkt,
}
PAPER_SIDE = 40.0  # the paper's workspaces are 40 × 40, the default settings' scale
MAX_STEPS_LIMIT = 100_000  # the scenario loader's limit


def import_map(
    path: str | Path,
    start: tuple[float, float],
    goal: tuple[float, float],
    *,
    name: str | None = None,
    tolerance: float | None = None,
    resolution: float | None = None,
) -> dict:
    """The scenario (as `Scenario.to_dict` writes it) for navigating the map at `path` from
    `start` to `goal`, in workspace units. `resolution` overrides the size of one map unit (a
    grid cell, an image pixel, an SVG user unit); `tolerance` overrides the fitted one.
    Raises MapError for a file, start or goal that cannot be used."""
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
    shapes: MapShapes = reader(path, resolution)
    obstacles = clean_polygons(shapes.shapes, shapes.bounds)
    if not obstacles:
        raise MapError(f"{path}: no shapes: the map has no obstacle")
    draft = _checked(
        path,
        Scenario(
            name=name or path.stem,
            bounds=tuple(map(float, shapes.bounds)),
            start=tuple(map(float, start)),
            goal=tuple(map(float, goal)),
            obstacles=tuple(obstacles),
            model=models.FOR_MAPS,
        ).to_dict(),
    )
    try:
        measures = measure(draft)
    except NoPathError:
        raise MapError(f"{path}: goal {goal} cannot be reached from start {start}") from None
    xmin, ymin, xmax, ymax = draft.bounds
    bottleneck, shortest = _two_digits(measures.bottleneck), measures.shortest
    unit = _two_digits(min(max(xmax - xmin, ymax - ymin) / PAPER_SIDE, bottleneck))
    tol = unit / 2 if tolerance is None else tolerance
    data = draft.to_dict()
    data["description"] = (
        f"Imported from {path.name}: {len(obstacles)} obstacles, unit u = {unit:.4g}, "
        f"bottleneck clearance {bottleneck:.4g}, shortest path {shortest:.4g}."
    )
    data["tolerance"] = tol
    step = [min(unit / 5, tol), min(unit, 2 * tol)]
    data["max_steps"] = min(MAX_STEPS_LIMIT, max(50, math.ceil(1.5 * shortest / step[0])))
    data["weights"] = _weights_in(unit)
    data["param_bounds"] = {
        **data["param_bounds"],
        "step": step,
        "d1": [unit / 10, min(3 * unit, 0.9 * bottleneck)],
        "d2": [unit / 2, 10 * unit],
    }
    return _checked(path, data).to_dict()


def _weights_in(unit: float) -> dict[str, float]:
    """The default weights of eq. 12 with lengths measured in `unit`: f1 is a length, f3 and f4
    are inverse lengths, f2 is a count."""
    scale = {"length": 1 / unit, "smoothness": 1.0, "min_distance": unit, "safety_distance": unit}
    return {name: weight * scale[name] for name, weight in DEFAULT_WEIGHTS.items()}


def _two_digits(x: float) -> float:
    """x rounded down to two significant digits (0.99975 → 0.99), for readable settings."""
    magnitude = 10.0 ** (math.floor(math.log10(x)) - 1)
    return math.floor(x / magnitude) * magnitude


def _checked(path: Path, data: dict) -> Scenario:
    """The scenario loader's verdict, as a MapError (start or goal in an obstacle or outside)."""
    try:
        return Scenario.from_dict(data, source=str(path))
    except ScenarioError as exc:
        raise MapError(str(exc)) from None
