"""SVG drawings: every filled `path`, `polygon`, closed `polyline`, `rect`, `circle` and
`ellipse` is an obstacle, and every stroked shape a wall of its stroke width, in SVG user units
with y ↦ −y so the map looks as in a viewer.

defusedxml parses the file first and refuses entity definitions and external references (an
entity bomb expands to gigabytes). A pre-pass over that tree then bounds what svgelements would
build, before it builds anything: the elements and vertices after `<use>` expansion (a use bomb
multiplies them), the nesting depth (svgelements recurses once per level), `<use>` cycles, and
the viewBox. Only a file that passes is handed to svgelements, which applies group and element
transforms. svgelements works in viewport px, so each shape is mapped back by the inverse viewBox
transform. Curves are flattened into CHORDS chords per segment. The subpaths of one path combine
even-odd (an inner ring is a hole). Floor plans draw walls as stroked lines with fill="none", so
a stroke is buffered by half its width (flat, round or square caps as stroke-linecap says);
shapes SVG does not draw (no fill and no stroke, negative or zero size, the content of clip
paths, masks, markers and patterns) are skipped and counted in the notes.
"""

from __future__ import annotations

import io
import math
import re
from collections import Counter
from pathlib import Path
from xml.etree.ElementTree import Element, ParseError, tostring

import defusedxml
import numpy as np
import shapely
from defusedxml import ElementTree
from shapely import affinity
from shapely.errors import GEOSException
from shapely.geometry import LinearRing, LineString, Polygon
from svgelements import SVG, Close, Line, Matrix, Move, Polyline, Shape, SimpleLine
from svgelements import Path as SvgPath

from navopt import limits
from navopt.importers.base import MapError, MapShapes, read_bytes, repaired

_MALFORMED = (ValueError, TypeError, IndexError, KeyError, AttributeError, GEOSException)
CHORDS = 16  # per curve segment: a quarter circle's chords (5.6°) stay within 0.12 % of r
STROKES = ("walls", "ignore")
CAPS = {"butt": "flat", "round": "round", "square": "square"}
JOINS = {"miter": "mitre", "round": "round", "bevel": "bevel"}
ARITY = {"m": 2, "l": 2, "h": 1, "v": 1, "c": 6, "s": 4, "q": 4, "t": 2, "a": 7, "z": 0}
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
COMMAND = re.compile(r"([MmLlHhVvCcSsQqTtAaZz])([^MmLlHhVvCcSsQqTtAaZz]*)")
LENGTH = re.compile(rf"\s*({NUMBER.pattern})\s*(px|pt|pc|mm|cm|in|em|ex|%)?\s*")
NOT_DRAWN = ("clipPath", "mask", "marker", "pattern")  # drawn only where referenced
ONLY_BY_USE = ("symbol", "mask", "marker")  # svgelements would draw these in place
SHAPE_TAGS = ("path", "polygon", "polyline", "rect", "circle", "ellipse", "line")
SIZES = {"rect": ("width", "height"), "circle": ("r",), "ellipse": ("rx", "ry")}


def read(path: Path, resolution: float | None, strokes: str = "walls") -> MapShapes:
    if strokes not in STROKES:
        raise MapError(f"{path}: --strokes must be one of {', '.join(STROKES)}, got {strokes!r}")
    data = read_bytes(path)
    try:
        root = ElementTree.fromstring(data)
    except defusedxml.EntitiesForbidden:
        raise MapError(f"{path}: entity definitions are refused") from None
    except (defusedxml.ExternalReferenceForbidden, defusedxml.DTDForbidden):
        raise MapError(f"{path}: external references are refused") from None
    except ParseError as exc:
        raise MapError(f"{path}: not well-formed XML: {exc}") from None
    if _local(root) != "svg":
        raise MapError(f"{path}: root element is <{root.tag}>, not <svg>")
    _check_size(path, root)
    skipped = _undrawn(root)
    if _hide_in_defs(root):
        data = tostring(root)
    scale = 1.0 if resolution is None else resolution
    try:
        svg = SVG.parse(io.BytesIO(data))
        shapes, walls = _shapes(svg, scale, strokes, skipped, path)
    except MapError:
        raise
    except _MALFORMED as exc:  # svgelements' reaction to a malformed attribute value
        raise MapError(f"{path}: cannot read the SVG: {type(exc).__name__}: {exc}") from None
    notes = []
    if walls:
        notes.append(f"stroked shapes imported as walls of their stroke width: {walls}")
    if skipped:
        reasons = ", ".join(f"{n} {why}" for why, n in sorted(skipped.items()))
        notes.append(f"shapes skipped: {sum(skipped.values())} ({reasons})")
    return MapShapes(shapes, _extent(svg, shapes, scale), tuple(notes))


