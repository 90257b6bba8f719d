"""Studies: seeds, the SQLite store, resuming after SIGKILL, the process pool and a Dask
cluster giving the same rows, worker deaths, refused stores and the report. The small study
mixes two algorithms and a planner, so every test of it covers both kinds of run."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numba
import numpy as np
import pytest
from scipy.stats import mannwhitneyu

import navopt
from navopt.algorithms.termination import StopRule
from navopt.planners import Budget, plan
from navopt.registry import find_plugins
from navopt.report import summarise, write_report
from navopt.study import (
    PAPER_OPTIONS,
    SCHEDULER_TIMEOUT,
    SCHEMA_VERSION,
    StudyDefinition,
    StudyError,
    StudyStore,
    load_rows,
    paper_study,
    run_seed,
    run_study,
)

REPO = Path(__file__).resolve().parents[1]
ENV1 = str(REPO / "scenarios" / "env1.json")
ENV2 = str(REPO / "scenarios" / "env2.json")

# A small study: 2 scenarios × (2 algorithms + 1 planner) × 3 runs, about 0.1 s per run.
STUDY = {
    "scenarios": [ENV1, ENV2],
    "algorithms": ["ga", "hgsa"],
    "runs": 3,
    "options": {"*": {"pop_size": 10}},
    "stop": StopRule(max_evals=500),
    "planners": ["ompl-rrtconnect"],
    "budget": "300",
}
N_RUNS = 2 * 3 * 3
N_ALGORITHM_RUNS = 2 * 2 * 3
VOLATILE = {"time_s", "worker", "finished_at", "attempts", "result"}


def run_small(store, **overrides):
    """The small study into `store`; `overrides` are StudyDefinition.build's and run_study's."""
    args = {**STUDY, **overrides}
    run = {
        k: args.pop(k) for k in list(args) if k in ("progress", "scheduler", "scheduler_timeout")
    }
    definition = StudyDefinition.build(
        args.pop("scenarios"), args.pop("algorithms"), args.pop("runs"), **args
    )
    return run_study(definition, store, workers=2, **run)


def comparable(rows):
    """Rows without what legitimately differs between executions (time, worker, attempts)."""
    out = {}
    for r in rows:
        result = dict(r["result"])
        result.pop("time_s")
        out[(r["scenario"], r["algorithm"], r["run"])] = (
            {k: v for k, v in r.items() if k not in VOLATILE},
            result,
        )
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted study on the local process pool, with its progress calls."""
    store = tmp_path_factory.mktemp("reference") / "study.db"
    calls = []
    outcome = run_small(store, progress=lambda done, total, row: calls.append((done, total, row)))
    return store, outcome, calls


# --------------------------------------------------------------------------------------------
# Seeds and definitions


def test_seed_is_a_documented_hash_of_the_run_identity():
    digest = hashlib.sha256(b"navopt-study/env1/hgsa/7").digest()
    assert run_seed("env1", "hgsa", 7) == int.from_bytes(digest[:4], "big") & 0x7FFFFFFF
    seeds = {run_seed(s, a, r) for s in ("env1", "env2") for a in ("ga", "hgsa") for r in range(50)}
    assert len(seeds) == 200
    assert all(0 <= s < 2**31 for s in seeds)


def test_paper_study_has_the_papers_settings():
    d = paper_study()
    assert d.runs == 15
    assert (d.stop.stall_generations, d.stop.max_generations) == (20, 200)
    assert d.stop.max_evals is None and d.stop.stall_tolerance == 0
    assert d.algorithms == ("ga", "sa", "hgsa")
    assert [s.name for s in d.scenarios] == ["env1", "env2", "env3"]
    for algo in ("ga", "sa", "hgsa"):
        assert PAPER_OPTIONS[algo]["pop_size"] == 50
    for algo in ("ga", "hgsa"):
        assert PAPER_OPTIONS[algo]["crossover_rate"] == 0.8
        assert PAPER_OPTIONS[algo]["mutation_rate"] == 0.02
    for algo in ("sa", "hgsa"):
        assert PAPER_OPTIONS[algo]["cooling"] == 0.9
    assert d.options == PAPER_OPTIONS
    d.validate_plugins()
    assert len(d.keys()) == 135


