"""Map importers (navopt.importers, `navopt import`) and obstacles with holes.

The maps in tests/data/maps are hand-built; the shapes each one must give are spelled out here
in workspace coordinates (SVG and MovingAI: y ↦ −y; ROS: the map frame).
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from shapely.geometry import Point, Polygon, box
from typer.testing import CliRunner

from navopt.cli import app
from navopt.evaluation.metrics import measure, weighted_fitness
from navopt.evaluation.navigator import Path as NavPath
from navopt.geometry.optimum import shortest_path
from navopt.geometry.workspace import point_in_obstacle
from navopt.importers import MapError, import_map
from navopt.importers.fitting import RASTER
from navopt.importers.fitting import measure as measure_map
from navopt.scenario import Scenario, ScenarioError

ROOT = Path(__file__).resolve().parents[1]
MAPS = Path(__file__).resolve().parent / "data" / "maps"
runner = CliRunner()


def obstacles_of(path: Path, start, goal, **kw) -> tuple[dict, tuple[Polygon, ...]]:
    data = import_map(path, start, goal, **kw)
    return data, Scenario.from_dict(data).obstacles


def same_shapes(found, expected, tol=1e-9) -> bool:
    """Equal as sets of polygons: one-to-one, each pair differing by at most `tol` in area."""
    if len(found) != len(expected):
        return False
    left = list(found)
    for want in expected:
        match = [p for p in left if p.symmetric_difference(want).area <= tol]
        if not match:
            return False
        left.remove(match[0])
    return True


def holed(shell, *holes) -> Polygon:
    return Polygon(shell.exterior.coords, [h.exterior.coords for h in holes])


# -- each format --------------------------------------------------------------------------------


def test_svg_applies_transforms_flattens_curves_and_repairs_rings():
    # the fills only: its three strokes as walls are tests/test_import_svg_geo.py's
    data, found = obstacles_of(MAPS / "world.svg", (1, -1), (39, -29), strokes="ignore")
    assert data["bounds"] == [0.0, -30.0, 40.0, 0.0]  # the viewBox in user units, not mm or px
    exact = [
        box(10, -7, 14, -5),  # rect scale(2) inside a translated group
        holed(box(20, -8, 26, -2), box(22, -6, 24, -4)),  # relative path, inner ring = hole
        Polygon([(30, -20), (33, -23), (30, -26)]),  # the bow-tie polygon, repaired in two
        Polygon([(36, -20), (33, -23), (36, -26)]),
        box(2, -4, 6, -2),  # closed twice, with a collinear vertex
    ]
    circle = Point(5, -20).buffer(2, quad_segs=64)
    bump = [p for p in found if p.bounds[0] == 10 and p.bounds[1] == -20]
    assert len(found) == 7 and len(bump) == 1
    assert same_shapes([p for p in found if p.area in (8.0, 32.0, 9.0)], exact)
    assert len(next(p for p in found if p.bounds == (2, -4, 6, -2)).exterior.coords) == 5
    (disc,) = [p for p in found if p.distance(Point(5, -20)) == 0]
    assert disc.symmetric_difference(circle).area < 0.03  # 64 chords of a circle of area 12.6
    assert np.allclose(bump[0].bounds, (10, -20, 14, -17))  # the cubic's apex at t = 1/2


def test_movingai_cells_become_exact_polygons_with_a_hole():
    data, found = obstacles_of(MAPS / "grid.map", (0.5, -5.5), (9.5, -5.5))
    assert data["bounds"] == [0.0, -6.0, 10.0, 0.0]
    expected = [
        holed(box(1, -4, 4, -1), box(2, -3, 3, -2)),  # a ring of '@' around a free cell
        box(6, -3, 7, -1),  # 'T'
        box(6, -5, 9, -4),  # 'O', 'O', 'W'
    ]
    assert same_shapes(found, expected, tol=0.0)
    assert all(len(p.exterior.coords) == 5 for p in found)  # merged runs, no collinear vertices


def test_diagonal_cells_are_joined_so_no_path_slips_between_them(tmp_path):
    grid = tmp_path / "diagonal.map"
    grid.write_text("type octile\nheight 3\nwidth 3\nmap\n@..\n.@.\n..@\n")
    _, (wall,) = obstacles_of(grid, (1.5, -0.5), (2.5, -1.5))  # one obstacle, not three
    assert wall.contains(box(0, -1, 1, 0)) and wall.contains(box(2, -3, 3, -2))
    assert wall.area == pytest.approx(3 + 2 * (1 / 64) ** 2)  # two joints, half in free cells
    with pytest.raises(MapError, match="cannot be reached"):
        import_map(grid, (1.5, -0.5), (0.5, -1.5))  # free cells that touch only at a corner
    with pytest.raises(MapError, match="cannot be reached"):
        import_map(grid, (0.5, -2.5), (2.5, -0.5))  # across the diagonal wall


def test_movingai_resolution_scales_cells():
    data, found = obstacles_of(MAPS / "grid.map", (1, -11), (19, -11), resolution=2.0)
    assert data["bounds"] == [0.0, -12.0, 20.0, 0.0]
    assert any(p.equals(box(12, -6, 14, -2)) for p in found)


def test_ros_map_reads_thresholds_as_map_server():
    data, found = obstacles_of(MAPS / "room.yaml", (-0.75, -0.25), (2.75, 0.25))
    assert data["bounds"] == [-1.0, -2.0, 3.0, 0.5]
    expected = [
        box(-0.5, -1, 0.5, 0),  # value 0: occupied
        box(1.5, -1, 2, 0),  # 205: unknown, blocked
        box(2, -2, 2.5, -1.5),  # 100: occupancy 0.61, unknown; the 210 pixel (0.18) is free
    ]
    assert same_shapes(found, expected, tol=0.0)


def test_ros_negate_inverts_and_leaves_free_space_as_a_hole():
    _, found = obstacles_of(MAPS / "room_negate.yaml", (-0.25, -0.25), (0.25, -0.75))
    assert same_shapes(found, [holed(box(-1, -2, 3, 0.5), box(-0.5, -1, 0.5, 0))], tol=0.0)


@pytest.mark.parametrize(("mode", "blocked"), [("trinary", True), ("scale", False)])
def test_ros_alpha_counts_in_trinary_mode_only(tmp_path, mode, blocked):
    pixels = np.full((4, 4, 4), 254, dtype=np.uint8)
    pixels[0, 0] = (254, 254, 254, 0)  # white but transparent: mean 190.5 with alpha
    Image.fromarray(pixels, "RGBA").save(tmp_path / "a.png")
    (tmp_path / "a.yaml").write_text(
        f"image: a.png\nresolution: 1.0\norigin: [0, 0, 0]\nnegate: 0\n"
        f"occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: {mode}\n"
    )
    if blocked:
        _, found = obstacles_of(tmp_path / "a.yaml", (2, 2), (3.5, 0.5))
        assert same_shapes(found, [box(0, 3, 1, 4)], tol=0.0)
    else:
        with pytest.raises(MapError, match="no shapes"):
            import_map(tmp_path / "a.yaml", (2, 2), (3.5, 0.5))


@pytest.mark.parametrize("name", ["shapes.geojson", "shapes.wkt"])
def test_geojson_and_wkt_keep_holes_and_drop_duplicate_points(name):
    data, found = obstacles_of(MAPS / name, (1.5, 1.5), (16.5, 8), crs="planar")
    expected = [holed(box(2, 2, 8, 8), box(4, 4, 6, 6)), box(10, 2, 12, 4), box(14, 2, 16, 4)]
    assert same_shapes(found, expected, tol=0.0)
    if name.endswith(".geojson"):
        assert data["bounds"] == [0.0, 0.0, 20.0, 10.0]  # its bbox
    else:
        assert data["bounds"] == pytest.approx([1.3, 1.3, 16.7, 8.7])  # box + 5 % of 14 a side


def test_self_touching_ring_becomes_a_hole_that_touches_the_shell(tmp_path):
    wkt = tmp_path / "touch.wkt"
    wkt.write_text("POLYGON ((0 0, 4 0, 4 4, 2 4, 2 2, 1 3, 2 4, 0 4, 0 0))\n")  # loops at (2, 4)
    _, (found,) = obstacles_of(wkt, (-0.1, -0.1), (4.1, 4.1))
    expected = box(0, 0, 4, 4).difference(Polygon([(2, 4), (2, 2), (1, 3)]))
    assert len(found.interiors) == 1 and found.symmetric_difference(expected).area == 0


# -- the written scenario -----------------------------------------------------------------------


def test_written_scenario_is_fitted_to_the_map():
    small, _ = obstacles_of(MAPS / "grid.map", (0.5, -5.5), (9.5, -5.5))
    large, _ = obstacles_of(MAPS / "grid.map", (5, -55), (95, -55), resolution=10.0)
    assert small["model"] == large["model"] == "guided"
    for data in (small, large):
        lo, hi = data["param_bounds"]["step"]
        assert 0 < lo < hi <= 2 * data["tolerance"]
        # the robot must fit through the one-cell corridors: D1 below half their width
        assert data["param_bounds"]["d1"][1] < 0.5 * (data["bounds"][2] / 10)
    for key in ("d1", "d2", "step"):
        assert large["param_bounds"][key] == pytest.approx(
            [10 * v for v in small["param_bounds"][key]]
        )
    assert large["tolerance"] == pytest.approx(10 * small["tolerance"])
    assert small["max_steps"] == large["max_steps"]  # the same path in the same steps
    # Eq. 12 in map units: a path ten times as long, as far from the obstacles and with ten
    # times the D1 scores as its small copy does.
    powers = {"length": -1, "smoothness": 0, "min_distance": 1, "safety_distance": 1}
    for key, power in powers.items():
        assert large["weights"][key] == pytest.approx(10.0**power * small["weights"][key])
    terms = np.array([[40.0, 3.0, 1 / 0.3, 1 / 0.1]])
    scaled = terms * [10.0, 1.0, 0.1, 0.1]
    assert weighted_fitness(scaled, large["weights"]) == pytest.approx(
        weighted_fitness(terms, small["weights"]), rel=1e-12
    )


@pytest.mark.parametrize("tolerance", [1e-320, 1e-5])
def test_a_tolerance_no_step_can_reach_the_goal_with_is_refused_naming_the_least(tolerance):
    """Steps are at most 2·Tol and max_steps at most 100,000: below a tolerance that covers the
    path, the scenario could never reach its goal (and a denormal one was an OverflowError)."""
    start, goal = (0.5, -5.5), (9.5, -5.5)
    with pytest.raises(MapError, match=r"--tolerance .* give --tolerance (\S+) or more$") as e:
        import_map(MAPS / "grid.map", start, goal, tolerance=tolerance)
    least = float(re.search(r"give --tolerance (\S+) or more", str(e.value))[1])
    data = import_map(MAPS / "grid.map", start, goal, tolerance=least)
    shortest = float(re.search(r"shortest path (\S+)\.$", data["description"])[1])
    assert data["max_steps"] * data["param_bounds"]["step"][1] >= 1.5 * shortest


def test_start_inside_an_obstacle_or_outside_the_map_is_refused():
    with pytest.raises(MapError, match=r"grid\.map: start: .* obstacles\[\d\]"):
        import_map(MAPS / "grid.map", (1.5, -1.5), (9.5, -5.5))
    with pytest.raises(MapError, match=r"grid\.map: goal: .* not strictly inside the map's extent"):
        import_map(MAPS / "grid.map", (0.5, -5.5), (10.5, -5.5))
    with pytest.raises(MapError, match=r"grid\.map: goal .* cannot be reached"):
        import_map(MAPS / "grid.map", (0.5, -5.5), (2.5, -2.5))  # in the walled-in cell


# -- holes in the scenario format, the kernels and the optimum ----------------------------------

COURTYARD = {
    "name": "courtyard",
    "bounds": [0, 0, 20, 20],
    "start": [4, 10],
    "goal": [16, 10],
    "obstacles": [
        {"shell": [[0.5, 0.5], [19.5, 0.5], [19.5, 19.5], [0.5, 19.5]],
         "holes": [[[2, 2], [18, 2], [18, 18], [2, 18]]]},
        [[9, 4], [11, 4], [11, 16], [9, 16]],
    ],
}  # fmt: skip


def test_hole_round_trips_and_hole_free_obstacles_stay_bare_rings():
    sc = Scenario.from_dict(COURTYARD)
    data = sc.to_dict()
    assert set(data["obstacles"][0]) == {"shell", "holes"}
    assert isinstance(data["obstacles"][1], list)
    back = Scenario.from_dict(data)
    assert all(p.equals_exact(q, 0) for p, q in zip(back.obstacles, sc.obstacles, strict=True))
    for file in sorted((ROOT / "scenarios").glob("*.json")):
        raw = json.loads(file.read_text())
        assert all(isinstance(o, list) for o in Scenario.load(file).to_dict()["obstacles"])
        assert len(raw["obstacles"]) == len(Scenario.load(file).obstacles)


def test_bad_holes_are_refused_with_their_place():
    outside = {"shell": [[0, 0], [4, 0], [4, 4], [0, 4]], "holes": [[[5, 5], [6, 5], [6, 6]]]}
    short = {"shell": [[0, 0], [4, 0], [4, 4], [0, 4]], "holes": [[[1, 1], [2, 1]]]}
    for obstacle, where in ((outside, "obstacles[0]: holes do not fit"), (short, "holes[0]")):
        with pytest.raises(ScenarioError, match=re.escape(where)):
            Scenario.from_dict({**COURTYARD, "obstacles": [obstacle]})
    with pytest.raises(ScenarioError, match=re.escape("obstacles[0].shell: missing")):
        Scenario.from_dict({**COURTYARD, "obstacles": [{"holes": []}]})


def test_kernels_see_the_hole():
    sc = Scenario.from_dict(COURTYARD)
    e = sc.edges
    assert e.offsets.tolist() == [0, 8, 12]
    assert point_in_obstacle(1.0, 10.0, e.segments, e.offsets, 0)  # in the solid frame
    assert not point_in_obstacle(4.0, 10.0, e.segments, e.offsets, 0)  # in the courtyard
    inside = measure(sc, NavPath(np.array([[4.0, 10.0], [4.0, 14.0]]), True, False, 1))
    assert inside["collisions"] == 0 and inside["d_min"] == pytest.approx(2.0)
    out = measure(sc, NavPath(np.array([[4.0, 10.0], [1.0, 10.0]]), False, False, 1))
    assert out["collisions"] == 1  # leaving the courtyard crosses the hole's edge


def test_the_optimum_stays_in_the_hole():
    path = shortest_path(Scenario.from_dict(COURTYARD))
    assert path.length == pytest.approx(2 * math.hypot(5, 6) + 2)  # over the wall's end
    assert all(2 <= y <= 18 for _, y in path.points)


def test_raster_measures_agree_with_the_exact_ones():
    sc = Scenario.from_dict(COURTYARD)
    found = measure_map(sc)
    pixel = 20 / RASTER
    assert found.bottleneck == pytest.approx(1.0, abs=2 * pixel)  # the 2-wide gaps at the ends
    assert found.shortest == pytest.approx(shortest_path(sc).length, rel=0.02)


def rooms(side=200.0, wall=0.2, door=2.0, n=4) -> Scenario:
    """n × n rooms on a side of `side`, walls `wall` thick with a door of `door` in each wall
    of each room: walls thinner than the raster's pixel (200 / RASTER = 0.39)."""
    room, obstacles = side / n, []
    for k in range(1, n):
        c = k * room
        for j in range(n):
            middle = j * room + room / 2
            for lo, hi in ((j * room, middle - door / 2), (middle + door / 2, (j + 1) * room)):
                obstacles.append(box(c - wall / 2, lo, c + wall / 2, hi))
                obstacles.append(box(lo, c - wall / 2, hi, c + wall / 2))
    return Scenario.from_dict(
        {"name": "rooms", "bounds": [0, 0, side, side], "start": [10, 10],
         "goal": [side - 10, side - 10],
         "obstacles": [list(o.exterior.coords)[:-1] for o in obstacles]}
    )  # fmt: skip


