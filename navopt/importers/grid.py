"""Blocked grid cells to polygons, exactly: cell (col, row) is the unit square
[col, col+1] × [−row−1, −row] (row 0 at the top, as in the file). Runs of blocked cells in a row
become one box, shapely unions the boxes in integer cell coordinates, collinear vertices are
dropped (exact there), and only then is the result mapped to workspace units. The outline follows
the cell borders, so no path can cut a blocked cell.

Two blocked cells that meet only at a corner (a diagonal wall, the free cells on the other
diagonal) would leave a passage of zero width there, which grid planners do not allow (no
corner cutting) and a robot cannot take, but a shortest-path reference could. A small square
(PINCH on each side of the corner, turned 45°) joins them; it takes at most PINCH² of the
area of each free cell beside it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import shapely
from scipy.ndimage import label
from shapely import affinity
from shapely.geometry.base import BaseGeometry

from navopt import limits
from navopt.importers.base import OVERLAY_PARTS, MapError

PINCH = 1 / 64  # cell units; a binary fraction, so the joints' vertices are exact
EIGHT_NEIGHBOURS = np.ones((3, 3), dtype=bool)  # cells joined by a side or, with a joint, a corner


def scaled_matrix(
    path: Path, linear: tuple[float, ...], offset: tuple[float, float], size, option: str
) -> tuple[float, ...]:
    """The affine matrix (a, b, d, e, xoff, yoff) of shapely.affinity.affine_transform mapping
    cell units of a `size` = (cols, rows) grid, refused (naming `option`) if a corner of the map
    lies beyond ±limits.COORDINATE or a cell is too small to be told from its neighbours there."""
    a, b, d, e = linear
    cols, rows = size
    xs = [offset[0] + a * i + b * -j for i in (0, cols) for j in (0, rows)]
    ys = [offset[1] + d * i + e * -j for i in (0, cols) for j in (0, rows)]
    magnitude = max(map(abs, xs + ys))
    if not magnitude <= limits.COORDINATE:
        raise MapError(
            f"{path}: {option}: the map reaches coordinate {magnitude:.3g}, beyond the limit of "
            f"±{limits.COORDINATE:g}"
        )
    cell = min(math.hypot(a, d), math.hypot(b, e))
    if not cell >= max(limits.SMALLEST, limits.RESOLVABLE * magnitude):
        raise MapError(
            f"{path}: {option}: a cell of {cell:.3g} at coordinates of {magnitude:.3g} is too "
            f"small, its edges would collapse: a cell must be at least {limits.SMALLEST:g} "
            f"and {limits.RESOLVABLE:g} of them"
        )
    return (a, b, d, e, *offset)


def outline_edges(blocked: np.ndarray) -> int:
    """The number of edges grid_shapes will give the cells, counted on the raster: a vertex of
    the outline at every grid point where 1 or 3 of its 4 cells are blocked, 4 (a joint's) where
    two meet only at that corner; collinear edges are merged, so edges equal vertices."""
    padded = np.zeros((blocked.shape[0] + 2, blocked.shape[1] + 2), dtype=np.uint8)
    padded[1:-1, 1:-1] = blocked
    a, b, c, d = padded[:-1, :-1], padded[:-1, 1:], padded[1:, :-1], padded[1:, 1:]
    around = a + b + c + d
    corners = np.count_nonzero(around & 1)  # 1 or 3 blocked
    diagonal = np.count_nonzero((around == 2) & (a == d))
    return int(corners + 4 * diagonal)


def grid_shapes(
    blocked: np.ndarray, matrix: tuple[float, ...], path: Path | str = "map"
) -> list[BaseGeometry]:
    """The blocked cells of a (rows, cols) bool array as polygons, mapped by the affine
    `matrix` (a, b, d, e, xoff, yoff) of shapely.affinity.affine_transform. Refused before
    any is built if the outline would have more than limits.EDGES edges.

    Past OVERLAY_PARTS groups of cells joined by sides or corners, each group is unioned on its
    own (one shapely call per size class of groups, in C): groups are disjoint, so this is the
    union of all cells, and a map of many small groups (noise, scattered obstacles) costs
    linear time, not the overlay of everything with everything."""
    limits.EDGES.check(outline_edges(blocked), path, "outline", MapError)
    rows, cols = blocked.shape
    padded = np.zeros((rows, cols + 2), dtype=np.int8)
    padded[:, 1:-1] = blocked
    change = np.diff(padded, axis=1)
    run_rows, run_starts = np.nonzero(change == 1)
    _, run_ends = np.nonzero(change == -1)  # the same row-major order as the starts
    if len(run_rows) == 0:
        return []
    groups, count = label(blocked, structure=EIGHT_NEIGHBOURS)
    boxes = shapely.box(run_starts, -run_rows - 1.0, run_ends, -run_rows.astype(float))
    joints, joint_cells = _joints(blocked)
    pieces = np.concatenate([boxes, joints])
    if count <= OVERLAY_PARTS:  # one overlay is as fast, and gives the order it always gave
        merged = shapely.simplify(shapely.union_all(pieces), 0.0, preserve_topology=True)
    else:  # simplified group by group: on the whole (shared topology) it is quadratic
        group = np.concatenate([groups[run_rows, run_starts], groups[joint_cells]])
        merged = _union_by_group(pieces, group)
        merged = shapely.multipolygons(shapely.simplify(merged, 0.0, preserve_topology=True))
    return list(shapely.get_parts(affinity.affine_transform(merged, matrix)))


def _union_by_group(pieces: np.ndarray, group: np.ndarray) -> np.ndarray:
    """The union of each group's pieces: groups of up to 2^k pieces are padded with None (which
    union_all skips) into one (groups, 2^k) array and reduced along its rows."""
    order = np.argsort(group, kind="stable")
    pieces, group = pieces[order], group[order]
    labels, first, sizes = np.unique(group, return_index=True, return_counts=True)
    rank = np.arange(len(group)) - np.repeat(first, sizes)  # position within its group
    size_class = np.ceil(np.log2(sizes)).astype(int)
    out = []
    for k in np.unique(size_class):
        members = np.nonzero(size_class == k)[0]  # the groups of this size class
        table = np.full((len(members), 2**k), None, dtype=object)
        row_of = np.full(len(labels), -1)
        row_of[members] = np.arange(len(members))
        mine = np.repeat(size_class == k, sizes)
        index = np.searchsorted(labels, group[mine])
        table[row_of[index], rank[mine]] = pieces[mine]
        out.append(shapely.union_all(table, axis=1))
    return np.concatenate(out)


def _joints(blocked: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """A diamond at every corner where two blocked cells meet diagonally between free ones, and
    for each the (rows, cols) of one of its two cells."""
    a, b = blocked[:-1, :-1], blocked[:-1, 1:]  # the 2 × 2 windows: a b / c d
    c, d = blocked[1:, :-1], blocked[1:, 1:]
    falling = a & d & ~b & ~c
    row, col = np.nonzero(falling | (b & c & ~a & ~d))
    cell = (row, col + ~falling[row, col])  # a's column for a falling pair, b's otherwise
    x, y = col + 1.0, -(row + 1.0)  # the shared corner
    ring = np.stack(
        [
            np.stack([x - PINCH, y], axis=-1),
            np.stack([x, y - PINCH], axis=-1),
            np.stack([x + PINCH, y], axis=-1),
            np.stack([x, y + PINCH], axis=-1),
        ],
        axis=1,
    )
    return (shapely.polygons(ring) if len(row) else np.empty(0, dtype=object)), cell