def test_bad_definitions_are_refused(tmp_path):
    with pytest.raises(StudyError, match="options given for 'sa'"):
        run_study(
            StudyDefinition.build([ENV1], ["ga"], 1, options={"sa": {"cooling": 0.5}}),
            tmp_path / "a.db",
        )
    with pytest.raises(StudyError, match="unique"):
        run_study(StudyDefinition.build([ENV1, ENV1], ["ga"], 1), tmp_path / "b.db")
    with pytest.raises(navopt.registry.PluginError, match="rejected its options"):
        run_study(
            StudyDefinition.build([ENV1], ["ga"], 1, options={"ga": {"cooling": 0.5}}),
            tmp_path / "c.db",
        )
    with pytest.raises(navopt.registry.PluginError, match="multi-objective"):
        run_study(StudyDefinition.build([ENV1], ["nsga2"], 1), tmp_path / "d.db")
    with pytest.raises(navopt.registry.PluginError, match="unknown planner 'rrt'"):
        run_study(StudyDefinition.build([ENV1], [], 1, planners=["rrt"]), tmp_path / "e.db")
    with pytest.raises(navopt.registry.PluginError, match="planner 'ompl-rrtconnect' rejected"):
        run_study(
            StudyDefinition.build(
                [ENV1], [], 1, planners=["ompl-rrtconnect"], planner_options={"*": {"cooling": 0.5}}
            ),
            tmp_path / "e.db",
        )
    with pytest.raises(StudyError, match="both an algorithm and a planner"):
        run_study(StudyDefinition.build([ENV1], ["ga"], 1, planners=["ga"]), tmp_path / "e.db")
    with pytest.raises(StudyError, match="budget"):
        run_study(
            StudyDefinition.build([ENV1], [], 1, planners=["ompl-rrtconnect"], budget="fast"),
            tmp_path / "e.db",
        )
    with pytest.raises(StudyError, match="budget is for planners"):
        run_study(StudyDefinition.build([ENV1], ["ga"], 1, budget="200"), tmp_path / "e.db")
    with pytest.raises(StudyError, match="at least one algorithm or planner"):
        run_study(StudyDefinition.build([ENV1], [], 1), tmp_path / "e.db")
    assert not (tmp_path / "a.db").exists() and not (tmp_path / "e.db").exists()


# --------------------------------------------------------------------------------------------
# The local process pool


def test_study_stores_every_run_once_with_its_seed(reference):
    store, outcome, _ = reference
    assert (outcome.total, outcome.found, outcome.computed, outcome.failed) == (
        N_RUNS,
        0,
        N_RUNS,
        0,
    )
    assert outcome.complete
    rows = load_rows(store)
    assert len(rows) == N_RUNS
    keys = {(r["scenario"], r["algorithm"], r["run"]) for r in rows}
    assert len(keys) == N_RUNS
    for r in rows:
        assert r["status"] == "ok" and r["attempts"] == 1 and r["error"] is None
        assert r["seed"] == run_seed(r["scenario"], r["algorithm"], r["run"])
        assert r["time_s"] > 0 and r["metric_length"] > 0
        if r["algorithm"] == "ompl-rrtconnect":  # the planner's name in the algorithm column
            assert r["kind"] == "planner" and r["stop_reason"] == "Exact solution"
            assert r["fitness"] is r["evaluations"] is r["length"] is r["q_goal"] is None
            assert r["reached"] == 1 and r["collision"] == 0
        else:
            assert r["kind"] == "algorithm"
            assert r["evaluations"] >= 10 and r["length"] > 0
    with sqlite3.connect(store) as conn:
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_progress_reports_each_stored_run(reference):
    _, _, calls = reference
    assert [c[0] for c in calls] == list(range(1, N_RUNS + 1))
    assert {c[1] for c in calls} == {N_RUNS}
    assert all("result" not in c[2] and c[2]["status"] == "ok" for c in calls)
    assert {"scenario", "algorithm", "run", "seed", "fitness", "time_s"} <= set(calls[0][2])


