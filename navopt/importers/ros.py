"""ROS map_server maps: a YAML file (`image`, `resolution`, `origin`, `negate`,
`occupied_thresh`, `free_thresh`, all required as map_server requires them, and an optional
`mode`) beside its PGM/PNG image.

A pixel is read as map_server's image_loader reads it: the mean of its channels (alpha excluded
unless the mode is trinary, the default), inverted if `negate`; occupancy = (255 − mean) / 255.
Above `occupied_thresh` it is occupied, below `free_thresh` free, between them unknown. In `raw`
mode the mean itself is the cell value and 0 is free. Only free cells are free: occupied and
unknown ones are blocked. Image row 0 is the map's top row; pixel (i, j) of an image h pixels
high covers origin + R(yaw)·[i, i+1]·res × [h−j−1, h−j]·res, R the rotation by the origin's yaw.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from navopt import limits
from navopt.importers.base import MapError, MapShapes, read_text
from navopt.importers.grid import grid_shapes, scaled_matrix
from navopt.limits import shown, shown_text

MODES = ("trinary", "scale", "raw")
# Pillow modes read as map_server's SDL surfaces: channels, and whether the last one is alpha.
_CHANNELS = {"L": (1, False), "LA": (2, True), "RGB": (3, False), "RGBA": (4, True)}


class _NoAliases(yaml.SafeLoader):
    """The safe loader without aliases: `*name` can repeat a node without bound (an alias bomb
    of 437 bytes expands to gigabytes), and map_server's files never use them."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise MapError(
                f"{self.name}: line {mark.line + 1}: YAML aliases (*name) are not accepted"
            )
        return super().compose_node(parent, index)


# YAML 1.2's floats with an exponent (5e-2, -1e1, 1.5E3): PyYAML reads YAML 1.1, which wants a
# dot and a signed exponent, and takes them for strings; map_server's yaml-cpp reads numbers.
_NoAliases.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)[eE][-+]?[0-9]+$"),
    list("-+.0123456789"),
)


def image_of(path: Path) -> Path | None:
    """The image file the YAML names, if it names one: what an import reads besides it."""
    image = _meta(path).get("image")
    return path.parent / image if isinstance(image, str) and image else None


def _meta(path: Path) -> dict:
    loader = _NoAliases(read_text(path, limits.YAML_BYTES))
    loader.name = str(path)
    try:
        meta = loader.get_single_data()
    except yaml.YAMLError as exc:
        raise MapError(f"{path}: invalid YAML: {_first_line(exc)}") from None
    except RecursionError:
        raise MapError(f"{path}: invalid YAML: nested too deep") from None
    finally:
        loader.dispose()
    if not isinstance(meta, dict):
        raise MapError(f"{path}: must be a YAML mapping (map_server's map.yaml)")
    return meta


def read(path: Path, resolution: float | None) -> MapShapes:
    meta = _meta(path)
    for key in ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"):
        if key not in meta:
            raise MapError(f"{path}: {key}: missing required key")
    file_res = _number(path, meta, "resolution")
    if not file_res > 0:
        raise MapError(f"{path}: resolution: must be > 0, got {file_res}")
    origin = meta["origin"]
    if not (isinstance(origin, list) and len(origin) == 3 and all(map(_is_number, origin))):
        raise MapError(f"{path}: origin: must be [x, y, yaw], got {shown(origin)}")
    negate = meta["negate"]
    if negate not in (0, 1):  # True and False are 1 and 0
        raise MapError(f"{path}: negate: must be 0 or 1, got {shown(negate)}")
    occupied, free = (_threshold(path, meta, key) for key in ("occupied_thresh", "free_thresh"))
    mode = meta.get("mode", "trinary")
    if mode not in MODES:
        raise MapError(f"{path}: mode: must be one of {', '.join(MODES)}, got {shown(mode)}")
    if not max(abs(origin[0]), abs(origin[1])) <= limits.COORDINATE:
        raise MapError(f"{path}: origin: {shown(origin)} lies beyond ±{limits.COORDINATE:g}")
    # --resolution rescales the whole map frame: the origin is in metres of the file's scale
    res = file_res if resolution is None else resolution
    x0, y0 = (float(v) * res / file_res for v in origin[:2])
    yaw = float(origin[2])

    with _image(path, meta["image"]) as (img, name):
        height, width = img.height, img.width
        option = "resolution" if resolution is None else "--resolution"
        cos, sin = math.cos(yaw), math.sin(yaw)
        # cell units (col, −row) → (col, h − row)·res, rotated by yaw, moved to the origin
        matrix = scaled_matrix(
            path,
            (res * cos, -res * sin, res * sin, res * cos),
            (x0 - height * res * sin, y0 + height * res * cos),
            (width, height),
            option,
        )
        pixels, has_alpha = _pixels(path, img, name)
    channels = pixels if (mode == "trinary" or not has_alpha) else pixels[..., :-1]
    # map_server's rule computed once per possible channel sum, then looked up per pixel: the
    # same floats as pixel by pixel, without image-sized float arrays
    count = channels.shape[-1]
    mean = np.arange(255 * count + 1) / count
    if negate:
        mean = 255 - mean
    if mode == "raw":
        rule = np.floor(mean) != 0
    else:
        occupancy = (255 - mean) / 255.0
        rule = ~((occupancy < free) & ~(occupancy > occupied))
    blocked = rule[channels.sum(axis=-1, dtype=np.uint16)]
    del pixels, channels
    shapes = grid_shapes(blocked, matrix, path)
    corners = np.array([[0, 0], [width, 0], [0, height], [width, height]], dtype=float) * res
    xs = x0 + corners[:, 0] * cos - corners[:, 1] * sin
    ys = y0 + corners[:, 0] * sin + corners[:, 1] * cos
    return MapShapes(shapes, (xs.min(), ys.min(), xs.max(), ys.max()), cell=res)


