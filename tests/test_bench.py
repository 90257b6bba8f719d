"""`navopt bench`: suites of hashed instances, run as a study (resumable after kill -9, the same
seed giving the same stored results), map-level problems and the anytime hypervolume in the
store, and the report."""

from __future__ import annotations

import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from navopt.bench import BenchError, bench_definition, load_suite, run_bench, shipped
from navopt.bench.run import bench_stop, write_bench_report
from navopt.registry import PluginError
from navopt.study import load_rows
from navopt.study.hypervolume import HypervolumeTrace, normalised_hypervolume
from navopt.tuning import tune

DATA = Path(__file__).parent / "data" / "bench"
TINY = DATA / "tiny-v1.json"
TUNING = DATA / "tiny-tuning-v1.json"
ALGOS = ("random", "hgsa", "nsga2")
RUNS, BUDGET = 2, 100
TOTAL = 2 * len(ALGOS) * RUNS
NAVOPT = [sys.executable, "-c", "from navopt.cli import main; main()"]
# what a rerun may change: when and where a run ran, how often it was tried
MACHINE = ("time_s", "worker", "finished_at", "attempts")


def bench(*args, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*NAVOPT, "bench", *map(str, args)],
        capture_output=True, text=True, env={**os.environ, "COLUMNS": "200"}, **kwargs,
    )  # fmt: skip


def bench_args(store: Path, out: Path, workers: int = 2) -> list:
    algos = [a for name in ALGOS for a in ("--algo", name)]
    return [TINY, *algos, "--runs", RUNS, "--budget", BUDGET, "--store", store, "--out", out,
            "--workers", workers]  # fmt: skip


def comparable(rows) -> list[dict]:
    """The stored rows without what depends on the machine or the moment."""
    out = []
    for row in rows:
        row = {k: v for k, v in row.items() if k not in MACHINE}
        row["result"] = {k: v for k, v in row["result"].items() if k != "time_s"}
        out.append(row)
    return out


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """One uninterrupted bench of the tiny suite: (store, report folder, process)."""
    where = tmp_path_factory.mktemp("bench")
    store, out = where / "b.db", where / "report"
    done = bench(*bench_args(store, out), timeout=900)
    return store, out, done


def test_the_shipped_suites_load_and_name_their_instances_by_suite_and_version():
    suites = shipped()
    assert {"paper", "traps", "maps", "map-tuning"} <= set(suites)
    for name in ("paper", "traps", "maps", "map-tuning"):
        suite = load_suite(name)
        assert (suite.name, suite.version) == (name, 1)
        for scenario, instance in zip(suite.scenarios(), suite.instances, strict=True):
            assert scenario.name == f"{name}-v1.{instance.name}"
    assert {i.scenario.model for i in load_suite("maps").instances} == {"guided"}
    assert {i.kind for i in load_suite("map-tuning").instances} == {"map-tuning"}
    assert [i.name for i in load_suite("paper").instances] == ["env1", "env2", "env3"]


def test_a_changed_instance_is_refused_under_the_old_version(tmp_path):
    copy = tmp_path / "bench"
    shutil.copytree(DATA, copy)
    assert load_suite(copy / "tiny-v1.json").version == 1
    scenario = copy / "tiny" / "env1.json"
    data = json.loads(scenario.read_text())
    data["goal"] = [data["goal"][0] - 1.0, data["goal"][1]]
    scenario.write_text(json.dumps(data))
    with pytest.raises(BenchError, match=r"instances\[0\] \(env1\): sha256: .* new version"):
        load_suite(copy / "tiny-v1.json")
    done = bench(copy / "tiny-v1.json", "--algo", "random", "--store", tmp_path / "s.db",
                 "--out", tmp_path / "out")  # fmt: skip
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "env1" in done.stderr and "sha256" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "s.db").exists() and not (tmp_path / "out").exists()
    queries = copy / "tiny" / "grid_queries.json"
    data = json.loads(queries.read_text())
    data["heldout"] = data["heldout"][:1]
    queries.write_text(json.dumps(data))
    with pytest.raises(BenchError, match=r"\(grid\): sha256"):
        load_suite(copy / "tiny-tuning-v1.json")