def test_any_run_can_be_recomputed_alone_with_solve_or_plan(reference):
    """A stored run equals navopt.solve (an algorithm's) or navopt.planners.plan (a planner's)
    with its seed in this process, where numba runs its default thread count (the workers use
    one thread): thread counts do not change results."""
    store, _, _ = reference
    rows = load_rows(store, with_result=True)
    default_threads = numba.get_num_threads()
    planner_row = next(r for r in rows if r["kind"] == "planner")
    for row in (rows[0], planner_row, rows[-1]):
        scenario = ENV1 if row["scenario"] == "env1" else ENV2
        for threads in {default_threads, 1}:
            numba.set_num_threads(threads)
            try:
                if row["kind"] == "planner":
                    again = plan(
                        scenario, row["algorithm"], seed=row["seed"], budget=Budget(300)
                    ).to_dict()
                else:
                    again = navopt.solve(
                        scenario,
                        row["algorithm"],
                        seed=row["seed"],
                        options={"pop_size": 10},
                        stop=StopRule(max_evals=500),
                    ).to_dict()
            finally:
                numba.set_num_threads(default_threads)
            stored = dict(row["result"])
            assert again.pop("time_s") > 0
            stored.pop("time_s")
            assert json.loads(json.dumps(again)) == stored


def test_rerun_finds_everything_and_computes_nothing(reference):
    store, _, _ = reference
    before = load_rows(store, with_result=True)
    outcome = run_small(store)
    assert (outcome.found, outcome.computed) == (N_RUNS, 0)
    assert load_rows(store, with_result=True) == before


def test_a_store_of_another_study_is_refused(reference, tmp_path):
    store, _, _ = reference
    cases = [
        ({"algorithms": ["ga", "sa"]}, "algorithms"),
        ({"options": {"*": {"pop_size": 12}}}, "options of ga"),
        ({"stop": StopRule(max_evals=600)}, "max_evals"),
        ({"scenarios": [ENV1]}, "scenarios"),
        ({"planners": ["ompl-bitstar"]}, "planners: store has ompl-rrtconnect"),
        ({"budget": "301"}, "definition of planner ompl-rrtconnect"),
        ({"planners": [], "budget": None}, "planners: store has ompl-rrtconnect, requested none"),
    ]
    changed = json.loads(Path(ENV2).read_text())
    changed["goal"] = [37.0, 38.0]
    (tmp_path / "env2.json").write_text(json.dumps(changed))
    cases.append(({"scenarios": [ENV1, str(tmp_path / "env2.json")]}, "scenario contents"))
    for overrides, what in cases:
        with pytest.raises(StudyError) as info:
            run_small(store, **overrides)
        assert str(store) in str(info.value) and what in str(info.value)
    assert len(load_rows(store)) == N_RUNS


