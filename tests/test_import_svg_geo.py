"""SVG and GeoJSON/WKT import against hostile and degenerate files (use bombs, deep nesting,
huge paths, bad viewBoxes and bboxes, non-lon/lat coordinates), strokes as walls, the lon/lat
projection, and --bounds / --margin (issue 17 §3-§5). Each hostile file is made here, small."""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pyproj import Transformer
from shapely.geometry import LineString, Point, Polygon, box
from typer.testing import CliRunner

from navopt import limits
from navopt.algorithms.termination import StopRule
from navopt.cli import app
from navopt.importers import MapError, import_map, svg
from navopt.scenario import Scenario
from navopt.solver import solve

MAPS = Path(__file__).resolve().parent / "data" / "maps"
runner = CliRunner()
SVG = (
    '<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" {}>{}</svg>'
)
PAGE = 'viewBox="0 0 20 20"'
PILLAR = '<rect x="8" y="8" width="4" height="4"/>'


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def refused(path: Path, *extra: str, start="1,-1", goal="19,-19") -> str:
    """Runs `navopt import`; asserts exit 2, one line naming the file, no output, and returns it."""
    out = path.parent / "out.json"
    began = time.monotonic()
    res = runner.invoke(
        app, ["import", str(path), "--start", start, "--goal", goal, "--out", str(out), *extra]
    )
    assert time.monotonic() - began < 20, "not refused within seconds"
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0], res.stderr
    assert "Traceback" not in res.output and not out.exists()
    return lines[0]


# -- SVG bombs and degenerate numbers -----------------------------------------------------------


def use_bomb(levels: int, fan: int, base: str = '<rect id="l0" width="1" height="1"/>') -> str:
    """Each level's group holds `fan` uses of the one below: fan ** levels bases once expanded."""
    defs = [base]
    for k in range(1, levels + 1):
        uses = "".join(f'<use xlink:href="#l{k - 1}"/>' for _ in range(fan))
        defs.append(f'<g id="l{k}">{uses}</g>')
    return SVG.format(PAGE, f"<defs>{''.join(defs)}</defs><use href='#l{levels}'/>" + PILLAR)


def test_use_bomb_is_refused_before_expansion(tmp_path):
    line = refused(write(tmp_path, "bomb.svg", use_bomb(levels=10, fan=10)))  # 10^10 rects
    flattened = "vertices after <use> expansion and curve flattening, above the limit of"
    assert f"{flattened} {limits.MAP_VERTICES}" in line
    groups = use_bomb(levels=10, fan=10, base='<g id="l0"/>')  # no vertices, 10^10 elements
    line = refused(write(tmp_path, "groups.svg", groups))
    assert f"elements after <use> expansion, above the limit of {limits.SVG_ELEMENTS}" in line


def test_uses_below_the_limit_are_expanded(tmp_path):
    found = import_map(write(tmp_path, "few.svg", use_bomb(levels=3, fan=4)), (15, -1), (19, -19))
    assert len(found["obstacles"]) == 2  # the 64 stacked unit squares merge; and the pillar


@pytest.mark.parametrize(
    "body",
    [
        '<g id="a"><use href="#a"/></g>',  # refers to its own group
        '<g id="a"><use href="#b"/></g><g id="b"><use xlink:href="#a"/></g>',  # a → b → a
    ],
)
def test_use_cycles_are_refused(tmp_path, body):
    line = refused(write(tmp_path, "cycle.svg", SVG.format(PAGE, body + PILLAR)))
    assert "<use> cycle: <g id=" in line and "is expanded inside itself" in line


def test_deep_nesting_is_refused_and_moderate_nesting_imports(tmp_path):
    deep = SVG.format(PAGE, "<g>" * 2000 + PILLAR + "</g>" * 2000)
    line = refused(write(tmp_path, "deep.svg", deep))
    assert f"above the limit of {limits.SVG_DEPTH}" in line
    fine = SVG.format(PAGE, "<g>" * 200 + PILLAR + "</g>" * 200)
    assert len(import_map(write(tmp_path, "fine.svg", fine), (1, -1), (19, -19))["obstacles"]) == 1