def test_walls_thinner_than_a_pixel_still_block_the_raster():
    """Pixel centres alone fall on either side of a 0.2-thick wall: the raster saw no walls,
    a bottleneck of 34 and a route of 254.6, shorter than the optimum through the doors."""
    sc = rooms()
    assert 200 / RASTER > 0.2
    found = measure_map(sc)
    assert found.bottleneck == pytest.approx(1.0)  # half the doors' width, snapped exactly
    optimum = shortest_path(sc).length
    assert optimum <= found.shortest <= 1.02 * optimum


def test_a_bottleneck_whose_exact_buffers_are_over_their_limit_keeps_the_rasters(monkeypatch):
    sc = rooms()
    monkeypatch.setenv("NAVOPT_MAX_BUFFER_PAIRS", "1")
    found = measure_map(sc)  # the exact bisection's buffers are refused: no error
    assert found.bottleneck != 1.0 and found.bottleneck == pytest.approx(1.0, abs=2 * 200 / RASTER)


# -- bad files through the command line ---------------------------------------------------------

BOMB = """<?xml version="1.0"?>
<!DOCTYPE svg [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">
<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;"><!ENTITY d "&c;&c;&c;&c;&c;&c;&c;&c;&c;&c;">
<!ENTITY e "&d;&d;&d;&d;&d;&d;&d;&d;&d;&d;"><!ENTITY f "&e;&e;&e;&e;&e;&e;&e;&e;&e;&e;">
<!ENTITY g "&f;&f;&f;&f;&f;&f;&f;&f;&f;&f;"><!ENTITY h "&g;&g;&g;&g;&g;&g;&g;&g;&g;&g;">]>
<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 10 10"><text>&h;</text></svg>
"""
EXTERNAL = """<?xml version="1.0"?>
<!DOCTYPE svg [<!ENTITY x SYSTEM "file:///etc/passwd">]>
<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 10 10"><text>&x;</text></svg>
"""
GRID = "type octile\nheight 2\nwidth 3\nmap\n"
ROS = "image: {image}\nresolution: {res}\norigin: [0, 0, 0]\nnegate: 0\n"
ROS += "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
WORLD = (MAPS / "world.svg").read_text()