def _local(element: Element) -> str:
    return element.tag.rpartition("}")[2] if isinstance(element.tag, str) else ""


def _check_size(path: Path, root: Element) -> None:
    """Refuses a document whose expansion would exceed the limits, or whose viewport is not a
    positive rectangle, before svgelements builds it. Each element's expansion (itself, its
    children and, for a <use>, what it refers to) is counted once, by an iterative walk."""
    _check_viewport(path, root)
    ids = {e.attrib["id"]: e for e in root.iter() if "id" in e.attrib}  # the last one wins
    cost: dict[Element, tuple[int, int, int]] = {}  # elements, vertices, depth
    active: set[Element] = set()
    stack: list[tuple[Element, bool]] = [(root, False)]
    while stack:
        element, done = stack.pop()
        if done:
            active.discard(element)
            below = [cost[child] for child in _expansion(element, ids)]
            total = (
                1 + sum(b[0] for b in below),
                _vertices(path, element) + sum(b[1] for b in below),
                1 + max((b[2] for b in below), default=0),
            )
            _check_limits(path, total)
            cost[element] = total
        elif element in active:
            raise MapError(f"{path}: <use> cycle: {_named(element)} is expanded inside itself")
        elif element not in cost:
            active.add(element)
            stack.append((element, True))
            stack.extend((child, False) for child in _expansion(element, ids))


def _check_limits(path: Path, total: tuple[int, int, int]) -> None:
    elements, vertices, depth = total
    if depth > limits.SVG_DEPTH:
        raise MapError(
            f"{path}: elements nested {depth} deep (<use> expanded), "
            f"above the limit of {limits.SVG_DEPTH}"
        )
    if elements > limits.SVG_ELEMENTS:
        raise MapError(
            f"{path}: {elements} elements after <use> expansion, "
            f"above the limit of {limits.SVG_ELEMENTS}"
        )
    if vertices > limits.MAP_VERTICES:
        raise MapError(
            f"{path}: about {vertices} vertices after <use> expansion and curve flattening, "
            f"above the limit of {limits.MAP_VERTICES}"
        )


def _expansion(element: Element, ids: dict[str, Element]) -> list[Element]:
    """What svgelements expands inside an element: its children, and for a <use> the element
    its href names (href before xlink:href, the id after the first character, as it reads it)."""
    inside = list(element)
    if _local(element) == "use":
        url = element.get("href", element.get("{http://www.w3.org/1999/xlink}href"))
        if url is not None and url[1:] in ids:
            inside.append(ids[url[1:]])
    return inside


