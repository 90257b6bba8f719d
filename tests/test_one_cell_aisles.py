"""The guided model in one-cell aisles (docs/model.md, "One-cell aisles"): on a guide whose cell
is about the aisle's width, only one row of free nodes runs down an aisle, and the look-ahead
must read T there, not the nearness of the blocked nodes beside it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from conftest import SCENARIO_DIR

from navopt.algorithms.termination import StopRule
from navopt.importers import import_map
from navopt.models.guided import (
    BLOCKED,
    MARGIN_LEVELS,
    guide_direction,
    guide_of,
    sample,
    sample_free,
)
from navopt.scenario import Scenario
from navopt.solver import solve

AISLES = Path(__file__).parent / "data" / "maps" / "aisles.map"  # 320 × 15 cells, 1-cell aisles
AISLE_ENDS = (5.5, -7.5), (314.5, -7.5)  # the open ends, 220 cells of aisles between them


@pytest.fixture(scope="module")
def aisles() -> Scenario:
    return Scenario.from_dict(import_map(AISLES, *AISLE_ENDS))


def test_the_guide_cell_is_about_an_aisle_wide(aisles):
    """The premise: 512 nodes over 320 cells, so an aisle 1 wide is 1.6 guide cells, and of its
    nodes only those of at most one row are free (nodes within half a cell of a wall are not)."""
    guide = guide_of(aisles)
    assert aisles.model == "guided" and min(guide.spacing) > 0.62
    xs = guide.origin[0] + guide.spacing[0] * np.arange(guide.phi.shape[1])
    inside = (xs > 51) & (xs < 269)  # columns well within the aisles
    free_rows = (~np.ma.getmaskarray(guide.phi))[:, inside].all(axis=1)
    assert 1 <= free_rows.sum() <= 4  # of 4 aisles (and the top row), each one row or none


@pytest.mark.parametrize("level", [0, MARGIN_LEVELS - 1])
def test_the_guide_alone_runs_through_a_one_cell_aisle(aisles, level):
    """Following g alone in steps of 0.25 from one open end: the path enters an aisle, follows
    it without touching a wall, and reaches the other end about as short as the optimum. Before
    the look-ahead read `sample_free`, every sample into the aisle held some BLOCKED, the only
    clean ones pointed across the mouth, and the robot hopped over the free row at (49, -9.4)
    for ever."""
    guide = guide_of(aisles)
    time = guide.time(level)
    blocked = shapely.union_all(aisles.obstacles)
    (x, y), goal = aisles.start, np.asarray(aisles.goal)
    path = [(x, y)]
    for _ in range(2000):
        if math.hypot(x - goal[0], y - goal[1]) < aisles.tolerance:
            break
        ux, uy = guide_direction(x, y, time, *guide.origin, *guide.spacing)
        x, y = x + 0.25 * ux, y + 0.25 * uy
        path.append((x, y))
    line = shapely.LineString(path)
    assert math.hypot(x - goal[0], y - goal[1]) < aisles.tolerance, f"stopped at ({x}, {y})"
    assert line.distance(blocked) > 0.3  # the aisle's half-width is 0.5
    assert line.length < 1.01 * math.dist(*AISLE_ENDS)


@pytest.mark.parametrize("seed", [0, 1])
def test_hgsa_reaches_the_goal_through_one_cell_aisles(aisles, seed):
    """HGSA with 300 evaluations on the importer's fitted settings: reached collision-free,
    within 1 % of the optimum (before: not reached, the best path oscillating at a mouth)."""
    result = solve(aisles, "hgsa", seed=seed, stop=StopRule(max_evals=300))
    assert result.reached and not result.collision
    assert result.metrics["length"] < 1.01 * math.dist(*AISLE_ENDS)


def test_sample_free_is_the_bilinear_sample_where_no_corner_is_blocked():
    """Away from blocked nodes the look-ahead reads what it always read, to the bit; a point
    whose cell has a blocked corner reads its free corners' T plus at most one cell of travel,
    and only a point with no free corner reads BLOCKED."""
    scenario = Scenario.load(SCENARIO_DIR / "maze.json")
    guide = guide_of(scenario)
    time, (x0, y0), (hx, hy) = guide.time(0), guide.origin, guide.spacing
    xmin, ymin, xmax, ymax = scenario.bounds
    rng = np.random.default_rng(3)
    points = rng.uniform((xmin, ymin), (xmax, ymax), size=(4000, 2))
    kinds = set()
    for x, y in points:
        i, j = int((x - x0) / hx), int((y - y0) / hy)
        corners = time[j : j + 2, i : i + 2]
        free = corners[corners < BLOCKED]
        value = sample_free(time, x, y, x0, y0, hx, hy)
        if free.size == 4:
            assert value == sample(time, x, y, x0, y0, hx, hy)
        elif free.size:
            assert free.min() <= value <= free.max() + max(hx, hy)
        else:
            assert value == BLOCKED
        kinds.add(free.size)
    assert {0, 4} < kinds and kinds & {1, 2, 3}
