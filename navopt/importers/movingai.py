"""MovingAI benchmark grid maps (`.map`): a header `type`, `height H`, `width W`, `map`, then H
rows of W cells. `.`, `G` and `S` are free; `@`, `O`, `T` and `W` are blocked (W is water,
which a robot on land cannot cross); any other character is an error.

The header's size is checked against limits.CELLS before anything is allocated, and the rows are
classified all at once through a byte table, not cell by cell in Python."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from navopt import limits
from navopt.importers.base import MapError, MapShapes, read_bytes
from navopt.importers.grid import grid_shapes, scaled_matrix
from navopt.limits import shown

FREE = frozenset(".GS")
BLOCKED = frozenset("@OTW")
_KIND = np.full(256, 2, dtype=np.uint8)  # per byte: 0 free, 1 blocked, 2 unknown
_KIND[[ord(c) for c in FREE]] = 0
_KIND[[ord(c) for c in BLOCKED]] = 1
_SIZE = re.compile(rb"[0-9]{1,20}")  # ASCII digits only ('²' is a digit to str.isdigit)


def read(path: Path, resolution: float | None) -> MapShapes:
    lines = read_bytes(path).split(b"\n")
    if lines and not lines[-1]:
        lines.pop()  # the last line's end
    lines = [line.removesuffix(b"\r") for line in lines]
    header = {}
    for number, line in enumerate(lines[:4], start=1):
        key, _, value = line.strip().partition(b" ")
        header[key.lower().decode("ascii", "replace")] = (number, value.strip())
    if list(header) != ["type", "height", "width", "map"]:
        raise MapError(f"{path}: header must be the lines 'type', 'height H', 'width W', 'map'")
    height, width = (_size(path, header, key) for key in ("height", "width"))
    limits.CELLS.check(height * width, path, f"a grid of {width} × {height}", MapError)
    rows = lines[4:]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != height:
        raise MapError(f"{path}: height is {height} but the map has {len(rows)} rows")
    for r, row in enumerate(rows):
        if len(row) != width:
            raise MapError(f"{path}: line {r + 5}: {len(row)} cells, width is {width}")
    kind = _KIND[np.frombuffer(b"".join(rows), dtype=np.uint8)].reshape(height, width)
    unknown = np.argwhere(kind == 2)
    if len(unknown):
        r, c = unknown[0]
        cell = rows[r][c : c + 1].decode("latin-1")
        raise MapError(f"{path}: line {r + 5} column {c + 1}: unknown cell {shown(cell)}")
    scale = 1.0 if resolution is None else resolution
    option = "--resolution" if resolution is not None else "width"
    matrix = scaled_matrix(path, (scale, 0.0, 0.0, scale), (0.0, 0.0), (width, height), option)
    shapes = grid_shapes(kind == 1, matrix, path)
    return MapShapes(shapes, (0.0, -height * scale, width * scale, 0.0), cell=scale)


def _size(path: Path, header: dict, key: str) -> int:
    number, value = header[key]
    if not (_SIZE.fullmatch(value) and int(value) > 0):
        raise MapError(
            f"{path}: line {number}: {key} must be a positive integer, "
            f"got {shown(value.decode('utf-8', 'replace'))}"
        )
    return int(value)