BAD = {
    "entity bomb": ("bomb.svg", BOMB, "entity definitions are refused"),
    "external entity": ("external.svg", EXTERNAL, "refused"),
    "truncated": ("cut.svg", WORLD[: len(WORLD) // 2], "not well-formed XML"),
    "binary": ("binary.svg", bytes(range(256)) * 4, "not well-formed XML"),
    "no shapes": (
        "empty.svg",
        '<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 10 10">'
        '<rect width="10" height="10" fill="none"/></svg>',
        "no shapes",
    ),
    "grid size mismatch": ("size.map", GRID + "...\n..\n", "line 6: 2 cells, width is 3"),
    "too few rows": ("rows.map", GRID + "...\n", "height is 2 but the map has 1 rows"),
    "unknown cell": ("cell.map", GRID + "...\n.x.\n", "line 6 column 2: unknown cell 'x'"),
    "missing image": ("noimage.yaml", ROS.format(image="gone.pgm", res=0.1), "gone.pgm not found"),
    "negative resolution": (
        "negres.yaml",
        ROS.format(image="room.pgm", res=-0.1),
        "resolution: must be > 0",
    ),
    "unknown format": ("map.bmp", "BM", "unknown map format '.bmp'"),
    "malformed SVG attribute": (
        "attr.svg",
        '<svg xmlns="http://www.w3.org/2000/svg"><rect width="2" height="2" '
        'transform="rotate(x)"/></svg>',
        "cannot read the SVG",
    ),
    "non-finite SVG": (
        "inf.svg",
        '<svg xmlns="http://www.w3.org/2000/svg"><rect width="1e999" height="2"/></svg>',
        "<rect> has a non-finite coordinate",
    ),
    "non-finite GeoJSON": (
        "nan.geojson",
        '{"type": "Polygon", "coordinates": [[[0, 0], [3, 0], [NaN, 5]]]}',
        "NaN is not a JSON number",
    ),
    "not a polygon": (
        "point.geojson",
        '{"type": "Point", "coordinates": [1, 2]}',
        "Point is not a Polygon or MultiPolygon",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_files_exit_2_with_one_line_and_leave_out_untouched(tmp_path, case):
    name, content, message = BAD[case]
    shutil.copy(MAPS / "room.pgm", tmp_path / "room.pgm")
    bad = tmp_path / name
    bad.write_bytes(content if isinstance(content, bytes) else content.encode())
    out = tmp_path / "out.json"
    out.write_text("keep me")
    res = runner.invoke(
        app, ["import", str(bad), "--start", "1,1", "--goal", "2,2", "--out", str(out)]
    )
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and message in lines[0], res.stderr
    assert "Traceback" not in res.output
    assert out.read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["room.pgm", name, "out.json"])


def test_start_inside_an_obstacle_exits_2_and_leaves_out_untouched(tmp_path):
    out = tmp_path / "out.json"
    out.write_text("keep me")
    args = ["import", str(MAPS / "grid.map"), "--start", "1.5,-1.5", "--goal", "9.5,-5.5"]
    res = runner.invoke(app, [*args, "--out", str(out)])
    assert res.exit_code == 2
    assert res.stderr.count("\n") == 1 and "grid.map: start:" in res.stderr
    assert out.read_text() == "keep me"


@pytest.mark.parametrize("point", ["1;2", "1_0,-1", "\uff15,-1", "nan,-1"])
def test_bad_point_option_is_a_usage_error(tmp_path, point):
    """Only ASCII decimal numbers: float() reads 1_0 as 10 and a full-width 5 as 5."""
    args = ["import", str(MAPS / "grid.map"), "--start", point, "--goal", "9.5,-5.5"]
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "o.json")])
    assert res.exit_code == 2 and f"--start {point!r}: expected X,Y" in res.stderr
    res = runner.invoke(app, [*args[:3], "0.5,-0.5", *args[4:], "--bounds", "0,-6,1_0,0",
                              "--out", str(tmp_path / "o.json")])  # fmt: skip
    assert res.exit_code == 2 and "--bounds '0,-6,1_0,0': expected" in res.stderr