def test_an_unknown_suite_or_a_bad_suite_file_is_one_line_and_exit_2(tmp_path):
    done = bench("no-such-suite", "--algo", "random")
    assert done.returncode == 2 and "unknown suite 'no-such-suite'" in done.stderr
    assert "traps" in done.stderr
    bad = tmp_path / "bad-v1.json"
    bad.write_text(json.dumps({"suite": "bad", "version": 2, "instances": []}))
    with pytest.raises(BenchError, match="suite and version must match the file's name"):
        load_suite(bad)


def test_a_suite_of_too_many_instances_is_refused_before_any_is_read(tmp_path, monkeypatch):
    monkeypatch.setattr("navopt.bench.suite.MAX_INSTANCES", 2)
    entry = {"name": "e", "scenario": "absent.json", "sha256": "0" * 64}  # never read
    big = tmp_path / "big-v1.json"
    big.write_text(json.dumps({"suite": "big", "version": 1, "instances": [entry] * 3}))
    with pytest.raises(BenchError, match=r"big-v1.json: instances: 3, over the limit of 2$"):
        load_suite(big)


def test_bench_runs_every_instance_algorithm_and_run_and_writes_the_report(tiny):
    store, out, done = tiny
    assert done.returncode == 0, done.stderr
    assert f"{TOTAL}/{TOTAL} runs stored" in done.stdout
    rows = load_rows(store, with_result=True)
    assert len(rows) == TOTAL and all(r["status"] == "ok" for r in rows)
    assert {r["scenario"] for r in rows} == {"tiny-v1.env1", "tiny-v1.wall-guided"}
    for name in ("bench.md", "ecdf.png", "fixed_budget.md", "fixed_budget.csv", "anytime.csv"):
        assert (out / name).stat().st_size > 0
    for name in ("ecdf.png", "fixed_budget.md"):
        assert (out / "hypervolume" / name).stat().st_size > 0
    fitness = (out / "fixed_budget.md").read_text()
    assert "random" in fitness and "hgsa" in fitness and "nsga2" not in fitness
    assert "nsga2" in (out / "hypervolume" / "fixed_budget.md").read_text()
    text = (out / "bench.md").read_text()
    assert load_suite(TINY).instances[0].sha256 in text
    for row in rows:
        if row["algorithm"] == "nsga2":
            hv = np.array(row["hypervolume"])
            assert hv[0, 0] >= 1 and hv[-1, 0] == row["result"]["hypervolume"][-1][0]
            assert (np.diff(hv[:, 0]) > 0).all() and (np.diff(hv[:, 1]) >= 0).all()
            assert 0 < hv[-1, 1] <= 1
        else:
            assert row["hypervolume"] is None
            assert row["evaluations"] >= BUDGET  # the stall rule does not stop a bench run


def test_a_bench_killed_mid_run_resumes_without_losing_or_repeating_a_run(tiny, tmp_path):
    """kill -9 the driver while runs are in flight, rerun: the store ends with every run once,
    and the same rows (seeds, fitness, parameters, records) as the uninterrupted bench."""
    reference, _, done = tiny
    assert done.returncode == 0, done.stderr
    store, out = tmp_path / "k.db", tmp_path / "report"
    args = [*NAVOPT, "bench", *map(str, bench_args(store, out, 1))]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    stored, deadline = 0, time.monotonic() + 600
    while time.monotonic() < deadline and proc.poll() is None:
        if store.exists():
            try:
                with sqlite3.connect(store, timeout=1) as conn:
                    stored = conn.execute("SELECT count(*) FROM runs").fetchone()[0]
            except sqlite3.OperationalError:  # the table is not made yet
                stored = 0
            if stored >= 2:
                break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    with sqlite3.connect(store) as conn:
        kept = conn.execute("SELECT count(*) FROM runs").fetchone()[0]
    assert 2 <= kept < TOTAL, "the kill did not land mid-bench"
    again = bench(*bench_args(store, out), timeout=900)
    assert again.returncode == 0, again.stderr
    assert f"{kept} found, {TOTAL - kept} computed" in again.stdout
    rows = load_rows(store, with_result=True)
    keys = [(r["scenario"], r["algorithm"], r["run"]) for r in rows]
    assert len(keys) == len(set(keys)) == TOTAL
    assert comparable(rows) == comparable(load_rows(reference, with_result=True))