def _vertices(path: Path, element: Element) -> int:
    """An element's own vertices once flattened (an upper estimate for a path)."""
    tag = _local(element)
    if tag == "path":
        total = 0
        for command in COMMAND.finditer(element.get("d", "")):
            letter = command[1].lower()
            if letter == "z":
                continue
            segments = max(1, len(NUMBER.findall(command[2])) // ARITY[letter])
            total += segments * (CHORDS if letter in "csqta" else 1)
            if total > limits.MAP_VERTICES:  # refuse before counting the rest of a huge path
                break
        return total
    if tag in ("polygon", "polyline"):
        return len(NUMBER.findall(element.get("points", ""))) // 2
    if tag in ("rect", "circle", "ellipse"):
        return 4 * CHORDS + 1
    return 2 if tag == "line" else 0


def _check_viewport(path: Path, root: Element) -> None:
    for element in root.iter():
        if _local(element) != "svg":
            continue
        box = element.get("viewBox")
        if box is None:
            continue
        parts = [p for p in re.split(r"[\s,]+", box.strip()) if p]
        values = [float(p) if NUMBER.fullmatch(p) else math.nan for p in parts]
        if not (len(values) == 4 and all(map(math.isfinite, values)) and min(values[2:]) > 0):
            raise MapError(
                f"{path}: viewBox {box!r}: must be four finite numbers "
                "min-x, min-y, width, height with width and height > 0"
            )
    for side in ("width", "height"):  # beside a viewBox too: 0 collapses it, -5 mirrors it
        value = root.get(side)
        found = LENGTH.fullmatch(value) if value is not None else None
        if value is not None and not (
            found and math.isfinite(float(found[1])) and float(found[1]) > 0
        ):
            raise MapError(f"{path}: {side} {limits.shown(value)}: must be a positive length")


def _named(element: Element) -> str:
    key = element.get("id")
    return f"<{_local(element)} id={key!r}>" if key is not None else f"<{_local(element)}>"


def _undrawn(root: Element) -> Counter:
    """Shapes SVG never draws, counted once per element of the file: zero-size rects, circles
    and ellipses, and the content of clip paths, masks, markers and patterns."""
    skipped = Counter()
    for container in root.iter():
        if _local(container) in NOT_DRAWN:
            inside = sum(_local(e) in SHAPE_TAGS for e in container.iter())
            skipped["in a clip path, mask, marker or pattern"] += inside
    for element in root.iter():
        for side in SIZES.get(_local(element), ()):
            found = LENGTH.fullmatch(element.get(side, "0"))
            if found and float(found[1]) == 0:
                skipped["zero size"] += 1
                break
    return +skipped


def _hide_in_defs(root: Element) -> bool:
    """Moves each <symbol>, <mask> and <marker> into a <defs> of its own, as a <g>: SVG draws
    their content only where a <use> refers to it, but svgelements would draw it in place too.
    True if the tree changed (it is then re-serialised for svgelements)."""
    parents = {child: parent for parent in root.iter() for child in parent}
    moved = [e for e in root.iter() if _local(e) in ONLY_BY_USE]
    for element in moved:
        parent = parents[element]
        namespace = element.tag[: -len(_local(element))]
        defs = Element(f"{namespace}defs")
        parent.insert(list(parent).index(element), defs)
        parent.remove(element)
        element.tag = f"{namespace}g"
        defs.append(element)
    return bool(moved)


def _shapes(svg: SVG, scale: float, strokes: str, skipped: Counter, path: Path) -> tuple[list, int]:
    """The drawn shapes in workspace units: fills (each subpath's ring combined even-odd) and,
    if strokes are walls, strokes buffered by half their width. Also the number of walls;
    shapes that draw nothing are counted in `skipped`."""
    viewport = Matrix(svg.viewbox_transform)
    terms = (viewport.a, viewport.b, viewport.c, viewport.d, viewport.e, viewport.f)
    if viewport.determinant == 0 or not all(abs(t) <= limits.MAP_COORDINATE for t in terms):
        raise ValueError(  # a page of width="1e-320" or "1e308" beside its viewBox
            f"the page's width and height scale its viewBox by {viewport.a:g} × {viewport.d:g},"
            f" offset ({viewport.e:g}, {viewport.f:g}): must be a non-zero scale and offset within "
            f"±{limits.MAP_COORDINATE:g}"
        )
    to_user, px = ~viewport, math.sqrt(abs(viewport.determinant))
    shapes, walls = [], 0
    for element in svg.elements():
        if not isinstance(element, Shape):
            continue
        if _negative_size(element):
            skipped["negative size"] += 1
            continue
        filled = not isinstance(element, SimpleLine) and _painted(element.fill)
        stroked = _painted(element.stroke) and (element.stroke_width or 0) > 0
        if not (filled or stroked):
            skipped["no fill and no stroke"] += 1
            continue
        if stroked and strokes == "ignore" and not filled:
            skipped["stroke only (--strokes ignore)"] += 1
            continue
        subpaths = _subpaths(SvgPath(element) * to_user)
        tag = element.values.get("tag", "shape")
        for points, _ in subpaths:
            if not np.isfinite(points).all():
                raise ValueError(f"<{tag}> has a non-finite coordinate")
            if np.abs(points).max() * scale > limits.MAP_COORDINATE:
                raise ValueError(f"<{tag}> has a coordinate beyond ±{limits.MAP_COORDINATE:g}")
        area = _filled(subpaths, isinstance(element, Polyline), path) if filled else None
        if stroked and strokes == "walls":
            width = element.stroke_width / px
            if not width * scale <= limits.MAP_COORDINATE:
                raise ValueError(
                    f"<{tag}> stroke-width {width:g} is beyond {limits.MAP_COORDINATE:g}"
                )
            wall = _stroke(subpaths, element, width)
            walls += not wall.is_empty
            area = wall if area is None else area.union(wall)
        if area is None or area.is_empty:
            skipped["no area (an open polyline or line without a stroke, or degenerate)"] += 1
        else:
            shapes.append(affinity.scale(area, scale, -scale, origin=(0, 0)))
    return shapes, walls


def _painted(color) -> bool:
    return color is not None and color.value is not None


def _negative_size(element: Shape) -> bool:
    """A negative width, height or radius is an error in SVG: the shape is not drawn."""
    found = (
        LENGTH.fullmatch(str(element.values.get(side, "0")))
        for side in SIZES.get(element.values.get("tag"), ())
    )
    return any(f is not None and float(f[1]) < 0 for f in found)


def _subpaths(path: SvgPath) -> list[tuple[np.ndarray, bool]]:
    """Each subpath's vertices (user units, y down) and whether it is closed."""
    path.reify()
    out = []
    for subpath in path.as_subpaths():
        points, closed = [], False
        for segment in subpath:
            if isinstance(segment, Move | Line | Close):
                closed |= isinstance(segment, Close)
                if segment.end is not None:
                    points.append((segment.end.x, segment.end.y))
            else:
                points.extend(map(tuple, segment.npoint(np.linspace(0, 1, CHORDS + 1)[1:])))
        closed |= len(points) > 1 and points[0] == points[-1]
        if points:
            out.append((np.asarray(points, dtype=float), closed))
    return out


def _filled(subpaths, closed_only: bool, path: Path) -> Polygon:
    """The even-odd area of the subpaths; open ones close implicitly, as SVG fills them,
    except an open polyline's, which is no area."""
    rings = [
        repaired(Polygon(points), path)
        for points, closed in subpaths
        if (closed or not closed_only) and len(points) >= 3
    ]
    if not rings:
        return Polygon()
    area = rings[0]
    for ring in rings[1:]:
        area = area.symmetric_difference(ring)
    return area


def _stroke(subpaths, element: Shape, width: float):
    """The area the stroke covers: each subpath buffered by width / 2, closed subpaths as
    rings (no caps), open ones with stroke-linecap's caps and every corner joined as
    stroke-linejoin says."""
    values = element.values
    cap = CAPS.get(values.get("stroke-linecap", "butt"), "flat")
    join = JOINS.get(values.get("stroke-linejoin", "miter"), "mitre")
    limit = values.get("stroke-miterlimit", "4")
    limit = max(1.0, float(limit)) if NUMBER.fullmatch(str(limit).strip()) else 4.0
    lines = []
    for points, closed in subpaths:
        if len(np.unique(points, axis=0)) < 2:
            continue  # a lone point draws nothing with butt caps, a dot otherwise: skipped
        ring = closed and len(np.unique(points, axis=0)) >= 3
        lines.append(LinearRing(points) if ring else LineString(points))
    return shapely.union_all(
        shapely.buffer(lines, width / 2, cap_style=cap, join_style=join, mitre_limit=limit)
    )


def _extent(svg: SVG, shapes: list, scale: float) -> tuple[float, float, float, float]:
    """The viewBox, else width × height (user units are px then), else the shapes' box."""
    if svg.viewbox is not None:
        vb = svg.viewbox
        x, y, w, h = vb.x, vb.y, vb.width, vb.height
    elif svg.width and svg.height:
        x, y, w, h = 0.0, 0.0, svg.width, svg.height
    elif shapes:
        xmin, ymin, xmax, ymax = map(float, shapely.total_bounds(shapes))
        return (xmin, ymin, xmax, ymax)
    else:
        return (0.0, -1.0, 1.0, 0.0)
    return (x * scale, -(y + h) * scale + 0.0, (x + w) * scale, -y * scale + 0.0)
