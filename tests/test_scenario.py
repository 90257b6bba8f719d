"""Scenario files: the shipped ones load, each malformed file fails with a ScenarioError naming
the file and the offending field, and a scenario survives a dict round trip."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import SHIPPED_SCENARIOS, params
from shapely.geometry import Point

import navopt
from navopt import Scenario, ScenarioError

GOOD = {
    "name": "t",
    "bounds": [0, 0, 40, 40],
    "start": [2, 2],
    "goal": [38, 38],
    "obstacles": [[[10, 10], [20, 10], [20, 15], [10, 15]], [[25, 20], [32, 22], [28, 30]]],
}


def write(tmp_path, content, name="scenario.json"):
    path = tmp_path / name
    path.write_text(content if isinstance(content, str) else json.dumps(content), encoding="utf-8")
    return path


def with_(**changes):
    data = json.loads(json.dumps(GOOD))
    for key, value in changes.items():
        if value is None:
            del data[key]
        else:
            data[key] = value
    return data


def expect_error(path, *fragments):
    with pytest.raises(ScenarioError) as info:
        Scenario.load(path)
    message = str(info.value)
    assert str(path) in message
    for fragment in fragments:
        assert fragment in message, message
    return message


# ---------------------------------------------------------------------------------------------
# Good files


def test_there_are_shipped_scenarios():
    assert SHIPPED_SCENARIOS


@pytest.mark.parametrize("path", SHIPPED_SCENARIOS, ids=lambda p: p.name)
def test_shipped_scenarios_load(path):
    sc = Scenario.load(path)
    raw = json.loads(path.read_text())
    assert sc.name == raw["name"]
    assert sc.bounds == tuple(float(v) for v in raw["bounds"])
    assert len(sc.obstacles) == len(raw["obstacles"])
    assert sc.source == str(path)
    for poly in sc.obstacles:
        assert poly.is_valid and poly.area > 0
        assert not poly.intersects(Point(sc.start))
        assert not poly.intersects(Point(sc.goal))
    assert np.all(sc.lower < sc.upper)
    assert sc.param_bounds["step"][1] <= 2 * sc.tolerance


def test_minimal_file_gets_the_documented_defaults(tmp_path):
    sc = Scenario.load(write(tmp_path, GOOD))
    assert sc.tolerance == 0.5
    assert sc.max_steps == 200
    assert set(sc.weights) == {"length", "smoothness", "min_distance", "safety_distance"}
    assert list(sc.param_bounds) == list(navopt.PARAM_NAMES)
    assert sc.edges.count == 7
    assert ScenarioError.__mro__[1] is ValueError


def test_optional_keys_are_read(tmp_path):
    data = with_(
        tolerance=0.25,
        max_steps=321,
        weights={"length": 2.0, "smoothness": 0},
        param_bounds={"d1": [0.2, 1.0], "step": [0.1, 0.5]},
        description="d",
    )
    sc = Scenario.load(write(tmp_path, data))
    assert sc.tolerance == 0.25
    assert sc.max_steps == 321
    assert sc.weights["length"] == 2.0 and sc.weights["smoothness"] == 0.0
    assert sc.weights["min_distance"] == 10.0  # untouched default
    assert sc.param_bounds["d1"] == (0.2, 1.0)
    assert sc.param_bounds["step"] == (0.1, 0.5)
    assert sc.description == "d"


def test_round_trip_gives_identical_field_values(tmp_path):
    for path in [*SHIPPED_SCENARIOS, write(tmp_path, with_(tolerance=0.3, max_steps=99))]:
        sc = Scenario.load(path)
        back = Scenario.from_dict(sc.to_dict())
        for attr in ("name", "bounds", "start", "goal", "tolerance", "max_steps", "weights"):
            assert getattr(back, attr) == getattr(sc, attr)
        assert back.param_bounds == sc.param_bounds
        assert all(
            p.equals_exact(q, 0.0) for p, q in zip(back.obstacles, sc.obstacles, strict=True)
        )
        np.testing.assert_array_equal(back.edges.segments, sc.edges.segments)
        pts = np.random.default_rng(0).uniform(sc.bounds[:2], sc.bounds[2:], size=(500, 2))
        p = params(d1=0.6, d2=4.0)
        np.testing.assert_array_equal(navopt.field(back, p, pts), navopt.field(sc, p, pts))
        # and the dict is JSON-ready
        again = Scenario.load(write(tmp_path, sc.to_dict(), name="again.json"))
        np.testing.assert_array_equal(navopt.field(again, p, pts), navopt.field(sc, p, pts))


# ---------------------------------------------------------------------------------------------
# Malformed files: one test per case


def test_invalid_json(tmp_path):
    path = write(tmp_path, '{"name": "t", "bounds": [0, 0, 40, 40],,}')
    expect_error(path, "invalid JSON", "line 1")


def test_top_level_list(tmp_path):
    expect_error(write(tmp_path, [GOOD]), "object", "list")


def test_missing_key(tmp_path):
    expect_error(write(tmp_path, with_(goal=None)), "goal", "missing")


def test_unknown_key(tmp_path):
    expect_error(write(tmp_path, with_(colour="red")), "colour", "unknown key")


def test_string_where_a_number_is_expected(tmp_path):
    expect_error(write(tmp_path, with_(tolerance="0.5")), "tolerance")


def test_string_coordinate(tmp_path):
    expect_error(write(tmp_path, with_(start=["2", 2])), "start[0]")


def test_bool_where_a_number_is_expected(tmp_path):
    expect_error(write(tmp_path, with_(tolerance=True)), "tolerance")


def test_nan(tmp_path):
    text = json.dumps(GOOD).replace('"start": [2, 2]', '"start": [NaN, 2]')
    assert math.isnan(json.loads(text)["start"][0])  # Python's json accepts the literal
    expect_error(write(tmp_path, text), "start[0]", "finite")


def test_infinity(tmp_path):
    text = json.dumps(GOOD).replace('"bounds": [0, 0, 40, 40]', '"bounds": [0, 0, Infinity, 40]')
    assert json.loads(text)["bounds"][2] == math.inf
    expect_error(write(tmp_path, text), "bounds[2]", "finite")


def test_negative_infinity_in_an_obstacle(tmp_path):
    text = json.dumps(with_(obstacles=[[[10, 10], [20, 10], [-1e999, 15]]]))
    assert "-Infinity" in text
    expect_error(write(tmp_path, text), "obstacles[0][2][0]", "finite")


def test_bounds_not_ordered(tmp_path):
    expect_error(write(tmp_path, with_(bounds=[40, 0, 0, 40])), "bounds")


def test_bounds_y_not_ordered(tmp_path):
    expect_error(write(tmp_path, with_(bounds=[0, 40, 40, 40])), "bounds")


def test_bounds_too_short(tmp_path):
    expect_error(write(tmp_path, with_(bounds=[0, 0, 40])), "bounds")


def test_bounds_too_long(tmp_path):
    expect_error(write(tmp_path, with_(bounds=[0, 0, 40, 40, 1])), "bounds")


def test_start_outside_bounds(tmp_path):
    expect_error(write(tmp_path, with_(start=[-1, 2])), "start", "bounds")


def test_goal_on_the_bounds(tmp_path):
    expect_error(write(tmp_path, with_(goal=[40, 20])), "goal", "bounds")


@pytest.mark.parametrize(("start", "tolerance"), [([37, 38], 1.5), ([38, 38], 0.5)])
def test_a_tolerance_that_reaches_the_start_is_refused(tmp_path, start, tolerance):
    """The robot would arrive before a step, and every path would score as a perfect one."""
    path = write(tmp_path, with_(start=start, tolerance=tolerance))
    expect_error(path, "tolerance: ", "reaches from the goal to the start", "without a step")


def test_goal_inside_an_obstacle(tmp_path):
    expect_error(write(tmp_path, with_(goal=[15, 12])), "goal", "obstacles[0]")


def test_start_on_an_obstacle_edge(tmp_path):
    expect_error(write(tmp_path, with_(start=[15, 10])), "start", "obstacles[0]")


def test_start_on_an_obstacle_vertex(tmp_path):
    expect_error(write(tmp_path, with_(start=[32, 22])), "start", "obstacles[1]")


def test_obstacle_with_two_vertices(tmp_path):
    bad = [GOOD["obstacles"][0], [[1, 30], [5, 30]]]
    expect_error(write(tmp_path, with_(obstacles=bad)), "obstacles[1]", "3")


def test_zero_area_collinear_obstacle(tmp_path):
    bad = [[[10, 30], [15, 30], [20, 30]]]
    message = expect_error(write(tmp_path, with_(obstacles=bad)), "obstacles[0]")
    assert "zero area" in message or "self-intersecting" in message


def test_self_intersecting_bow_tie(tmp_path):
    bad = [[[10, 10], [20, 20], [20, 10], [10, 20]]]
    expect_error(write(tmp_path, with_(obstacles=bad)), "obstacles[0]", "self-intersecting")


def test_closed_ring(tmp_path):
    bad = [[[10, 10], [20, 10], [20, 15], [10, 15], [10, 10]]]
    expect_error(write(tmp_path, with_(obstacles=bad)), "obstacles[0]", "first and last")


def test_repeated_vertex(tmp_path):
    bad = [[[10, 10], [20, 10], [20, 10], [20, 15], [10, 15]]]
    expect_error(write(tmp_path, with_(obstacles=bad)), "obstacles[0]")


def test_vertex_with_three_coordinates(tmp_path):
    bad = [[[10, 10, 0], [20, 10], [20, 15]]]
    expect_error(write(tmp_path, with_(obstacles=bad)), "obstacles[0][0]")


def test_unknown_weight_name(tmp_path):
    expect_error(write(tmp_path, with_(weights={"lenght": 1.0})), "weights", "lenght")


def test_negative_weight(tmp_path):
    expect_error(write(tmp_path, with_(weights={"length": -1.0})), "weights.length")


def test_param_bounds_low_not_below_high(tmp_path):
    expect_error(write(tmp_path, with_(param_bounds={"d1": [1.0, 1.0]})), "param_bounds", "d1")


def test_param_bounds_low_above_high(tmp_path):
    expect_error(write(tmp_path, with_(param_bounds={"k2": [5.0, 0.5]})), "param_bounds", "k2")


def test_param_bounds_unknown_param(tmp_path):
    data = with_(param_bounds={"speed": [0.1, 1.0]})
    expect_error(write(tmp_path, data), "param_bounds", "speed")


def test_step_upper_bound_above_twice_the_tolerance(tmp_path):
    data = with_(tolerance=0.25, param_bounds={"step": [0.1, 0.6]})
    expect_error(write(tmp_path, data), "param_bounds.step", "0.5")


def test_non_integer_max_steps(tmp_path):
    expect_error(write(tmp_path, with_(max_steps=12.5)), "max_steps")


def test_float_max_steps(tmp_path):
    expect_error(write(tmp_path, with_(max_steps=200.0)), "max_steps")


def test_non_positive_max_steps(tmp_path):
    expect_error(write(tmp_path, with_(max_steps=0)), "max_steps")


def test_non_positive_tolerance(tmp_path):
    expect_error(write(tmp_path, with_(tolerance=0)), "tolerance")


def test_unreadable_file_missing_path(tmp_path):
    expect_error(tmp_path / "does-not-exist.json", "cannot read")


def test_unreadable_file_directory(tmp_path):
    expect_error(tmp_path, "cannot read")


def test_not_utf8(tmp_path):
    path = tmp_path / "latin1.json"
    path.write_bytes(json.dumps(with_(name="caf\u00e9")).encode("utf-16"))
    expect_error(path)


def test_from_dict_rejects_non_dict_with_its_source():
    with pytest.raises(ScenarioError, match="here"):
        Scenario.from_dict([1, 2], source="here")
