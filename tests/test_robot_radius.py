"""A robot with a body (the scenario's `robot_radius` R): collision and clearance count from its
disc, a start or goal nearer than R is bad input, the optimum is the disc's, the planners and
the solver keep R, the importer fits its settings to the disc; and the one-cell-aisle bottleneck
is measured exactly where the raster is too coarse."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from conftest import SCENARIO_DIR
from test_spatial import random_paths
from typer.testing import CliRunner

from navopt.algorithms.termination import StopRule
from navopt.cli import app
from navopt.evaluation.metrics import clearance_inputs, measure, polyline_clearance
from navopt.evaluation.navigator import Path as NavPath
from navopt.geometry.optimum import optimal_length
from navopt.importers import MapError, import_map
from navopt.importers.fitting import measure as fitted_measures
from navopt.models.guided import MARGIN_PER_D2, guide_of
from navopt.planners import Budget, plan
from navopt.scenario import Scenario, ScenarioError
from navopt.solver import solve

AISLES = Path(__file__).parent / "data" / "maps" / "aisles.map"  # 320 × 15 cells, 1-cell aisles
AISLE_ENDS = (5.5, -7.5), (314.5, -7.5)


def door(radius: float, width: float = 0.8, **extra) -> Scenario:
    """A wall across a 20 × 10 room with a door of `width` in it, for a robot of `radius`."""
    lo, hi = 5 - width / 2, 5 + width / 2
    return Scenario.from_dict(
        {
            "name": "door",
            "bounds": [0, 0, 20, 10],
            "start": [2, 5],
            "goal": [18, 5],
            "obstacles": [
                [[9, 0], [11, 0], [11, lo], [9, lo]],
                [[9, hi], [11, hi], [11, 10], [9, 10]],
            ],
            "robot_radius": radius,
            **extra,
        }
    )


def _centre_distance(scenario: Scenario, points) -> float:
    return float(shapely.LineString(points).distance(shapely.union_all(scenario.obstacles)))


def _reference(scenario: Scenario, pts: np.ndarray):
    """(collisions, d_min, mean_clearance) of the paper model for the disc, from shapely."""
    radius = scenario.robot_radius
    blocked = shapely.union_all(scenario.obstacles)
    room = shapely.box(*scenario.bounds)
    inner = shapely.box(*np.add(scenario.bounds, [radius, radius, -radius, -radius]))
    segments = shapely.linestrings(np.stack([pts[:-1], pts[1:]], axis=1))
    gaps = shapely.distance(segments, blocked)
    ends_out = ~shapely.covers(inner, shapely.points(pts[:-1])) | ~shapely.covers(
        inner, shapely.points(pts[1:])
    )
    close = gaps < radius
    collisions = int((close | ends_out | ~shapely.covers(room, segments)).sum())
    d_min = 0.0 if close.any() else max(float(gaps.min()) - radius, 0.0)
    mean = float(shapely.distance(shapely.points(pts), blocked.boundary).mean()) - radius
    return collisions, d_min, mean


@pytest.mark.parametrize("name", ["door", "env2"])
def test_collision_and_clearance_count_from_the_disc(name):
    if name == "door":
        sc = door(0.3)
    else:
        env2 = Scenario.load(SCENARIO_DIR / "env2.json").to_dict()
        sc = Scenario.from_dict({**env2, "robot_radius": 0.3})
    inputs = clearance_inputs(sc)
    assert inputs[-1] == 0.3
    hits = free = 0
    for pts in random_paths(sc, 120, seed=3)[:-1]:  # the last is a single point
        collisions, d_min, mean = polyline_clearance(pts, len(pts), *inputs)
        want = _reference(sc, pts)
        assert collisions == want[0]
        assert d_min == pytest.approx(want[1], abs=1e-9)
        if not collisions:
            assert mean == pytest.approx(want[2], abs=1e-9)
        hits += collisions > 0
        free += collisions == 0
    assert hits >= 10 and free >= 10


def test_a_path_that_clears_a_point_but_not_the_disc_collides():
    sc = door(0.0, width=2.0)
    through = np.array([[2.0, 5.0], [18.0, 5.0]])  # 1 from both door posts
    assert measure(sc, NavPath(through, True, False, 1))["collisions"] == 0
    wide = door(0.9, width=2.0)
    assert measure(wide, NavPath(through, True, False, 1))["d_min"] == pytest.approx(0.1)
    tight = door(0.45, width=0.8)  # 0.4 from the posts
    row = measure(tight, NavPath(through, True, False, 1))
    assert row["collisions"] == 1 and row["d_min"] == 0.0
    skim = np.array([[2.0, 5.0], [5.0, 9.8], [8.0, 5.0]])  # 0.2 below the top wall
    assert measure(door(0.3), NavPath(skim, False, False, 2))["collisions"] == 2


@pytest.mark.parametrize(
    ("where", "point"),
    [("start", [9.5 - 0.8, 2]), ("goal", [18, 9.7]), ("start", [0.2, 5])],
)
def test_a_start_or_goal_nearer_than_the_radius_is_bad_input(where, point, tmp_path):
    data = {**door(0.0).to_dict(), where: point, "robot_radius": 0.5}
    with pytest.raises(ScenarioError, match=rf"^x\.json: {where}: .*closer than robot_radius 0\.5"):
        Scenario.from_dict(data, source="x.json")
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    out = CliRunner().invoke(app, ["validate", str(path)])
    assert out.exit_code == 2, out.output
    assert f"{where}: " in out.output and "robot_radius" in out.output
    assert len(out.output.strip().splitlines()) == 1 and "Traceback" not in out.output


def test_radius_zero_is_the_point_robot_and_the_key_round_trips():
    point = door(0.0)
    assert "robot_radius" not in point.to_dict()
    disc = door(0.25)
    assert disc.to_dict()["robot_radius"] == 0.25
    assert Scenario.from_dict(disc.to_dict()).robot_radius == 0.25
    with pytest.raises(ScenarioError, match="robot_radius"):
        door(-0.1)


def test_the_optimum_is_the_discs_around_a_square():
    """Start and goal level with a square's centre: the disc goes round two corners on circles
    of radius R, tangent in, a quarter-ish arc, the side, an arc and tangent out."""
    radius = 1.0
    sc = Scenario.from_dict(
        {
            "name": "square",
            "bounds": [0, 0, 20, 20],
            "start": [2, 10],
            "goal": [18, 10],
            "obstacles": [[[8, 8], [12, 8], [12, 12], [8, 12]]],
            "robot_radius": radius,
        }
    )
    d = math.hypot(8 - 2, 12 - 10)  # start to the corner (8, 12)
    turn = math.atan2(12 - 10, 8 - 2) + math.asin(radius / d)  # tangent heading = arc's angle
    exact = 2 * (math.sqrt(d * d - radius * radius) + radius * turn) + 4
    assert 2 * d + 4 < exact  # the disc's way is longer than the point's
    length = optimal_length(sc)
    assert exact * (1 - 1e-3) < length <= exact * (1 + 1e-12)


def test_the_planner_keeps_the_radius_and_a_door_narrower_than_the_disc_fails():
    budget = Budget(iterations=2000)
    passable = door(0.3, width=1.2)
    result = plan(passable, "ompl-rrtconnect", seed=1, budget=budget)
    assert result.reached and not result.collision, result.status
    centre = _centre_distance(passable, result.path)
    assert centre >= 0.3 - 1e-9
    assert result.metrics["d_min"] == pytest.approx(centre - 0.3, abs=1e-9)
    assert result.to_dict()["length_ratio"] >= 1
    closed = plan(door(0.65, width=1.2), "ompl-rrtconnect", seed=1, budget=budget)
    assert not closed.reached and closed.to_dict()["length_ratio"] is None


@pytest.mark.parametrize("model", ["paper", "guided"])
def test_solved_paths_keep_the_radius_or_say_they_collide(model):
    stop = StopRule(max_evals=300)
    for radius, opens in ((0.3, True), (0.65, False)):
        sc = door(radius, width=1.2, model=model)
        result = solve(sc, "hgsa", seed=1, stop=stop)
        arrived = result.reached and not result.collision
        if not result.collision:
            assert _centre_distance(sc, result.path) >= radius - 1e-9
        if not opens:
            assert not arrived and result.reference["length_ratio"] is None


def test_the_importer_fits_the_disc_and_refuses_one_that_cannot_pass(tmp_path):
    point = import_map(AISLES, *AISLE_ENDS)
    disc = import_map(AISLES, *AISLE_ENDS, robot_radius=0.2)
    assert "robot_radius" not in point and disc["robot_radius"] == 0.2
    assert "bottleneck clearance 0.3," in disc["description"]  # 0.5 from the centre, less R
    bounds = disc["param_bounds"]
    assert bounds["step"] == [0.06, 0.3] and bounds["d1"][0] == pytest.approx(0.2 + 0.03)
    assert bounds["d1"][1] == pytest.approx(0.2 + 0.27) and bounds["d2"][0] == 0.2 + 0.15
    for radius in (0.5, 0.6):  # at, and beyond, the aisles' half-width
        with pytest.raises(MapError, match=f"--robot-radius: a disc of radius {radius} cannot"):
            import_map(AISLES, *AISLE_ENDS, robot_radius=radius)
    with pytest.raises(MapError, match=r"start: .*closer than robot_radius 6"):
        import_map(AISLES, *AISLE_ENDS, robot_radius=6.0)
    out = tmp_path / "s.json"
    run = CliRunner().invoke(
        app,
        ["import", str(AISLES), "--start", "5.5,-7.5", "--goal", "314.5,-7.5"]
        + ["--out", str(out), "--robot-radius", "-1"],
    )
    assert run.exit_code == 2 and "--robot-radius" in run.output and not out.exists()


def test_one_cell_aisles_measure_half_a_cell():
    """320 cells on 512 pixels: an aisle is 1.6 pixels wide, and the raster alone measured 0.31."""
    draft = Scenario.from_dict(
        {**import_map(AISLES, *AISLE_ENDS), "param_bounds": {}, "weights": {}}
    )
    assert fitted_measures(draft).bottleneck == pytest.approx(0.5, abs=1e-12)
    fitted = import_map(AISLES, *AISLE_ENDS)
    assert fitted["param_bounds"]["step"] == [0.1, 0.5]
    assert fitted["param_bounds"]["d1"][1] == pytest.approx(0.45)


def test_the_guide_counts_clearance_from_the_disc():
    """The guide's margins stop at the reach, the most clearance a path can keep: the start's
    clearance (2 from the wall here), less the disc's radius."""
    point, disc = (door(r, width=1.2, model="guided", start=[7, 3]) for r in (0.0, 0.5))
    d2_low, d2_high = point.param_bounds["d2"]
    assert d2_low < 2.0 / MARGIN_PER_D2 < d2_high
    assert guide_of(point).levels[-1] == pytest.approx(2.0 / MARGIN_PER_D2)
    assert guide_of(disc).levels[-1] == pytest.approx(1.5 / MARGIN_PER_D2)
