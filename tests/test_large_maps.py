"""Large grid maps: what makes them import in bounded time (docs/import.md, "Limits, and what size
of map imports in what time"), and the limits above that."""

from __future__ import annotations

import time

import numpy as np
import pytest

from navopt import limits
from navopt.geometry.optimum import optimal_length
from navopt.importers import fitting
from navopt.importers import import_map as import_map_file
from navopt.importers.base import MapError
from navopt.importers.grid import grid_shapes, outline_edges

SIDE = 40


def serpentine() -> np.ndarray:
    """Walls three cells thick across a SIDE × SIDE grid, each with a gap one cell wide at
    alternate ends (columns 37 and 2, between the pixel centres of a 16-pixel raster, which
    then closes them): the route zigzags through passages one cell wide."""
    blocked = np.zeros((SIDE, SIDE), dtype=bool)
    for k, row in enumerate(range(3, SIDE - 3, 7)):
        blocked[row : row + 3, :] = True
        blocked[row : row + 3, 37 if k % 2 == 0 else 2] = False
    return blocked


def write_map(path, blocked) -> None:
    rows = ["".join("@" if b else "." for b in line) for line in blocked]
    header = f"type octile\nheight {blocked.shape[0]}\nwidth {blocked.shape[1]}\nmap\n"
    path.write_text(header + "\n".join(rows) + "\n", encoding="ascii")


def test_a_raster_too_coarse_for_the_passages_is_refined_on_a_large_map(tmp_path, monkeypatch):
    """With 16 pixels along 40 cells no one-cell gap is open on the raster; a grid map over
    EXACT_EDGES is measured on a raster of two pixels a cell before the exact shortest path
    is tried (on 881,020 edges that took more than ten minutes), and the route it measures is
    the one of the default raster (25 pixels a cell on this map) to a few percent."""
    path = tmp_path / "serpentine.map"
    write_map(path, serpentine())
    start, goal = (0.5, -0.5), (SIDE - 0.5, -(SIDE - 0.5))
    fine = import_map_file(path, start, goal)  # 512 pixels: every gap open
    monkeypatch.setattr(fitting, "RASTER", 16)
    monkeypatch.setattr(fitting, "EXACT_EDGES", 0)  # every map counts as large

    def refused(*_):
        raise AssertionError("the exact shortest path was computed")

    monkeypatch.setattr(fitting, "optimal_length", refused)
    refined = import_map_file(path, start, goal)
    route = float(refined["description"].split("shortest path ")[1].rstrip("."))
    expected = float(fine["description"].split("shortest path ")[1].rstrip("."))
    assert abs(route - expected) < 0.05 * expected
    assert refined["obstacles"] == fine["obstacles"]


def test_without_a_finer_raster_that_resolves_them_the_exact_path_is_taken(tmp_path, monkeypatch):
    """FINEST no finer than RASTER: the exact shortest path, as on a small map; the gaps are
    closed at 16 pixels, the premise of the test above."""
    path = tmp_path / "serpentine.map"
    write_map(path, serpentine())
    start, goal = (0.5, -0.5), (SIDE - 0.5, -(SIDE - 0.5))
    monkeypatch.setattr(fitting, "RASTER", 16)
    monkeypatch.setattr(fitting, "EXACT_EDGES", 0)
    monkeypatch.setattr(fitting, "FINEST", 16)
    calls = []
    monkeypatch.setattr(fitting, "optimal_length", lambda sc: calls.append(1) or optimal_length(sc))
    import_map_file(path, start, goal)
    assert calls == [1]


def test_a_grid_over_the_default_edge_limit_is_refused_in_seconds():
    """A 2048² noise map's outline (about 3.5 M edges) is over the default limit, which a 1024²
    one (881,020) is under: refused from the count on the raster, before any polygon."""
    assert limits.EDGES.default == 1_000_000
    under = np.random.default_rng(0).random((1024, 1024)) < 0.3
    assert outline_edges(under) < limits.EDGES.default
    blocked = np.random.default_rng(0).random((2048, 2048)) < 0.3
    begin = time.perf_counter()
    refusal = r"noise\.map: outline: 3,5\d\d,\d{3} edges, over the limit of 1,000,000 \(raise "
    with pytest.raises(MapError, match=refusal + r"with NAVOPT_MAX_EDGES=N\)"):
        grid_shapes(blocked, (1.0, 0.0, 0.0, 1.0, 0.0, 0.0), "noise.map")
    assert time.perf_counter() - begin < 10