def test_a_path_of_very_many_commands_is_refused_before_parsing(tmp_path):
    d = "M 1 1" + " L 2 1 L 2 2" * 300_000 + " Z"  # 600k segments
    line = refused(write(tmp_path, "long.svg", SVG.format(PAGE, f'<path d="{d}"/>')))
    assert f"above the limit of {limits.MAP_VERTICES}" in line
    curves = "M 1 1" + " T 2 2" * (limits.MAP_VERTICES // svg.CHORDS + 1)  # each one 16 chords
    line = refused(write(tmp_path, "curves.svg", SVG.format(PAGE, f'<path d="{curves}"/>')))
    assert "vertices" in line


@pytest.mark.parametrize(
    "viewbox", ["0 0 0 20", "0 0 -20 20", "0 0 NaN 20", "a b c d", "0 0 20", "0 0 1e999 20"]
)
def test_bad_viewboxes_are_refused(tmp_path, viewbox):
    text = SVG.format(f'viewBox="{viewbox}"', PILLAR)
    line = refused(write(tmp_path, "vb.svg", text))
    assert f"viewBox {viewbox!r}: must be four finite numbers" in line


@pytest.mark.parametrize("width", ["abc", "-5", "0"])
def test_bad_page_widths_are_refused(tmp_path, width):
    line = refused(write(tmp_path, "w.svg", SVG.format(f'width="{width}" height="20"', PILLAR)))
    assert f"width {width!r}: must be a positive length" in line


def test_negative_and_zero_sizes_are_not_drawn_and_are_counted(tmp_path):
    body = (
        PILLAR
        + '<rect x="2" y="2" width="-3" height="3"/><circle cx="4" cy="15" r="-2"/>'
        + '<ellipse cx="15" cy="4" rx="2" ry="-1"/><rect x="2" y="2" width="0" height="3"/>'
        + '<circle cx="4" cy="4" r="0"/><rect width="2" height="2" fill="none"/>'
        + '<clipPath id="c"><rect width="20" height="20"/></clipPath>'
    )
    data = import_map(write(tmp_path, "neg.svg", SVG.format(PAGE, body)), (3, -3), (19, -19))
    (only,) = Scenario.from_dict(data).obstacles
    assert only.equals(box(8, -12, 12, -8))
    assert (
        "Shapes skipped: 7 (1 in a clip path, mask, marker or pattern, 3 negative size, "
        "1 no fill and no stroke, 2 zero size)." in data["description"]
    )


def test_symbols_and_markers_are_drawn_only_where_used(tmp_path):
    body = (
        '<symbol id="s"><rect width="2" height="2"/></symbol>'
        '<marker id="m"><rect x="5" y="5" width="2" height="2"/></marker>'
        '<use href="#s" transform="translate(14,2)"/>' + PILLAR
    )
    data = import_map(write(tmp_path, "sym.svg", SVG.format(PAGE, body)), (1, -1), (19, -19))
    found = Scenario.from_dict(data).obstacles
    assert sorted(p.bounds for p in found) == [(8, -12, 12, -8), (14, -4, 16, -2)]


# -- strokes as walls ---------------------------------------------------------------------------


def test_world_svg_strokes_become_walls_of_their_width():
    data = import_map(MAPS / "world.svg", (1, -1), (39, -29))
    walls = Scenario.from_dict(data).obstacles
    line = [p for p in walls if p.bounds == (1, -28.5, 39, -27.5)]  # butt caps: no overhang
    assert len(line) == 1 and line[0].area == pytest.approx(38)
    (frame,) = [p for p in walls if p.bounds == (-0.5, -30.5, 40.5, 0.5)]
    assert frame.equals(box(-0.5, -30.5, 40.5, 0.5).difference(box(0.5, -29.5, 39.5, -0.5)))
    (corner,) = [p for p in walls if p.bounds == (30, -15, 35.5, -9.5)]  # mitred at (35, 10)
    assert corner.area == pytest.approx(5.5 + 4.5)
    assert "Stroked shapes imported as walls of their stroke width: 3." in data["description"]


def test_stroke_width_follows_transforms_and_caps(tmp_path):
    body = (
        '<line x1="2" y1="2" x2="6" y2="2" stroke="black" stroke-width="0.5" '
        'transform="scale(2)"/>'  # user units: (4, 4)-(12, 4), 1 wide
        '<line x1="4" y1="16" x2="12" y2="16" stroke="black" stroke-linecap="round"/>'
        '<line x1="14" y1="8" x2="14" y2="12" stroke="black" stroke-linecap="square"/>'
    )
    # the viewport is 200 px wide: svgelements' px are mapped back to user units
    page = 'width="200" height="200" viewBox="0 0 20 20"'
    data = import_map(write(tmp_path, "caps.svg", SVG.format(page, body)), (1, -1), (19, -19))
    rounded, square, butt = sorted(Scenario.from_dict(data).obstacles, key=lambda p: p.bounds[1])
    assert butt.equals(box(4, -4.5, 12, -3.5))
    assert rounded.bounds == pytest.approx((3.5, -16.5, 12.5, -15.5))
    assert rounded.area == pytest.approx(8 + math.pi * 0.25, rel=1e-3)
    assert square.equals(box(13.5, -12.5, 14.5, -7.5))


FLOOR_PLAN = SVG.format(
    PAGE,
    # two rooms side by side: outer walls, a dividing wall with a door near the bottom
    '<g stroke="black" stroke-width="0.4" fill="none">'
    '<rect x="1" y="1" width="18" height="18"/>'
    '<path d="M 10 1 L 10 14"/></g>'
    '<rect x="4" y="8" width="2" height="2"/>',  # a filled table
)


def test_a_floor_plan_of_stroked_walls_imports_and_solves_without_crossing_them(tmp_path):
    plan = write(tmp_path, "plan.svg", FLOOR_PLAN)
    res = runner.invoke(
        app,
        [
            "import",
            str(plan),
            "--start",
            "4,-4",
            "--goal",
            "16,-4",
            "--out",
            str(tmp_path / "p.json"),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "Stroked shapes imported as walls of their stroke width: 2." in res.stdout
    sc = Scenario.load(tmp_path / "p.json")
    divider = box(9.8, -14, 10.2, -1)
    assert any(p.contains(divider) for p in sc.obstacles)
    result = solve(sc, "hgsa", seed=1, stop=StopRule(max_evals=600))
    route = LineString(result.path)
    assert result.reached and not result.collision
    assert not route.intersects(divider)  # it went round through the door
    assert min(y for _, y in result.path) < -14
    ignored = import_map(plan, (4, -4), (16, -4), strokes="ignore")
    assert len(ignored["obstacles"]) == 1  # only the table: the path could cross the walls


def test_strokes_option_is_checked(tmp_path):
    plan = write(tmp_path, "plan.svg", FLOOR_PLAN)
    assert "--strokes must be one of walls, ignore" in refused(plan, "--strokes", "maybe")
    assert "--strokes applies to .svg maps only" in refused(
        write(tmp_path, "m.wkt", "POLYGON ((5 5, 6 5, 6 6, 5 6, 5 5))"),
        "--strokes",
        "walls",
        start="1,1",
        goal="9,9",
    )


# -- GeoJSON projection -------------------------------------------------------------------------


def square_geojson(lon: float, lat: float, side: float = 0.001, **members) -> str:
    ring = [[lon, lat], [lon + side, lat], [lon + side, lat + side], [lon, lat + side], [lon, lat]]
    feature = {
        "type": "Feature",
        "properties": {},
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }
    return json.dumps({"type": "FeatureCollection", "features": [feature], **members})


@pytest.mark.parametrize(("lon", "lat", "epsg"), [(15.0, 52.0, 32633), (-58.4, -34.6, 32721)])
def test_lon_lat_is_projected_to_the_utm_zone_of_the_centre(tmp_path, lon, lat, epsg):
    path = write(tmp_path, "block.geojson", square_geojson(lon, lat))
    to_utm = Transformer.from_crs("EPSG:4326", f"EPSG:{epsg}", always_xy=True)
    corners = [to_utm.transform(lon + dx, lat + dy) for dx in (0, 0.001) for dy in (0, 0.001)]
    x0, y0, x1, y1 = shapely.total_bounds(shapely.points(corners))
    start, goal = (x0 - 2, y0 - 2), (x1 + 2, y1 + 2)  # beyond two corners, in the margin
    data = import_map(path, start, goal)
    (block,) = Scenario.from_dict(data).obstacles
    assert block.bounds == pytest.approx((x0, y0, x1, y1), abs=0.01)  # metres, not degrees
    assert 60 < x1 - x0 < 115 and 105 < y1 - y0 < 115  # 0.001° is ~111 m of latitude
    assert f"Projected lon/lat to EPSG:{epsg}" in data["description"]


def test_planar_coordinates_stay_as_they_are(tmp_path):
    planar = square_geojson(1000.0, 2000.0, side=10.0)
    path = write(tmp_path, "plan.geojson", planar)
    line = refused(path, start="999.6,1999.6", goal="1010.4,2010.4")
    assert "(1000, 2000) is not a longitude, latitude" in line and "--crs planar" in line
    for data in (
        import_map(path, (999.6, 1999.6), (1010.4, 2010.4), crs="planar"),
        import_map(
            write(
                tmp_path,
                "named.geojson",
                square_geojson(
                    1000.0,
                    2000.0,
                    side=10.0,
                    crs={"type": "name", "properties": {"name": "EPSG:3857"}},
                ),
            ),
            (999.6, 1999.6),
            (1010.4, 2010.4),
        ),
    ):
        (block,) = Scenario.from_dict(data).obstacles
        assert block.equals(box(1000, 2000, 1010, 2010)) and "Projected" not in data["description"]
    wkt = write(tmp_path, "ll.wkt", "POLYGON ((15 52, 15.001 52, 15.001 52.001, 15 52.001, 15 52))")
    data = import_map(wkt, (499_996, 5_761_040), (500_072, 5_761_140), crs="lonlat")
    assert "EPSG:32633" in data["description"]


BAD_GEO = {
    "zero bbox": (
        "b.geojson",
        square_geojson(15, 52, bbox=[15, 52, 15, 53]),
        "bbox: must be [xmin, ymin, xmax, ymax] with xmin < xmax",
    ),
    "negative bbox": ("n.geojson", square_geojson(15, 52, bbox=[16, 52, 15, 53]), "bbox: must be"),
    "huge lat": ("h.geojson", square_geojson(15, 1e308), "is not a longitude, latitude"),
    "null coordinate": (
        "null.geojson",
        '{"type": "Feature", "geometry": {"type": "Polygon", "coordinates": '
        "[[[15, 52], [15.1, null], [15.1, 52.1], [15, 52]]]}}",
        "geometry: invalid Polygon",
    ),
    "unknown crs member": (
        "crs.geojson",
        square_geojson(15, 52, crs={"type": "name", "properties": {"name": "EPSG:999999"}}),
        "crs: unknown coordinate reference system 'EPSG:999999'",
    ),
    "deep JSON": (
        "deep.geojson",
        "[" * 100_000 + "]" * 100_000,
        "nesting depth: 100,000 levels, over the limit of 64",
    ),
    "5000-digit integer": (
        "int.geojson",
        square_geojson(15, 52).replace("15,", "1" * 5000 + ",", 1),
        "geojson",
    ),
    "empty WKT polygon": ("e.wkt", "POLYGON EMPTY", "the file: empty Polygon"),
    "empty WKT collection": ("c.wkt", "GEOMETRYCOLLECTION EMPTY", "GeometryCollection is not"),
}


@pytest.mark.parametrize("case", sorted(BAD_GEO))
def test_degenerate_geojson_and_wkt_exit_2(tmp_path, case):
    name, text, message = BAD_GEO[case]
    assert message in refused(write(tmp_path, name, text))


def test_huge_planar_coordinates_are_refused(tmp_path):
    wkt = write(tmp_path, "far.wkt", "POLYGON ((0 0, 1e308 0, 1e308 1e308, 0 0))")
    assert "above the limit of 1e+09" in refused(wkt, start="0.1,0.1", goal="0.2,0.2")


def test_a_polygon_of_a_million_vertices_is_refused_within_seconds(tmp_path):
    n = 1_000_000
    ring = [
        [round(math.cos(2 * math.pi * k / n), 7), round(math.sin(2 * math.pi * k / n), 7)]
        for k in range(n)
    ]
    ring.append(ring[0])
    path = write(
        tmp_path, "million.geojson", json.dumps({"type": "Polygon", "coordinates": [ring]})
    )
    line = refused(path, "--crs", "planar", start="-1.05,0", goal="1.05,0")
    assert f"{n + 1} vertices, above the limit of" in line


def test_crs_option_is_checked(tmp_path):
    path = write(tmp_path, "b.geojson", square_geojson(15, 52))
    assert "--crs: unknown coordinate reference system 'nowhere'" in refused(
        path, "--crs", "nowhere"
    )
    assert "--crs applies to .geojson, .wkt maps only" in refused(
        write(tmp_path, "p.svg", SVG.format(PAGE, PILLAR)), "--crs", "planar"
    )


# -- --bounds and --margin ----------------------------------------------------------------------

EDGE_WORLD = SVG.format(PAGE, '<rect x="5" y="5" width="10" height="10"/>')


def test_starts_on_or_beyond_the_page_edge_need_bounds_or_margin(tmp_path):
    """Bench-MR's polygon worlds start their robots on or beyond the SVG page's edge."""
    world = write(tmp_path, "edge.svg", EDGE_WORLD)
    line = refused(world, start="0,-10", goal="21,-10")  # on the left edge, beyond the right
    assert "start: (0, -10) is not strictly inside the map's extent [0, -20, 20, 0]" in line
    assert "--bounds X0,Y0,X1,Y1" in line and "--margin D" in line
    out = tmp_path / "m.json"
    res = runner.invoke(
        app,
        [
            "import",
            str(world),
            "--start",
            "0,-10",
            "--goal",
            "21,-10",
            "--margin",
            "2",
            "--out",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    assert Scenario.load(out).bounds == (-2, -22, 22, 2)
    data = import_map(world, (0, -10), (21, -10), bounds=(-1, -21, 23, 1))
    assert data["bounds"] == [-1, -21, 23, 1]
    assert import_map(world, (0, -10), (21, -10), bounds=(-1, -21, 21.5, 1), margin=1)[
        "bounds"
    ] == [
        -2,
        -22,
        22.5,
        2,
    ]


def test_margin_widens_every_format():
    data = import_map(MAPS / "grid.map", (0.5, -5.5), (10.5, -5.5), margin=1)  # goal past the edge
    grid = import_map(MAPS / "grid.map", (0.5, -5.5), (9.5, -5.5))
    x0, y0, x1, y1 = grid["bounds"]
    assert data["bounds"] == [x0 - 1, y0 - 1, x1 + 1, y1 + 1]


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--bounds", "5,5,1,1"], "--bounds must be X0,Y0,X1,Y1 with X0 < X1, Y0 < Y1"),
        (["--bounds", "0,0,1"], "--bounds '0,0,1': expected X0,Y0,X1,Y1"),
        (["--bounds", "0,0,nan,1"], "expected X0,Y0,X1,Y1 with four finite numbers"),
        (["--margin", "-1"], "--margin must be a number >= 0"),
        (["--margin", "nan"], "--margin must be a number >= 0"),
    ],
)
def test_bad_bounds_and_margin_exit_2(tmp_path, options, message):
    world = write(tmp_path, "edge.svg", EDGE_WORLD)
    out = tmp_path / "o.json"
    res = runner.invoke(
        app,
        ["import", str(world), "--start", "1,-1", "--goal", "19,-19", "--out", str(out), *options],
    )
    assert res.exit_code == 2 and message in res.stderr and res.stderr.count("\n") == 1, res.output


def test_a_fifo_as_map_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.svg"
    os.mkfifo(fifo)
    assert "not a regular file" in refused(fifo)


def test_obstacles_beyond_a_narrower_bounds_still_import(tmp_path):
    world = write(tmp_path, "edge.svg", EDGE_WORLD)
    data = import_map(world, (1, -1), (4, -4), bounds=(0, -10, 10, 0))
    (block,) = Scenario.from_dict(data).obstacles
    assert block.equals(Polygon(box(5, -15, 15, -5).exterior.coords))
    assert not Point(1, -1).within(shapely.union_all(list(Scenario.from_dict(data).obstacles)))


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        (
            "wide.svg",
            SVG.format(
                PAGE, '<path d="M 1 1 L 3 3" stroke="black" stroke-width="1e308"/>' + PILLAR
            ),
            "<path> stroke-width 1e+308 is beyond 1e+09",
        ),
        (
            "far.svg",
            SVG.format(PAGE, '<circle cx="1e308" cy="1" r="1"/>'),
            "<circle> has a coordinate beyond",
        ),
        (
            "point.geojson",
            '{"type": "Polygon", "coordinates": [[[0, 0], [0, 0], [0, 0], [0, 0]]]}',
            "extent [166021.4431, 0, 166021.4431, 0] has no area",
        ),
    ],
)
def test_overflowing_widths_coordinates_and_empty_extents_exit_2(tmp_path, name, text, message):
    assert message in refused(write(tmp_path, name, text))


# -- any file from a hostile grammar: a scenario or one clean refusal ---------------------------

NUMBERS = st.sampled_from(
    ["0", "1", "-1", "7.5", "1e308", "-1e308", "NaN", "abc", "", "50%", "3mm"]
)
SVG_ATTRS = {
    "rect": ("x", "y", "width", "height", "rx"),
    "circle": ("cx", "cy", "r"),
    "line": ("x1", "y1", "x2", "y2"),
    "path": ("d",),
    "use": ("href",),
    "g": (),
}
PAINT = st.sampled_from(
    ['fill="none"', 'stroke="black"', 'stroke-width="-2"', 'stroke-linecap="round"', ""]
)


@st.composite
def hostile_svg(draw) -> str:
    body = []
    for k in range(draw(st.integers(1, 6))):
        tag = draw(st.sampled_from(sorted(SVG_ATTRS)))
        attrs = [f'id="e{k}"', draw(PAINT)]
        for name in SVG_ATTRS[tag]:
            if name == "d":
                value = draw(
                    st.sampled_from(
                        ["M 1 1 L 5 5 Z", "M 1 1 C", "M 1 1 L 1e308 2", "q 1 1 2 2", "Z"]
                    )
                )
            elif name == "href":
                value = f"#e{draw(st.integers(0, 6))}"
            else:
                value = draw(NUMBERS)
            attrs.append(f'{name}="{value}"')
        body.append(f"<{tag} {' '.join(attrs)}/>" if tag != "g" else f"<g {attrs[0]}>")
    body += ["</g>"] * sum(b.startswith("<g ") for b in body)
    viewbox = draw(
        st.sampled_from(['viewBox="0 0 20 20"', 'viewBox="0 0 0 20"', 'width="20" height="20"', ""])
    )
    return SVG.format(viewbox, "".join(body) + PILLAR)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(text=hostile_svg())
def test_any_hostile_svg_imports_or_is_refused_cleanly(tmp_path, text):
    path = write(tmp_path, "h.svg", text)
    try:
        data = import_map(path, (19, -1), (19, -19))
    except MapError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc)
    else:
        assert Scenario.from_dict(data).obstacles


COORDS = st.sampled_from(
    [0, 0.5, 1, -1, 15.0001, 52.0001, 91, -181, 1e308, -1e308, None, "x", 10**400]
)


@st.composite
def hostile_geojson(draw) -> str:
    ring = [[draw(COORDS), draw(COORDS)] for _ in range(draw(st.integers(0, 5)))]
    members = {"type": draw(st.sampled_from(["Polygon", "MultiPolygon", "Point"]))}
    members["coordinates"] = [ring] if members["type"] != "MultiPolygon" else [[ring]]
    if draw(st.booleans()):
        members["bbox"] = [draw(COORDS) for _ in range(draw(st.integers(3, 4)))]
    return json.dumps(members)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(text=hostile_geojson(), crs=st.sampled_from([None, "planar", "lonlat"]))
def test_any_hostile_geojson_imports_or_is_refused_cleanly(tmp_path, text, crs):
    path = write(tmp_path, "h.geojson", text)
    try:
        import_map(path, (0.25, 0.25), (0.75, 0.75), crs=crs)
    except MapError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc)
