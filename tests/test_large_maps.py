"""Large grid maps: what makes them import in bounded time (docs/import.md, "Limits, and what size
of map imports in what time"), and the limits above that."""

from __future__ import annotations

import numpy as np

from navopt.geometry.optimum import optimal_length
from navopt.importers import fitting
from navopt.importers import import_map as import_map_file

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