def test_a_bench_on_a_dask_cluster_stores_the_same_rows(tiny, tmp_path):
    import distributed  # a test extra: missing it must fail, not skip

    reference, _, done = tiny
    assert done.returncode == 0, done.stderr
    with distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address="127.0.0.1:0",
        host="127.0.0.1",
    ) as cluster:  # fmt: skip
        store = tmp_path / "dask.db"
        args = bench_args(store, tmp_path / "out")
        ran = bench(*args, "--scheduler", cluster.scheduler_address, timeout=900)
    assert ran.returncode == 0, ran.stderr
    assert "on Dask cluster" in ran.stdout
    assert comparable(load_rows(store, with_result=True)) == comparable(
        load_rows(reference, with_result=True)
    )


def test_map_level_problems_are_stored_with_their_held_out_figures(tmp_path):
    suite = load_suite(TUNING)
    store = tmp_path / "t.db"
    outcome = run_bench(suite, ["random"], 1, 60, store, workers=1)
    assert outcome.complete and outcome.failed == 0
    (row,) = load_rows(store, with_result=True)
    result, instance = row["result"], suite.instances[0]
    assert row["scenario"] == "tiny-tuning-v1.grid" and result["map_tuning"]
    assert result["held_out"]["queries"] == len(instance.heldout) == 2
    assert result["training"]["queries"] == len(instance.training) == 2
    alone = tune(
        suite.scenarios()[0], instance.training, "random", seed=row["seed"],
        stop=bench_stop(60), heldout=instance.heldout,
    ).field  # fmt: skip
    assert result["params"] == alone.params.to_dict()
    assert result["held_out"] == alone.figures["heldout"]
    assert row["fitness"] == alone.history[-1]["best"] and row["anytime"]
    write_bench_report(store, tmp_path / "out", budgets=[60], suite=suite)
    text = (tmp_path / "out" / "bench.md").read_text()
    assert "Held-out success" in text and "tiny-tuning-v1.grid | random | 1 |" in text
    with pytest.raises(PluginError, match="map-level tuning problems are run single-objective"):
        bench_definition(suite, ["nsga2"], 1, 60).validate_plugins()


def test_hypervolume_against_hand_computed_2d_and_3d_cases():
    # 2-D, ref (1, 1): (0.2, 0.6) and (0.5, 0.3) dominate 0.8·0.4 + 0.5·0.3 = 0.47
    assert normalised_hypervolume([[0.2, 0.6], [0.5, 0.3]], [1, 1]) == pytest.approx(0.47)
    # scaled: the same points with the reference (2, 4)
    assert normalised_hypervolume([[0.4, 2.4], [1.0, 1.2]], [2, 4]) == pytest.approx(0.47)
    # 3-D: boxes 0.5³ and 0.75·0.25·0.5, overlapping in 0.5·0.25·0.5: 0.125 + 0.09375 - 0.0625
    points = [[0.5, 0.5, 0.5], [0.25, 0.75, 0.5]]
    assert normalised_hypervolume(points, [1, 1, 1]) == pytest.approx(0.15625)
    assert normalised_hypervolume(np.empty((0, 3)), [1, 1, 1]) == 0.0
    # a point beyond the reference point counts only inside the box
    assert normalised_hypervolume([[0.5, 2.0]], [1, 1]) == 0.0
    trace = HypervolumeTrace([1.0, 1.0])
    trace.add([[0.5, 0.5], [0.1, 0.1]], [[0.0], [1.0]])  # the second row is infeasible
    trace.add([[0.9, 0.9]], [[0.0]])  # dominated: nothing changes
    trace.add([[0.2, 0.6], [0.5, 0.3]], [[-1.0], [0.0]])
    assert trace.evaluations == 5
    (e1, h1), (e3, h3) = trace.record()[0], trace.record()[-1]
    assert (e1, e3) == (2, 5)
    assert h1 == pytest.approx(0.25) and h3 == pytest.approx(0.47)
