"""Hostile SVG, GeoJSON and WKT maps through the real CLI (`navopt import`): each such file of
tests/data/hostile, maps over the vertex limit made here, and random mutations of good documents
(hypothesis: attributes, numbers such as NaN, inf, 1e308 and negatives, nesting, truncation) end
in exit 0 or 2 with one line naming the file, never 1, never a traceback, within seconds; a
refused import leaves --out uncreated, and a legal one writes a scenario navopt can load."""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import shapely
from conftest import (
    FAST,
    HOSTILE,
    HOSTILE_SECONDS,
    NASTY,
    assert_clean,
    assert_refused,
    mutated,
    run_input,
    truncated,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from navopt import limits
from navopt.scenario import Scenario

VECTOR = (".svg", ".geojson", ".wkt")
# Each refused input of the corpus and what its one line must say.
CORPUS = {
    "billion_laughs.svg": "entity definitions are refused",
    "nested_2000.svg": "elements nested 257 deep (<use> expanded), above the limit of 256",
    "use_bomb.svg": "vertices after <use> expansion and curve flattening, above the limit",
    "use_cycle.svg": "<use> cycle: <g id='b'> is expanded inside itself",
    "viewbox_garbage.svg": "viewBox 'zero 0 twenty 20': must be four finite numbers",
    "viewbox_nan.svg": "viewBox '0 0 NaN 20': must be four finite numbers",
    "viewbox_negative.svg": "viewBox '0 0 -20 20': must be four finite numbers",
    "viewbox_zero.svg": "viewBox '0 0 0 20': must be four finite numbers",
    "page_height_negative.svg": "height '-5': must be a positive length",  # mirrored it
    "page_height_tiny.svg": "scale its viewBox by 0 × 0, offset (10, 0): must be a non-zero",
    "page_height_zero.svg": "height '0': must be a positive length",
    "bbox_negative.geojson": "bbox: must be [xmin, ymin, xmax, ymax] with xmin < xmax",
    "bbox_zero.geojson": "bbox: must be [xmin, ymin, xmax, ymax] with xmin < xmax",
    "big_integer.geojson": "an integer: 5,000 digits, over the limit of 20",
    "coordinate_1e308.geojson": "(1e+308, 52) is not a longitude, latitude",
    "coordinate_null.geojson": "features[0].geometry: invalid Polygon",
    "deep.geojson": "nesting depth: 1,001 levels, over the limit of 64",
    "empty_polygon.wkt": "the file: empty Polygon",
    "garbage.wkt": "line 1: invalid WKT",
    "huge_coordinate.wkt": "a coordinate of magnitude 1.05e+308 (workspace units), above the limit",
    "hole_1e308.wkt": "a coordinate of magnitude 1e+308 (workspace units), above",  # was exit 1
}
# Legal inputs of the corpus, each with the one obstacle it must import: SVG draws no shape of
# negative size, so only the pillar is an obstacle (and the skipped shape is counted).
PILLAR = shapely.box(8, -12, 12, -8)
IMPORTED = {"negative_rect.svg": PILLAR, "negative_circle.svg": PILLAR}


def test_the_corpus_is_all_listed():
    inputs = {p.name for p in HOSTILE.iterdir() if p.suffix in VECTOR}
    assert inputs == set(CORPUS) | set(IMPORTED)


@pytest.mark.parametrize("name", sorted(CORPUS))
def test_each_hostile_file_is_one_line_and_exit_2(tmp_path, name):
    (tmp_path / name).write_bytes((HOSTILE / name).read_bytes())
    assert_refused(tmp_path / name, tmp_path / "out.json", CORPUS[name])


@pytest.mark.parametrize("name", sorted(IMPORTED))
def test_each_legal_hostile_file_imports_what_it_draws(tmp_path, name):
    shutil.copy(HOSTILE / name, tmp_path / name)
    out = tmp_path / "out.json"
    result, seconds = run_input(tmp_path / name, out)
    assert result.exit_code == 0, result.output
    assert "Shapes skipped: 1 (1 negative size)." in result.stdout and seconds < HOSTILE_SECONDS
    (only,) = Scenario.load(out).obstacles
    assert shapely.normalize(only).equals_exact(shapely.normalize(IMPORTED[name]), 0)


@pytest.mark.parametrize("name", ["path.svg", "polygon.geojson"])
def test_a_map_over_the_vertex_limit_is_refused_within_seconds(tmp_path, name):
    """Made here: a path of one more command than the limit, and a polygon of one more vertex
    (each file ~1 MB, too large for the corpus)."""
    n = limits.MAP_VERTICES + 1
    path = tmp_path / name
    if name == "path.svg":
        d = "M 1 1" + " L 2 1 L 2 2" * (n // 2) + " Z"
        path.write_text(
            f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 20 20"><path d="{d}"/></svg>'
        )
    else:
        angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
        ring = np.round(np.c_[15 + 5 * np.cos(angles), -15 + 5 * np.sin(angles)], 6).tolist()
        path.write_text(json.dumps({"type": "Polygon", "coordinates": [[*ring, ring[0]]]}))
    assert_refused(path, tmp_path / "out.json", f"above the limit of {limits.MAP_VERTICES}")


def _zigzag(segments: int) -> np.ndarray:
    """A zigzag whose closing segment crosses nearly every other one: about segments / 2 parts
    once repaired (benchmarks/hostile_inputs.py's svg-path-99000-crossing, smaller)."""
    rng = np.random.default_rng(0)
    return np.c_[np.linspace(2, 18, segments), -8 - 4 * rng.random(segments)]


@pytest.mark.parametrize("name", ["zigzag.svg", "zigzag.geojson"])
def test_a_shape_that_crosses_itself_into_too_many_parts_is_refused(tmp_path, monkeypatch, name):
    xy = _zigzag(400)
    path = tmp_path / name
    if name == "zigzag.svg":
        d = "M " + " ".join(f"{x:.4f},{-y:.4f}" for x, y in xy) + " Z"
        path.write_text(
            f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 20 20"><path d="{d}"/></svg>'
        )
    else:
        ring = np.round(xy, 4).tolist()
        path.write_text(json.dumps({"type": "Polygon", "coordinates": [[*ring, ring[0]]]}))
    out = tmp_path / "out.json"
    options = ["--crs", "planar", "--bounds", "0,-20,20,0"] if name.endswith("json") else []
    result, _ = run_input(path, out, *options)
    assert result.exit_code == 0, result.output
    parts = len(json.loads(out.read_text())["obstacles"])
    assert 150 < parts < 400  # cut at its crossings, not refused under the limit
    out.unlink()
    monkeypatch.setenv(limits.REPAIR_PARTS.variable, "100")
    result, _ = run_input(path, out, *options)
    assert result.exit_code == 2 and not out.exists(), result.output
    assert f"error: {path}: a self-crossing shape of 401 vertices, repaired: " in result.stderr
    assert "parts, over the limit of 100 (raise with NAVOPT_MAX_REPAIR_PARTS=N)" in result.stderr


@pytest.mark.parametrize(
    ("name", "text"),
    [("e.wkt", ""), ("e.geojson", '{"type": "FeatureCollection", "features": []}')],
)
def test_an_empty_lon_lat_map_has_no_shapes_rather_than_an_internal_error(tmp_path, name, text):
    """Found by the WKT property test: with --crs lonlat, nothing to project was exit 1."""
    path, out = tmp_path / name, tmp_path / "out.json"
    path.write_text(text)
    result, seconds = run_input(path, out, "--crs", "lonlat")
    assert_clean(result, seconds, path, out)
    assert result.exit_code == 2 and "no shapes: the map has no obstacle" in result.stderr


@pytest.mark.parametrize(
    ("name", "text", "options"),
    [
        ("m.svg", (HOSTILE / "negative_rect.svg").read_text(), []),
        ("m.wkt", "POLYGON ((5 -5, 10 -5, 10 -10, 5 -5))", ["--crs", "planar"]),
        ("m.geojson", '{"type": "Polygon", "coordinates": [[[5, -5], [9, -5], [9, -9], [5, -5]]]}',
         ["--crs", "planar"]),
    ],
)  # fmt: skip
def test_a_resolution_that_collapses_a_vector_map_is_refused(tmp_path, name, text, options):
    """--resolution 1e-300 was a GEOS error (exit 1) when the shapes were snapped to a grid."""
    path, out = tmp_path / name, tmp_path / "out.json"
    path.write_text(text)
    result, seconds = run_input(path, out, "--resolution", "1e-300", *options)
    assert_clean(result, seconds, path, out)
    assert "is too small, a side of" in result.stderr and "--resolution" in result.stderr


# -- mutated documents ---------------------------------------------------------------------------

SVG_PARTS = [
    ("rect", {"id": "r", "x": "8", "y": "8", "width": "4", "height": "4", "rx": "1"}),
    ("circle", {"cx": "15", "cy": "4", "r": "2"}),
    ("ellipse", {"cx": "4", "cy": "15", "rx": "2", "ry": "1"}),
    ("line", {"x1": "14", "y1": "14", "x2": "18", "y2": "18", "stroke": "black",
              "stroke-width": "0.5", "stroke-linecap": "round"}),
    ("polygon", {"points": "14 8 18 8 16 11"}),
    ("path", {"d": "M 3 8 L 6 8 Q 6 11 3 11 Z", "transform": "rotate(10 4 9)"}),
    ("use", {"href": "#r", "transform": "translate(0,6)"}),
]  # fmt: skip
SVG_ROOT = {"viewBox": "0 0 20 20", "width": "20", "height": "20"}
SVG_NUMBERS = st.sampled_from(
    ["0", "-1", "-5", "1e308", "-1e308", "1e-320", "NaN", "inf", "-inf", "1e999", "abc", "",
     "50%", "3mm", "1,2", "0x10", "\u0662", "1e", "--1", "9" * 400]
)  # fmt: skip
SVG_EXTRA = st.sampled_from(
    [("transform", "scale(1e308)"), ("transform", "matrix(0 0 0 0 0 0)"),
     ("transform", "rotate(NaN)"), ("transform", "translate(1e308)"), ("transform", "skewX(90)"),
     ("stroke", "black"), ("stroke-width", "1e308"), ("stroke-width", "-1"), ("fill", "none"),
     ("href", "#g"), ("href", "#nowhere"), ("href", "#r"), ("style", "stroke:black;fill:none")]
)  # fmt: skip
NUMBER = re.compile(r"-?\d+(?:\.\d*)?(?:e-?\d+)?")


def _one_number_replaced(draw, value: str) -> str:
    numbers = list(NUMBER.finditer(value))
    if not numbers:
        return draw(SVG_NUMBERS)
    hit = numbers[draw(st.integers(0, len(numbers) - 1))]
    return value[: hit.start()] + draw(SVG_NUMBERS) + value[hit.end() :]


@st.composite
def svg_documents(draw) -> str:
    """A good SVG with its attributes changed, deleted or added (numbers among them NaN, inf,
    1e308, negative), its shapes nested in groups up to past the depth limit, maybe cut short."""
    elements = [dict(SVG_ROOT)] + [dict(attrs) for _, attrs in SVG_PARTS]
    for _ in range(draw(st.integers(1, 4))):
        attrs = elements[draw(st.integers(0, len(elements) - 1))]
        action = draw(st.sampled_from(["whole", "number", "delete", "add"]))
        if action == "add" or not attrs:
            key, value = draw(SVG_EXTRA)
            attrs[key] = value
            continue
        key = draw(st.sampled_from(sorted(attrs)))
        if action == "delete":
            del attrs[key]
        else:
            attrs[key] = (
                draw(SVG_NUMBERS) if action == "whole" else _one_number_replaced(draw, attrs[key])
            )

    def tag(name, attrs, end=" /"):
        return f"<{name} " + " ".join(f'{k}="{v}"' for k, v in attrs.items()) + f"{end}>"

    shapes = "".join(
        tag(name, attrs) for (name, _), attrs in zip(SVG_PARTS, elements[1:], strict=True)
    )
    depth = draw(st.sampled_from([0, 1, 3, limits.SVG_DEPTH - 1, limits.SVG_DEPTH, 1000]))
    body = '<g id="g">' * depth + shapes + "</g>" * depth
    root = tag("svg", {"xmlns": "http://www.w3.org/2000/svg", **elements[0]}, end="")
    return truncated(draw, root + body + "</svg>", odds=4)


GEO_NASTY = st.one_of(
    NASTY,
    st.sampled_from([math.nan, math.inf, -math.inf, 10**400, [1e308, 1e308], [None, None],
                     [[0, 0]], "Polygon", {"type": "Point", "coordinates": [1, 1]}]),
)  # fmt: skip
HOLED = [
    [[5, -5], [10, -5], [10, -10], [5, -10], [5, -5]],
    [[6, -6], [6, -7], [7, -7], [6, -6]],
]
GEO_BASES = [
    {"type": "Polygon", "coordinates": HOLED, "bbox": [0, -20, 20, 0]},
    {"type": "Feature", "properties": {},
     "geometry": {"type": "MultiPolygon", "coordinates": [HOLED, [[[12, -12], [18, -12],
                                                                   [15, -18], [12, -12]]]]}},
    {"type": "FeatureCollection", "bbox": [0, -20, 20, 0],
     "features": [{"type": "Feature", "properties": {},
                   "geometry": {"type": "Polygon", "coordinates": HOLED}}]},
]  # fmt: skip
OPTIONS = st.tuples(
    st.sampled_from([[], ["--bounds", "0,-20,20,0"], ["--margin", "6"]]),
    st.sampled_from([[], ["--crs", "planar"], ["--crs", "lonlat"]]),
).map(lambda pair: pair[0] + pair[1])


@st.composite
def geojson_documents(draw) -> tuple[str, list[str]]:
    """A good GeoJSON with 0-2 parts replaced or deleted (NaN, inf, 1e308, null, a 401-digit
    integer, wrong types), its coordinates maybe nested deeper, maybe cut short; and options."""
    data = draw(st.sampled_from(GEO_BASES))
    for _ in range(draw(st.integers(0, 2))):
        data = mutated(draw, data, nasty=GEO_NASTY, deepest=7)
    text = json.dumps(data)
    extra = draw(st.sampled_from([0, 0, 0, 1, 70]))  # one level more, or past the depth limit
    text = text.replace('"coordinates": ', '"coordinates": ' + "[" * extra, 1)
    text = text.replace("]]", "]]" + "]" * extra, 1) if extra else text
    return truncated(draw, text, odds=4), draw(OPTIONS)


# The rings of a good MULTIPOLYGON, each without its closing vertex (written when formatted, so
# that a changed first vertex leaves the ring closed and reaches the checks past the parser).
WKT_RINGS = [
    [[[5, -5], [10, -5], [10, -10], [5, -10]], [[6, -6], [6, -7], [7, -7]]],
    [[[12, -12], [18, -12], [15, -18]]],
]
WKT_TOKEN = re.compile(r"[(),]|[^\s(),]+")
WKT_NUMBERS = st.sampled_from(
    ["NaN", "inf", "-inf", "1e308", "-1e308", "1e999", "0", "2.5", "-1e-320", "9" * 400]
)
WKT_STRUCTURE = st.sampled_from(
    ["", "x", "((", ")", ",", "EMPTY", "POLYGON", "POINT", "LINESTRING", "GEOMETRYCOLLECTION",
     "POLYGON Z"]
)  # fmt: skip


def _wkt(polygons) -> str:
    def ring(vertices):
        return "(" + ", ".join(f"{x} {y}" for x, y in [*vertices, vertices[0]]) + ")"

    return "MULTIPOLYGON (" + ", ".join(f"({', '.join(map(ring, p))})" for p in polygons) + ")"


@st.composite
def wkt_documents(draw) -> tuple[str, list[str]]:
    """The good WKT with 0-3 coordinates replaced (NaN, inf, 1e308, a 400-digit number, ...),
    then 0-2 tokens replaced by keywords, brackets or nothing, maybe cut short; and options."""
    polygons = json.loads(json.dumps(WKT_RINGS))  # a deep copy
    for _ in range(draw(st.sampled_from([0, 0, 1, 2, 3]))):
        rings = polygons[draw(st.integers(0, len(polygons) - 1))]
        vertices = rings[draw(st.integers(0, len(rings) - 1))]
        vertex = vertices[draw(st.integers(0, len(vertices) - 1))]
        vertex[draw(st.integers(0, 1))] = draw(WKT_NUMBERS)
    tokens = WKT_TOKEN.findall(_wkt(polygons))
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 2]))):
        tokens[draw(st.integers(0, len(tokens) - 1))] = draw(WKT_STRUCTURE)
    return truncated(draw, " ".join(tokens), odds=4), draw(OPTIONS)


MANY = settings(FAST, max_examples=100)  # 5-11 s each on an idle 2-core machine


def _import_cleanly(tmp_path: Path, name: str, text: str, options=()) -> None:
    path, out = tmp_path / name, tmp_path / "out.json"
    out.unlink(missing_ok=True)
    path.write_text(text)
    assert_clean(*run_input(path, out, *options), path, out)


@MANY
@given(text=svg_documents())
def test_mutated_svg_maps_import_or_exit_2(tmp_path, text):
    _import_cleanly(tmp_path, "m.svg", text)


@MANY
@given(case=geojson_documents())
def test_mutated_geojson_maps_import_or_exit_2(tmp_path, case):
    _import_cleanly(tmp_path, "m.geojson", *case)


@MANY
@given(case=wkt_documents())
def test_mutated_wkt_maps_import_or_exit_2(tmp_path, case):
    _import_cleanly(tmp_path, "m.wkt", *case)