def test_runs_may_grow(reference, tmp_path):
    store = tmp_path / "grown.db"
    with sqlite3.connect(reference[0]) as src, sqlite3.connect(store) as dst:
        src.backup(dst)
    outcome = run_small(store, runs=4)
    assert (outcome.total, outcome.found, outcome.computed) == (4 * N_RUNS // 3, N_RUNS, 6)
    rows = load_rows(store)
    assert sorted({r["run"] for r in rows}) == [0, 1, 2, 3]
    with StudyStore.read(store) as db:
        assert db.study["runs"] == 4
    # asking for fewer runs than the store records completes the recorded count
    assert run_small(store, runs=2).total == 4 * N_RUNS // 3


@pytest.mark.parametrize("version", [1, 2, 3, 4])
def test_an_older_store_is_read_and_resumed(reference, tmp_path, version):
    """Stores written before planners (schema 1: no study.planners, no runs.kind), before the
    stall tolerance (schema 2: no study.stall_tolerance), before anytime records (schema 3:
    no runs.anytime) or before map-level problems and hypervolumes (schema 4: no
    study.problems, no runs.hypervolume) are read as they are and upgraded in place when their
    study is resumed."""
    store = tmp_path / f"v{version}.db"
    with sqlite3.connect(reference[0]) as src, sqlite3.connect(store) as dst:
        src.backup(dst)
    with sqlite3.connect(store) as conn:  # what an older store of the algorithms holds
        conn.execute("DELETE FROM runs WHERE kind = 'planner'")
        conn.execute("ALTER TABLE runs DROP COLUMN hypervolume")
        conn.execute("ALTER TABLE study DROP COLUMN problems")
        if version < 4:
            conn.execute("ALTER TABLE runs DROP COLUMN anytime")
        if version < 3:
            conn.execute("ALTER TABLE study DROP COLUMN stall_tolerance")
        if version == 1:
            conn.execute("ALTER TABLE runs DROP COLUMN kind")
            conn.execute("ALTER TABLE study DROP COLUMN planners")
        else:
            conn.execute("UPDATE study SET planners = '{}'")
        conn.execute(f"UPDATE study SET schema_version = {version}")
    old = load_rows(store, with_result=True)
    assert len(old) == N_ALGORITHM_RUNS and {r["kind"] for r in old} == {"algorithm"}
    assert all((r["anytime"] is None) == (version < 4) for r in old)
    assert all(r["hypervolume"] is None for r in old)
    with StudyStore.read(store) as db:
        assert db.study["schema_version"] == version and db.study["stall_tolerance"] == 0
        assert version == 2 or db.study["planners"] == {}
    outcome = run_small(store, planners=[], budget=None)
    assert (outcome.found, outcome.computed) == (N_ALGORITHM_RUNS, 0)
    with StudyStore.read(store) as db:
        assert db.study["schema_version"] == SCHEMA_VERSION == 5
        assert db.study["problems"] == {}
        assert db.study["stall_tolerance"] == 0
    assert load_rows(store, with_result=True) == old
    with sqlite3.connect(store) as conn:
        conn.execute("UPDATE study SET schema_version = 9")
    with pytest.raises(StudyError, match="schema version 9"):
        load_rows(store)


def test_the_stall_tolerance_is_stored_passed_to_each_run_and_checked_on_resume(tmp_path):
    store = tmp_path / "tol.db"
    rule = StopRule(max_evals=2000, max_generations=200)
    tolerant = StopRule(max_evals=2000, max_generations=200, stall_tolerance=0.05)
    loose = run_study(StudyDefinition.build([ENV1], ["hgsa"], 2, stop=tolerant), store, workers=1)
    assert loose.computed == 2
    with StudyStore.read(store) as db:
        assert db.study["stall_tolerance"] == 0.05
    for row in load_rows(store, with_result=True):
        alone = navopt.solve(ENV1, "hgsa", seed=row["seed"], stop=tolerant)
        assert row["result"]["evaluations"] == alone.evaluations
        assert row["result"]["fitness"] == alone.fitness
    with pytest.raises(StudyError, match="stall_tolerance: store has 0.05, requested 0.0"):
        run_study(StudyDefinition.build([ENV1], ["hgsa"], 2, stop=rule), store, workers=1)
    with pytest.raises(ValueError, match=r"stall_tolerance must be in \[0, 1\]"):
        StopRule(stall_tolerance=2)


def test_a_store_in_use_is_refused(tmp_path):
    d = StudyDefinition.build([ENV1], ["ga"], 1)
    with (
        StudyStore.create_or_resume(tmp_path / "s.db", d),
        pytest.raises(StudyError, match="in use"),
    ):
        StudyStore.create_or_resume(tmp_path / "s.db", d)


def test_not_a_store_is_refused(tmp_path):
    junk = tmp_path / "junk.db"
    junk.write_text("not a database at all, just some text " * 50)
    with pytest.raises(StudyError, match="not a navopt study store"):
        run_small(junk)


# --------------------------------------------------------------------------------------------
# SIGKILL and resume


def _children(pid: int) -> set[int]:
    out = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.add(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _count(store: Path) -> int:
    try:
        with sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=1) as conn:
            return conn.execute("SELECT count(*) FROM runs").fetchone()[0]
    except sqlite3.Error:
        return 0


def test_a_killed_study_resumes_to_the_same_rows(reference, tmp_path):
    store = tmp_path / "killed.db"
    code = textwrap.dedent(
        f"""
        import time
        from navopt.algorithms.termination import StopRule
        from navopt.study import StudyDefinition, run_study
        study = StudyDefinition.build(
            {STUDY["scenarios"]!r}, {STUDY["algorithms"]!r}, {STUDY["runs"]!r},
            options={STUDY["options"]!r}, stop={STUDY["stop"]!r},
            planners={STUDY["planners"]!r}, budget={STUDY["budget"]!r})
        # the pause after each stored run keeps the study running long enough to be killed
        run_study(study, {str(store)!r}, workers=2, progress=lambda *_: time.sleep(0.25))
        """
    )
    driver = subprocess.Popen([sys.executable, "-c", code], cwd=tmp_path)
    children: set[int] = set()
    deadline = time.monotonic() + 120
    while _count(store) < 10:  # past env1's planner runs: both kinds stored before the kill
        assert driver.poll() is None, "the driver ended before it was killed"
        assert time.monotonic() < deadline
        children |= _children(driver.pid)
        time.sleep(0.02)
    children |= _children(driver.pid)
    os.kill(driver.pid, signal.SIGKILL)
    driver.wait()
    at_kill = _count(store)
    assert 10 <= at_kill < N_RUNS, f"{at_kill} runs stored when killed"
    # the pool's workers notice their driver is gone and exit
    deadline = time.monotonic() + 20
    while any(_alive(p) for p in children) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [p for p in children if _alive(p)], "orphaned worker processes"

    outcome = run_small(store)
    assert outcome.found == at_kill
    assert outcome.computed == N_RUNS - at_kill
    rows = load_rows(store, with_result=True)
    assert len(rows) == N_RUNS
    assert comparable(rows) == comparable(load_rows(reference[0], with_result=True))


# --------------------------------------------------------------------------------------------
# Dask


@pytest.fixture(scope="module")
def dask_cluster():
    import distributed  # a test extra: missing it must fail, not skip

    with distributed.LocalCluster(
        n_workers=2,
        processes=True,
        threads_per_worker=1,
        dashboard_address="127.0.0.1:0",
        host="127.0.0.1",
    ) as cluster:
        yield cluster


def test_a_dask_cluster_stores_the_same_rows(reference, dask_cluster, tmp_path):
    store = tmp_path / "dask.db"
    outcome = run_small(store, scheduler=dask_cluster.scheduler_address)
    assert "Dask" in outcome.executor
    assert (outcome.computed, outcome.failed) == (N_RUNS, 0)
    assert comparable(load_rows(store, with_result=True)) == comparable(
        load_rows(reference[0], with_result=True)
    )


def test_an_unreachable_scheduler_fails_fast(tmp_path):
    assert SCHEDULER_TIMEOUT == 10
    address = "tcp://127.0.0.1:1"
    started = time.monotonic()
    with pytest.raises(StudyError) as info:
        run_small(tmp_path / "s.db", runs=1, scheduler=address, scheduler_timeout=2)
    assert time.monotonic() - started < 10
    assert address in str(info.value)


def test_a_scheduler_address_of_any_length_is_shown_cut_short(tmp_path):
    """Dask's message repeats the address: a 5,000-character one made a 10 KB error line."""
    with pytest.raises(StudyError) as info:
        run_small(tmp_path / "s.db", runs=1, scheduler="x" * 5000, scheduler_timeout=2)
    assert str(info.value).startswith("cannot reach the Dask scheduler at xxx")
    assert len(str(info.value)) < 500


# --------------------------------------------------------------------------------------------
# Workers that die or raise

PLUGIN = '''
import multiprocessing
import os

from navopt.algorithms.builtin import ga


def _in_worker():
    return multiprocessing.parent_process() is not None


def killer_once(*, marker, pop_size=10):
    """GA whose first build in a worker kills that worker."""
    if _in_worker() and not os.path.exists(marker):
        open(marker, "w").close()
        os._exit(3)
    return ga(pop_size=pop_size)


def killer_always(*, pop_size=10):
    """GA that kills every worker that builds it."""
    if _in_worker():
        os._exit(3)
    return ga(pop_size=pop_size)


def raiser(*, pop_size=10):
    """GA that raises in a worker."""
    if _in_worker():
        raise RuntimeError("raiser refuses to run in a worker")
    return ga(pop_size=pop_size)
'''


@pytest.fixture
def test_plugins(tmp_path, monkeypatch):
    """Three algorithms registered by a fake installed distribution on sys.path."""
    site = tmp_path / "site"
    dist = site / "navopt_testplugins-0.1.dist-info"
    dist.mkdir(parents=True)
    (site / "navopt_testplugins.py").write_text(PLUGIN)
    (dist / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: navopt-testplugins\nVersion: 0.1\n"
    )
    (dist / "entry_points.txt").write_text(
        "[navopt.algorithms]\n"
        "killer_once = navopt_testplugins:killer_once\n"
        "killer_always = navopt_testplugins:killer_always\n"
        "raiser = navopt_testplugins:raiser\n"
    )
    monkeypatch.syspath_prepend(str(site))  # spawned workers inherit sys.path
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))
    find_plugins.cache_clear()
    yield tmp_path
    find_plugins.cache_clear()


