"""Anytime records (navopt.study.anytime): best-so-far against evaluations, thinned log-spaced,
stored with every algorithm run of a study."""

from __future__ import annotations

import json
import math
import sqlite3

import numpy as np
import pytest
from conftest import SCENARIO_DIR

from navopt.algorithms.termination import StopRule
from navopt.study import StudyDefinition, load_rows, run_study
from navopt.study.anytime import PER_DECADE, anytime, record


def history(bests, pop_size=50):
    return [
        {"generation": g + 1, "evaluations": pop_size * (g + 1), "best": b}
        for g, b in enumerate(bests)
    ]


def curve(points, e):
    """The recorded best at e evaluations: the last point at or before e (inf before any)."""
    values = [b for n, b in points if n <= e]
    return values[-1] if values else math.inf


def test_a_short_run_keeps_every_improvement_and_the_end():
    h = history([9.0, 9.0, 7.0, 7.5, 7.0, 6.0, 6.0, 6.0])  # best-so-far never rises in navopt,
    points = anytime(h)  # but a rise must not be taken for an improvement either
    assert points == [[50, 9.0], [150, 7.0], [300, 6.0], [400, 6.0]]


def test_generations_with_nothing_feasible_are_left_out():
    points = anytime(history([None, math.inf, 12.0, 11.0]))
    assert points == [[150, 12.0], [200, 11.0]]
    assert anytime(history([None, None])) == []


def test_a_long_run_is_thinned_log_spaced_and_never_optimistic():
    rng = np.random.default_rng(0)
    n = 2000  # 10^5 evaluations at 50 a generation, improving at random generations
    best = np.minimum.accumulate(100.0 - np.cumsum(rng.random(n) < 0.3) * 0.01)
    h = history(best.tolist())
    points = anytime(h)
    assert len(points) <= 5 * PER_DECADE + 2
    assert points[0] == [50, best[0]] and points[-1] == [n * 50, best[-1]]
    evals = np.array([row["evaluations"] for row in h])
    for e, true_best in zip(evals, best, strict=True):
        assert curve(points, e) >= true_best  # a target is never reached earlier than it was
    # exact at every kept point, and at the end of each log-spaced bucket
    for e, _ in points:
        assert curve(points, e) == best[evals == e][0]
    buckets = np.floor(PER_DECADE * np.log10(evals))
    ends = np.flatnonzero(np.diff(buckets) > 0)
    for k in ends:
        assert curve(points, evals[k]) == best[k]
    # and late by at most one bucket's width: 10^(1/40) ≈ 1.06 times the evaluations
    for target in np.unique(best):
        first_true = evals[np.argmax(best <= target)]
        first_recorded = min(n_ for n_, b in points if b <= target)
        assert first_recorded <= first_true * 10 ** (1 / PER_DECADE) + 1e-9


def test_every_algorithm_run_of_a_study_stores_its_record(tmp_path):
    store = tmp_path / "s.db"
    env1 = str(SCENARIO_DIR / "env1.json")
    run_study(
        StudyDefinition.build([env1], ["random", "hgsa"], 2, stop=StopRule(max_evals=300)),
        store,
        workers=1,
    )
    rows = load_rows(store, with_result=True)
    assert len(rows) == 4
    for row in rows:
        h = row["result"]["history"]
        assert row["anytime"] == anytime(h) == record(row)
        assert row["anytime"][-1] == [row["evaluations"], h[-1]["best"]]
    with sqlite3.connect(store) as conn:
        stored = conn.execute("SELECT anytime FROM runs").fetchall()
    assert all(isinstance(json.loads(text), list) for (text,) in stored)
    # a run stored before schema version 4 has no column value: record() computes it
    old = {**rows[0], "anytime": None}
    assert record(old) == rows[0]["anytime"]
    assert record({**old, "status": "failed"}) is None


@pytest.mark.parametrize("bests", [[5.0], [5.0, 4.0], [3.0, 3.0, 3.0]])
def test_tiny_histories(bests):
    points = anytime(history(bests))
    assert points[0] == [50, bests[0]] and points[-1] == [50 * len(bests), min(bests)]
