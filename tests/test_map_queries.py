"""benchmarks/map_queries.py (issue 19 §7): its figures on a tiny map with 4 held-out queries
equal those of direct calls to navopt's API, a failure counts against success, and a second run
with the same settings reuses the stored figures."""

from __future__ import annotations

import math
import sys
from dataclasses import replace

import numpy as np
import pytest
from conftest import REPO

from navopt.algorithms.termination import PAPER_STOP
from navopt.evaluation.judge import judge
from navopt.planners import Budget, plan
from navopt.planners.ompl import Roadmap
from navopt.scenario import Scenario
from navopt.solver import solve
from navopt.tuning import draw_split, go, tune

pytest.importorskip("ompl")


sys.path.insert(0, str(REPO / "benchmarks"))
import map_queries as mq  # noqa: E402  (a script, not a package)

TINY = {
    "name": "tiny",
    "bounds": [0, 0, 12, 12],
    "start": [1, 1],
    "goal": [11, 11],
    "obstacles": [[[4, 4], [8, 4], [8, 8], [4, 8]]],
}
SHORT = {**PAPER_STOP.to_dict(), "max_evals": 150}
SETTINGS = mq.Settings(queries=4, train=4, subsample=2, stop=SHORT, planner_budget=60,
                       roadmap_budget=150)  # fmt: skip


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    out = tmp_path_factory.mktemp("mq")
    scenario = Scenario.from_dict(TINY)
    return scenario, out, mq.measure_map("tiny", scenario, SETTINGS, out)


def _arrived(doc) -> bool:
    return bool(doc["reached"] and not doc["collision"])


def _check(figures, docs, *, queries=4):
    """`figures` (one table row) against solve-style results `docs` of the same queries."""
    assert figures["queries"] == len(docs) == queries
    arrived = [d for d in docs if _arrived(d)]
    assert figures["success"] == len(arrived)  # of all the queries, failures included
    if arrived:
        ratios = [d["length_ratio_same_clearance"] for d in arrived]
        flat = [d["length_ratio"] for d in arrived]
        turns = [math.degrees(d["metrics"]["max_turn"]) for d in arrived]
        d_min = [d["metrics"]["d_min"] for d in arrived]
        assert figures["ratio"] == pytest.approx((np.median(ratios), max(ratios)))
        assert figures["ratio0"] == pytest.approx((np.median(flat), max(flat)))
        assert figures["turn_deg"] == pytest.approx((np.median(turns), max(turns)))
        assert figures["d_min"] == pytest.approx((np.median(d_min), min(d_min)))
    else:
        assert figures["ratio"] is None
    assert 0 < figures["latency_ms"][0] <= figures["latency_ms"][1]


def test_the_fields_figures_equal_direct_tuning_and_queries(measured):
    scenario, _, doc = measured
    train, heldout = draw_split(scenario, 4, 4, 0)
    tuning = tune(scenario, train, "hgsa", seed=0, stop=SETTINGS.stop_rule)
    tuned = [go(tuning.field, scenario, s, g) for s, g in heldout]
    _check(mq.figures(doc["methods"]["tuned"]), tuned)
    assert doc["methods"]["tuned"]["params"] == tuning.field.params.to_dict()
    one_off = mq.figures(doc["methods"]["tuned"])["one_off_s"]
    assert one_off >= doc["methods"]["tuned"]["optimisation_s"] > 0  # the setup too
    # the untuned field is what the `default` algorithm evaluates, one query at a time
    defaults = [solve(scenario.with_query(s, g), "default").to_dict() for s, g in heldout]
    _check(mq.figures(doc["methods"]["defaults"]), defaults)
    solves = [
        solve(scenario.with_query(s, g), "hgsa", seed=k, stop=SETTINGS.stop_rule).to_dict()
        for k, (s, g) in enumerate(heldout[:2])
    ]
    _check(mq.figures(doc["methods"]["per-query solve"]), solves, queries=2)


def test_the_planners_figures_equal_direct_plans(measured):
    scenario, _, doc = measured
    _, heldout = draw_split(scenario, 4, 4, 0)
    budget = Budget(SETTINGS.planner_budget)
    for label, name in mq.PLANNERS.items():
        docs = [
            plan(scenario.with_query(s, g), name, seed=k, budget=budget).to_dict()
            for k, (s, g) in enumerate(heldout)
        ]
        _check(mq.figures(doc["methods"][label]), docs)
    roadmap = Roadmap(scenario, seed=0, budget=Budget(SETTINGS.roadmap_budget))
    docs = []
    for s, g in heldout:
        verdict = judge(scenario.with_query(s, g), roadmap.query(s, g).points)
        docs.append({"reached": verdict.reached, "collision": verdict.collision,
                     "metrics": verdict.metrics, **verdict.reference})  # fmt: skip
    _check(mq.figures(doc["methods"]["PRM* (one roadmap)"]), docs)


def test_a_failure_counts_against_success(measured, tmp_path):
    scenario, _, _ = measured
    starved = replace(SETTINGS, planner_budget=1)  # one iteration: only a clear line succeeds
    doc = mq.measure_map("tiny", scenario, starved, tmp_path, methods=("RRT-Connect",))
    _, heldout = draw_split(scenario, 4, 4, 0)
    direct = [
        _arrived(
            plan(scenario.with_query(s, g), "ompl-rrtconnect", seed=k, budget=Budget(1)).to_dict()
        )
        for k, (s, g) in enumerate(heldout)
    ]
    row = mq.figures(doc["methods"]["RRT-Connect"])
    assert row["queries"] == 4 and row["success"] == sum(direct) < 4
    assert (
        f"| tiny | RRT-Connect | {sum(direct)}/4 ({25 * sum(direct)} %) |" in mq.table_rows(doc)[0]
    )


def test_a_second_run_reuses_the_stored_figures_and_other_settings_do_not(measured, monkeypatch):
    scenario, out, doc = measured
    monkeypatch.setattr(mq, "RUNS", {})  # any method run again would raise KeyError
    assert mq.measure_map("tiny", scenario, SETTINGS, out) == doc
    rows = mq.table_rows(doc)
    assert [row.split(" | ")[1] for row in rows] == [
        "per-query solve (first 2 of 4)",
        *mq.METHODS[1:],
    ]
    other = replace(SETTINGS, seed=1)
    with pytest.raises(KeyError):
        mq.measure_map("tiny", scenario, other, out)