@contextmanager
def _image(path: Path, image: object) -> Iterator[tuple[Image.Image, str]]:
    """The image beside the YAML, opened but not decoded (Pillow reads only the header), once
    it is known to be a regular file, within the file size, and within the pixel limits. Errors
    name it as the YAML's `image` field gives it: the YAML's own path already says where."""
    if not isinstance(image, str) or not image:
        raise MapError(f"{path}: image: must be a file name, got {shown(image)}")
    file = path.parent / image
    name = shown_text(image)
    if not file.exists():
        raise MapError(f"{path}: image: {name} not found")
    try:
        fd = limits.regular_file(file, MapError)
    except MapError as exc:  # its message starts with the joined path: name the field's instead
        raise MapError(f"{path}: image: {name}: {str(exc).removeprefix(f'{file}: ')}") from None
    try:
        with os.fdopen(fd, "rb") as stream, warnings.catch_warnings():
            # navopt's own pixel limit (below) is the one that names how to raise it
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            try:
                img = Image.open(stream)
            except Image.DecompressionBombError as exc:
                raise MapError(f"{path}: image: {name}: {_first_line(exc)}") from None
            except UnidentifiedImageError:  # its message names the stream, not the file
                raise MapError(
                    f"{path}: image: cannot read {name}: not an image format Pillow knows"
                ) from None
            except (OSError, SyntaxError, ValueError) as exc:
                raise MapError(f"{path}: image: cannot read {name}: {_first_line(exc)}") from None
            with img:
                size = f"image {name} of {img.width} × {img.height} pixels"
                limits.CELLS.check(img.width * img.height, path, size, MapError)
                yield img, name
    except OSError as exc:
        raise MapError(f"{path}: image: cannot read {name}: {_first_line(exc)}") from None


def _pixels(path: Path, img: Image.Image, name: str) -> tuple[np.ndarray, bool]:
    """The image as a (rows, cols, channels) uint8 array, and whether it has alpha."""
    try:
        img.load()
        if img.mode == "1":
            img = img.convert("L")
        elif img.mode == "P":
            img = img.convert("RGBA" if "transparency" in img.info else "RGB")
    except (OSError, SyntaxError, ValueError) as exc:
        raise MapError(f"{path}: image: cannot read {name}: {_first_line(exc)}") from None
    if img.mode not in _CHANNELS:
        raise MapError(f"{path}: image: {name} has pixel mode {img.mode}; 8-bit images only")
    count, has_alpha = _CHANNELS[img.mode]
    return np.asarray(img, dtype=np.uint8).reshape(img.height, img.width, count), has_alpha


def _first_line(exc: BaseException) -> str:
    return shown_text(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _number(path: Path, meta: dict, key: str) -> float:
    value = meta[key]
    if not _is_number(value):
        raise MapError(f"{path}: {key}: must be a finite number, got {shown(value)}")
    return float(value)


def _threshold(path: Path, meta: dict, key: str) -> float:
    value = _number(path, meta, key)
    if not 0 <= value <= 1:
        raise MapError(f"{path}: {key}: must be between 0 and 1, got {value}")
    return value