def test_import_command_writes_a_loadable_scenario_in_a_real_process(tmp_path):
    exe = shutil.which("navopt")
    assert exe is not None
    out = tmp_path / "world.json"
    args = [exe, "import", str(MAPS / "world.svg"), "--start", "1,-1", "--goal", "39,-29"]
    args += ["--out", str(out), "--name", "world"]
    done = subprocess.run(
        args, capture_output=True, text=True, timeout=120, env={**os.environ, "COLUMNS": "200"}
    )
    assert done.returncode == 0, done.stderr
    sc = Scenario.load(out)
    assert sc.name == "world" and sc.model == "guided" and len(sc.obstacles) == 10  # 3 walls
    assert str(out) in done.stdout

    bomb = tmp_path / "bomb.svg"
    bomb.write_text(BOMB)
    args[2] = str(bomb)
    done = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and str(bomb) in done.stderr
    assert Scenario.load(out).name == "world"  # the earlier output is still there, untouched


@pytest.mark.parametrize(
    ("image", "make", "says"),
    [
        ("gone.png", None, "image: gone.png not found"),
        ("text.png", "text", "image: cannot read text.png: not an image format Pillow knows"),
        ("folder", "dir", "image: folder: cannot read file: it is a directory"),
    ],
)
def test_a_bad_ros_image_is_named_once_as_the_yaml_gives_it(tmp_path, image, make, says):
    """The YAML's path opens the line; the image's is not repeated after it, and no Python
    object (Pillow's "<_io.BufferedReader name=3>") reaches it."""
    if make == "text":
        (tmp_path / image).write_text("not an image")
    elif make == "dir":
        (tmp_path / image).mkdir()
    yaml = tmp_path / "bad.yaml"
    yaml.write_text(ROS.format(image=image, res=0.1))
    res = runner.invoke(
        app,
        ["import", str(yaml), "--start", "1,1", "--goal", "2,2", "--out", str(tmp_path / "o.json")],
    )
    assert res.exit_code == 2, res.output
    (line,) = res.stderr.strip().splitlines()
    assert line == f"error: {yaml}: {says}" or line.startswith(f"error: {yaml}: {says}"), line
    assert line.count(str(tmp_path)) == 1 and "<" not in line


