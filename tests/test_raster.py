"""navopt.geometry.raster: the guide's nodes near obstacles are found part by part, and that is the
same set the buffer of the whole union gives (the guide's golden values rest on it)."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from navopt.geometry.raster import Raster
from navopt.importers.grid import grid_shapes

BOUNDS = (0.0, -12.0, 12.0, 0.0)


def union_buffer_free(bounds, cells, blocked) -> np.ndarray:
    """The nodes' free mask as it was computed before: one buffer of the whole union."""
    grid = Raster.nodes(bounds, cells, shapely.Polygon())
    buffered = shapely.buffer(blocked, 0.5 * max(grid.hx, grid.hy))
    return grid.free & ~shapely.intersects_xy(buffered, grid.gx, grid.gy)


@settings(max_examples=40, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.floats(0.05, 0.6),
    st.sampled_from([7, 12, 13, 24, 25, 48, 97]),
)
def test_nodes_near_grid_cells_are_those_of_the_union_buffer(seed, density, cells):
    """Grid maps put many node-to-edge distances at exactly the radius, where a part's buffer and
    the union's could disagree if they were not the same set."""
    blocked_cells = np.random.default_rng(seed).random((12, 12)) < density
    shapes = grid_shapes(blocked_cells, (1.0, 0.0, 0.0, 1.0, 0.0, 0.0))
    blocked = shapely.union_all(shapes) if shapes else shapely.Polygon()
    new = Raster.nodes(BOUNDS, cells, blocked).free
    assert np.array_equal(new, union_buffer_free(BOUNDS, cells, blocked))


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0.5, 11.5), st.floats(-11.5, -0.5), st.floats(0.05, 3.0)),
        min_size=1,
        max_size=12,
    ),
    st.sampled_from([9, 32, 61]),
)
def test_nodes_near_overlapping_discs_are_those_of_the_union_buffer(discs, cells):
    """Round parts, overlapping or nearer than a cell to each other, and parts beyond the bounds."""
    blocked = shapely.union_all([shapely.Point(x, y).buffer(r) for x, y, r in discs])
    new = Raster.nodes(BOUNDS, cells, blocked).free
    assert np.array_equal(new, union_buffer_free(BOUNDS, cells, blocked))


def test_nodes_within_half_a_cell_of_a_thin_wall_are_blocked_and_the_next_ones_free():
    """Nodes at x = 0, 1, ..., 10; a wall of width 1e-12 ending at x = 4.5 blocks the nodes at 4
    and 5 (within half a cell, 0.5), not those at 3 and 6 (1.5 away): a wall thinner than a cell
    still blocks a row of nodes."""
    bounds = (0.0, 0.0, 10.0, 10.0)
    wall = shapely.box(4.5 - 1e-12, 2.0, 4.5, 8.0)
    free = Raster.nodes(bounds, 11, wall).free
    assert free[5, [3, 4, 5, 6]].tolist() == [True, False, False, True]
    assert np.array_equal(free, union_buffer_free(bounds, 11, wall))


def test_a_part_too_large_to_buffer_blocks_the_nodes_within_the_radius(monkeypatch):
    """Above _BUFFERED_VERTICES a part is measured, not buffered: its nodes are exactly those
    within half a cell of it, which hold every node its buffer would (GEOS's polygonal buffer
    lies inside the true one), and the rest of the map's parts are buffered as before."""
    from navopt.geometry import raster

    angles = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    radii = np.where(np.arange(400) % 2, 3.0, 4.0)  # a spiky star
    star = shapely.Polygon(
        np.column_stack([6 + radii * np.cos(angles), -6 + radii * np.sin(angles)])
    )
    square = shapely.box(0.5, -1.5, 1.5, -0.5)
    blocked = shapely.union_all([star, square])
    buffered = Raster.nodes(BOUNDS, 61, blocked)
    monkeypatch.setattr(raster, "_BUFFERED_VERTICES", 100)  # the star only
    measured_parts = []
    dwithin = shapely.dwithin
    monkeypatch.setattr(
        shapely, "dwithin", lambda part, *a: measured_parts.append(part) or dwithin(part, *a)
    )
    measured = Raster.nodes(BOUNDS, 61, blocked)
    assert [part.equals(star) for part in measured_parts] == [True]
    near = shapely.dwithin(star, shapely.points(measured.gx, measured.gy), 0.5 * measured.hx)
    assert np.array_equal(~measured.free & ~buffered.free, ~buffered.free)  # a superset
    extra = ~measured.free & buffered.free
    assert np.all(near[extra])  # any more lie within the radius
    box = (measured.gx > 0) & (measured.gx < 2) & (measured.gy > -2) & (measured.gy < 0)
    assert np.array_equal(measured.free[box], buffered.free[box])  # the square as before