def test_a_worker_killed_mid_run_is_retried(test_plugins):
    marker = test_plugins / "killed-once"
    store = test_plugins / "retry.db"
    outcome = run_study(
        StudyDefinition.build(
            [ENV1],
            ["ga", "killer_once"],
            2,
            options={"*": {"pop_size": 10}, "killer_once": {"marker": str(marker)}},
            stop=StopRule(max_evals=500),
        ),
        store,
        workers=2,
    )
    assert marker.exists()
    assert outcome.retried >= 1 and outcome.failed == 0 and outcome.computed == 4
    rows = load_rows(store)
    assert all(r["status"] == "ok" for r in rows)
    assert max(r["attempts"] for r in rows if r["algorithm"] == "killer_once") == 2
    for row in rows:  # retried or not, a run is the plain GA run of its seed
        again = navopt.solve(
            ENV1, "ga", seed=row["seed"], options={"pop_size": 10}, stop=StopRule(max_evals=500)
        )
        assert row["fitness"] == again.fitness
        assert [row[n] for n in navopt.PARAM_NAMES] == list(again.params.to_dict().values())


def test_a_run_that_keeps_killing_workers_or_raises_is_stored_failed(test_plugins):
    store = test_plugins / "failed.db"
    outcome = run_study(
        StudyDefinition.build(
            [ENV1],
            ["killer_always", "raiser"],
            1,
            options={"*": {"pop_size": 10}},
            stop=StopRule(max_evals=500),
        ),
        store,
        workers=1,
        max_retries=1,
    )
    assert (outcome.computed, outcome.failed) == (2, 2)
    rows = {r["algorithm"]: r for r in load_rows(store)}
    assert rows["killer_always"]["status"] == "failed"
    assert "worker process died" in rows["killer_always"]["error"]
    assert rows["killer_always"]["attempts"] == 2
    assert rows["raiser"]["status"] == "failed"
    assert "RuntimeError: raiser refuses" in rows["raiser"]["error"]
    assert rows["raiser"]["attempts"] == 1
    report = write_report(store, test_plugins / "report")
    summary = {r["algorithm"]: r for r in report.summary}
    assert summary["raiser"]["failed"] == 1 and summary["raiser"]["best"] is None


