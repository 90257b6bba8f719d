"""The report's side-by-side comparison of algorithms and planners: None-aware medians, the cost
of a query, and the figures of a study that has only planners."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from navopt.params import PARAM_NAMES
from navopt.plot import overlay_figure
from navopt.report import (
    comparison_markdown,
    length_ratio_at_equal_clearance,
    side_by_side,
    write_report,
)
from navopt.scenario import Scenario
from navopt.study import StudyDefinition, StudyStore, run_study

REPO = Path(__file__).resolve().parents[1]
ENV1 = REPO / "scenarios" / "env1.json"
PARAMS = dict(zip(PARAM_NAMES, (1.0, 1.0, 1.0, 1.0, 2.0, 4.0, 0.5), strict=True))


def run_row(name, kind, run, *, reached=True, collision=False, ratio=1.2, same=1.1, d_min=0.5):
    """A stored run as the store's rows() gives it, with its parsed result."""
    result = {
        "path": [[2.0, 2.0], [20.0, 20.0], [38.0, 38.0]],
        "metrics": {"d_min": d_min},
        "length_ratio": ratio,
        "length_ratio_same_clearance": same,
    }
    row = {
        "scenario": "env1",
        "algorithm": name,
        "kind": kind,
        "run": run,
        "seed": run,
        "status": "ok",
        "reached": int(reached),
        "collision": int(collision),
        "time_s": 0.1 * (run + 1),
        "fitness": None,
        "metric_length": 60.0 + run,
        "metric_d_min": d_min,
        "metric_mean_clearance": 2.0 * (run + 1),
        "metric_angle_over_length": 0.1,
        "metric_max_turn": 0.5 + run,
        "metric_cusps": run,
        "result": result,
    }
    if kind == "algorithm":
        row["fitness"] = 100.0 - run
        result["params"] = PARAMS
    return row


def test_length_ratio_at_equal_clearance():
    assert length_ratio_at_equal_clearance(run_row("p", "planner", 0)["result"]) == 1.1
    touching = run_row("p", "planner", 0, same=None, d_min=0.0)["result"]
    assert length_ratio_at_equal_clearance(touching) == 1.2  # clearance 0: the 0-optimum
    failed = run_row("p", "planner", 0, ratio=None, same=None, d_min=0.3)["result"]
    assert length_ratio_at_equal_clearance(failed) is None


def test_compare_counts_successes_and_takes_medians_over_successful_paths():
    scenario = Scenario.load(ENV1)
    rows = [
        run_row("p", "planner", 0, ratio=1.2, same=None, d_min=0.0),
        run_row("p", "planner", 1, ratio=1.4, same=1.3, d_min=0.2),
        run_row("p", "planner", 2, reached=False, ratio=None, same=None, d_min=0.4),
        {**run_row("p", "planner", 3), "status": "failed"},
        run_row("a", "algorithm", 0, ratio=1.1, same=1.05, d_min=1.0),
        run_row("a", "algorithm", 1, collision=True, ratio=None, same=None, d_min=0.0),
        run_row("none", "planner", 0, reached=False, ratio=None, same=None),
    ]
    kinds = {"a": "algorithm", "p": "planner", "none": "planner"}
    side = {r["algorithm"]: r for r in side_by_side(rows, {"env1": scenario}, kinds)}
    p, a, none = side["p"], side["a"], side["none"]
    assert (p["kind"], p["runs"], p["failed"]) == ("planner", 3, 1)
    assert p["success_rate"] == pytest.approx(2 / 3)
    assert p["length_ratio_median"] == pytest.approx(1.3)
    assert p["length_ratio_same_clearance_median"] == pytest.approx(1.25)
    assert p["d_min_median"] == pytest.approx(0.1)
    assert p["max_turn_deg_median"] == pytest.approx(math.degrees(1.0)) and p["cusps_median"] == 0.5
    assert p["query_s"] == pytest.approx(0.2) and p["tuning_s"] is None  # planning time
    assert (a["kind"], a["success_rate"], a["length_ratio_median"]) == ("algorithm", 0.5, 1.1)
    assert a["tuning_s"] == pytest.approx(0.15)
    assert a["query_s"] > 0  # one navigation of the tuned field, timed by the report
    assert none["success_rate"] == 0.0
    assert none["length_ratio_median"] is None and none["d_min_median"] is None
    table = comparison_markdown(list(side.values()))
    assert "| Largest turn (°) |" in table and "| 57.3 |" in table  # p's 1 rad, as plan prints it
    fig = overlay_figure(rows, {"env1": scenario}, ["a", "p", "none"])
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any(t.startswith("a: ratio") and t.endswith("(failed)") for t in legend)  # best: run 1
    assert any(t.startswith("p: ratio 1.200") for t in legend)  # the shortest successful run
    assert "none: no successful run" in legend


def test_a_study_of_planners_only_is_reported_side_by_side(tmp_path):
    store = tmp_path / "planners.db"
    planners = ["ompl-rrtconnect", "ompl-prmstar"]
    outcome = run_study(
        StudyDefinition.build([ENV1], [], 2, planners=planners, budget="200"), store, workers=1
    )
    assert (outcome.computed, outcome.failed) == (4, 0)
    report = write_report(store, tmp_path / "out")
    assert sorted(report.files) == [
        "best_paths.png",
        "comparison.csv",
        "overlay.png",
        "table.csv",
        "table.md",
    ]  # no fitness: no box plot, no convergence
    assert report.summary == []
    assert (tmp_path / "out" / "overlay.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (tmp_path / "out" / "table.md").read_text()
    for name in planners:
        assert f"| env1 | {name} | planner | 2 | 0 |" in text
        assert f"{name}: defaults, budget 200 iterations, clearance 0" in text
    assert "No algorithms: no fitness table" in text and "| f* |" not in text
    with open(tmp_path / "out" / "comparison.csv", newline="") as fh:
        side = list(csv.DictReader(fh))
    assert [r["algorithm"] for r in side] == planners
    with StudyStore.read(store) as db:
        rows = db.rows()
    for r in side:
        times = [x["time_s"] for x in rows if x["algorithm"] == r["algorithm"]]
        assert float(r["query_s"]) == np.median(times)