def test_out_may_not_be_the_ros_maps_image_by_any_name(tmp_path):
    """The image is the import's input too: writing --out over it (the atomic rename
    replaced it, also through a symlink) destroyed the map."""
    shutil.copy(MAPS / "room.pgm", tmp_path / "room.pgm")
    shutil.copy(MAPS / "room.yaml", tmp_path / "room.yaml")
    image = (tmp_path / "room.pgm").read_bytes()
    (tmp_path / "link.json").symlink_to(tmp_path / "room.pgm")
    for out in ("room.pgm", "link.json"):
        args = ["import", str(tmp_path / "room.yaml"), "--start", "-0.75,-0.25", "--goal"]
        res = runner.invoke(app, [*args, "2.75,0.25", "--out", str(tmp_path / out)])
        assert res.exit_code == 2, res.output
        assert f"is the map's image {tmp_path / 'room.pgm'}; refusing" in res.stderr
        assert (tmp_path / "room.pgm").read_bytes() == image


@pytest.mark.parametrize(
    ("goal", "tolerance", "says"),
    [
        ((-0.75, -0.25), None, "--start and --goal: the same point"),
        ((-0.72, -0.25), None, "the fitted tolerance 0.05 reaches from the goal to the start"),
        ((2.75, 0.25), 4.0, "--tolerance 4 reaches from the goal to the start (3.536 apart)"),
    ],
)
def test_a_tolerance_that_reaches_the_start_is_refused(tmp_path, goal, tolerance, says):
    """The robot would arrive before its first step: solve reported a path of length 0,
    reached and 1.000 times the optimum."""
    with pytest.raises(MapError, match=re.escape(says)):
        import_map(MAPS / "room.yaml", (-0.75, -0.25), goal, tolerance=tolerance)