# --------------------------------------------------------------------------------------------
# The report


def test_summary_statistics_and_the_direction_of_the_test():
    def rows(algorithm, fitness):
        return [
            {
                "scenario": "s",
                "algorithm": algorithm,
                "status": "ok",
                "fitness": f,
                "time_s": 2.0 * f,
                "evaluations": 100 * (i + 1),
                "reached": i > 0,
                "collision": False,
            }
            for i, f in enumerate(fitness)
        ]

    low, high = [1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 9.0]
    failed = {"scenario": "s", "algorithm": "worse", "status": "failed", "fitness": None}
    table = summarise(
        rows("hgsa", low) + rows("worse", high) + rows("better", [0.1, 0.2]) + [failed]
    )
    by_algo = {r["algorithm"]: r for r in table}
    worse, better = by_algo["worse"], by_algo["better"]
    # H1 "HGSA is lower": small p against a worse algorithm, large against a better one.
    assert worse["p_reference_lower"] == mannwhitneyu(low, high, alternative="less").pvalue < 0.05
    assert better["p_reference_lower"] > 0.5 and by_algo["hgsa"]["p_reference_lower"] is None
    assert (worse["runs"], worse["failed"], worse["best"]) == (4, 1, 5.0)
    assert worse["mean"] == np.mean(high) and worse["std"] == np.std(high, ddof=1)
    assert worse["median"] == 6.5 and worse["t_ave_s"] == 2.0 * np.mean(high)
    assert worse["evaluations_mean"] == 250.0 and worse["success_rate"] == 0.75