def test_a_wide_margin_keeps_every_obstacle():
    """Slivers are dropped by the map's own area, not the widened workspace's: --margin 30000
    dropped a maze's walls, and 1e8 all of them ('no shapes')."""
    plain = import_map(MAPS / "grid.map", (0.5, -0.5), (9.5, -5.5))
    wide = import_map(MAPS / "grid.map", (0.5, -0.5), (9.5, -5.5), margin=50_000, tolerance=0.25)
    assert wide["bounds"] == [-50_000, -50_006, 50_010, 50_000]
    assert wide["obstacles"] == plain["obstacles"]


def test_the_import_summary_escapes_the_maps_file_name(tmp_path):
    """The description names the file: a newline in it forged a second output line."""
    forged = tmp_path / "a\nerror: forged\x07.map"
    shutil.copy(MAPS / "grid.map", forged)
    args = ["import", str(forged), "--start", "0.5,-0.5", "--goal", "9.5,-5.5", "--out"]
    res = runner.invoke(app, [*args, str(tmp_path / "o.json")])
    assert res.exit_code == 0, res.output
    assert len(res.stdout.splitlines()) == 2 and "\x07" not in res.stdout


def test_ros_numbers_with_an_exponent_read_as_map_server_reads_them(tmp_path):
    """YAML 1.2 floats such as 5e-1 (PyYAML's YAML 1.1 takes them for strings) are numbers to
    map_server, and to the import."""
    shutil.copy(MAPS / "room.pgm", tmp_path / "room.pgm")
    text = (MAPS / "room.yaml").read_text()
    exp = text.replace("resolution: 0.5", "resolution: 5e-1").replace(
        "[-1.0, -2.0,", "[-1e0, -2E0,"
    )
    assert exp.count("e") == text.count("e") + 2
    (tmp_path / "room.yaml").write_text(text)
    (tmp_path / "exp.yaml").write_text(exp)
    a, b = (
        import_map(tmp_path / f"{n}.yaml", (-0.75, -0.25), (2.75, 0.25)) for n in ("room", "exp")
    )
    assert a["obstacles"] == b["obstacles"] and a["bounds"] == b["bounds"]


def test_a_ros_scenario_is_named_after_its_yaml_file(tmp_path):
    shutil.copy(MAPS / "room.pgm", tmp_path / "room.pgm")
    for stem in ("ward_b", "map"):
        shutil.copy(MAPS / "room.yaml", tmp_path / f"{stem}.yaml")
        spec = import_map(tmp_path / f"{stem}.yaml", (-0.75, -0.25), (2.75, 0.25))
        assert spec["name"] == stem


def test_imported_bounds_are_on_their_walls_grid_in_the_summary_and_the_json(tmp_path):
    """navigation2's depot is 604 × 307 pixels of 0.05 m: bounds of 30.2 × 15.35, where its
    walls end, not the float products 30.200000000000003 × 15.350000000000001, whose sliver
    beside the walls was a part of its own (Willow Garage's, at stop 26)."""
    depot = Path(__file__).resolve().parent.parent / "benchmarks" / "data" / "depot.yaml"
    out = tmp_path / "depot.json"
    res = runner.invoke(
        app, ["import", str(depot), "--start", "19.2,4.1", "--goal", "2,2", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert "bounds [0, 0, 30.2, 15.35]," in res.stdout and "000000" not in res.stdout
    spec = json.loads(out.read_text())
    assert spec["bounds"] == [0.0, 0.0, 30.2, 15.35] and 604 * 0.05 == 30.200000000000003
    walls = Scenario.from_dict(spec).obstacles
    assert (max(o.bounds[2] for o in walls), max(o.bounds[3] for o in walls)) == (30.2, 15.35)
    res = runner.invoke(app, ["validate", str(out)])
    assert "30.2×15.35 workspace" in res.stdout and "start (19.2, 4.1) → goal (2, 2)" in res.stdout