def test_report_files_and_table(reference, tmp_path):
    store, _, _ = reference
    report = write_report(store, tmp_path / "out")
    names = [
        "table.md",
        "table.csv",
        "comparison.csv",
        "boxplot.png",
        "convergence.png",
        "best_paths.png",
        "overlay.png",
    ]
    for name in names:
        path = tmp_path / "out" / name
        assert path.is_file() and path.stat().st_size > 100, name
    for name in names[3:]:
        assert (tmp_path / "out" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]
    with open(tmp_path / "out" / "table.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert [(r["scenario"], r["algorithm"]) for r in table] == [
        ("env1", "ga"),
        ("env1", "hgsa"),
        ("env2", "ga"),
        ("env2", "hgsa"),
    ]
    rows = load_rows(store)
    for r in table:
        fits = [
            x["fitness"]
            for x in rows
            if x["scenario"] == r["scenario"] and x["algorithm"] == r["algorithm"]
        ]
        assert int(r["runs"]) == 3 and int(r["failed"]) == 0
        assert float(r["best"]) == min(fits)
        assert float(r["success_rate"]) == 1.0
        if r["algorithm"] == "ga":
            assert 0.0 <= float(r["p_reference_lower"]) <= 1.0
        else:
            assert r["p_reference_lower"] == ""
    paper = {("env1", "ga"): "291.9517", ("env2", "hgsa"): "261.3471"}
    for r in table:
        if (r["scenario"], r["algorithm"]) in paper:
            assert r["paper_best"] == paper[(r["scenario"], r["algorithm"])]
    text = (tmp_path / "out" / "table.md").read_text()
    assert "291.9517" in text and "not comparable" in text and "Mann–Whitney" in text
    assert len(report.summary) == 4  # Table 1: the algorithms only (a planner has no fitness)
    # side by side: every algorithm and the planner, in each scenario
    with open(tmp_path / "out" / "comparison.csv", newline="") as fh:
        side = {(r["scenario"], r["algorithm"]): r for r in csv.DictReader(fh)}
    expected = [(s, a) for s in ("env1", "env2") for a in ("ga", "hgsa", "ompl-rrtconnect")]
    assert list(side) == expected
    for (scenario, name), r in side.items():
        assert f"| {scenario} | {name} |" in text
        runs = [x for x in rows if x["scenario"] == scenario and x["algorithm"] == name]
        assert r["kind"] == runs[0]["kind"] and int(r["runs"]) == 3
        assert float(r["success_rate"]) == 1.0 and float(r["query_s"]) > 0
        assert float(r["d_min_median"]) == np.median([x["metric_d_min"] for x in runs])
        assert float(r["length_ratio_median"]) >= 1.0
        if r["kind"] == "planner":  # its query is its planning: no tuning to pay first
            assert r["tuning_s"] == ""
            assert float(r["query_s"]) == np.median([x["time_s"] for x in runs])
        else:
            assert float(r["tuning_s"]) == np.mean([x["time_s"] for x in runs])


def test_the_box_plot_legend_names_the_mean_marker_it_draws():
    from matplotlib.colors import to_rgba

    from navopt.plot import boxplot_figure

    rows = [
        {"scenario": "s", "algorithm": a, "status": "ok", "fitness": f}
        for a in ("ga", "hgsa")
        for f in (1.0, 2.0, 4.0)
    ]
    fig = boxplot_figure(rows, ["s"], ["ga", "hgsa"])
    means = [line for line in fig.axes[0].lines if line.get_marker() == "^"]
    assert len(means) == 2
    hollow = all(to_rgba(line.get_markerfacecolor()) == to_rgba("white") for line in means)
    title = fig._suptitle.get_text()
    assert ("△: mean" if hollow else "▲: mean") in title
    assert ("▲" if hollow else "△") not in title


def test_a_pool_that_breaks_between_two_submissions_is_restarted(tmp_path, monkeypatch):
    """A worker may die while the driver stores another run; the next submit is then refused
    (BrokenProcessPool). The run is put back, the pool restarted, and the study completes."""
    from concurrent.futures.process import BrokenProcessPool

    from navopt.study.executors import LocalPool

    real = LocalPool.executor
    refused = []

    def executor(self):
        pool = real(self)
        if not refused:  # the first submission meets a pool that has just broken
            refused.append(True)

            class Broken:
                def submit(self, *args, **kwargs):
                    raise BrokenProcessPool("a child process terminated abruptly")

            return Broken()
        return pool

    monkeypatch.setattr(LocalPool, "executor", executor)
    study = StudyDefinition.build([ENV1], ["ga"], 2, options={"*": {"pop_size": 10}},
                                  stop=StopRule(max_evals=200))  # fmt: skip
    outcome = run_study(study, tmp_path / "s.db", workers=1)
    assert refused and outcome.computed == 2 and outcome.failed == 0
    rows = load_rows(tmp_path / "s.db")
    assert all(r["status"] == "ok" and r["attempts"] == 1 for r in rows)
