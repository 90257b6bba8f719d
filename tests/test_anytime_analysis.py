"""Anytime analysis (navopt.anytime_report): runtime profiles, ECDFs against a direct count on rows
written by hand, fixed-budget tables, ranks across scenarios, and the exports (tidy CSV,
IOHprofiler's folder parsed back) of a small real study, through the API and `navopt anytime`."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Text
from scipy.stats import friedmanchisquare
from typer.testing import CliRunner

from navopt.algorithms.termination import StopRule
from navopt.anytime_report import (
    DELTAS,
    best_known,
    cd_figure,
    ecdf,
    fixed_budget,
    fixed_budget_markdown,
    friedman,
    replayed,
    runtime_profile,
    targets,
    write_anytime,
)
from navopt.cli import app
from navopt.files import atomic_dir
from navopt.params import PARAM_NAMES
from navopt.study import RunKey, StudyDefinition, StudyError, StudyStore, load_rows, run_study
from navopt.study.store import row_from_reply

REPO = Path(__file__).resolve().parents[1]
PARAMS = dict.fromkeys(PARAM_NAMES, 1.0)


def row(scenario, algorithm, run, history, *, status="ok", kind="algorithm"):
    """A stored row as load_rows(with_result=True) gives it; `history`: (evaluations, best)."""
    return {
        "scenario": scenario,
        "algorithm": algorithm,
        "run": run,
        "seed": 100 + run,
        "kind": kind,
        "status": status,
        "result": {
            "params": PARAMS,
            "history": [
                {"generation": g + 1, "evaluations": e, "best": b}
                for g, (e, b) in enumerate(history)
            ],
        },
    }


# Two scenarios, two algorithms, two runs each; best so far after every generation.
ROWS = [
    row("a", "ga", 0, [(10, 20.0), (20, 15.0), (30, 12.0), (40, 10.0)]),
    row("a", "ga", 1, [(10, 30.0), (20, 11.0), (30, 11.0)]),  # stopped after 30
    row("a", "sa", 0, [(5, 40.0), (10, 25.0), (15, 10.5), (40, 10.5)]),
    row("a", "sa", 1, [(5, None), (10, 19.0), (40, 10.001)]),  # nothing feasible after 5
    row("b", "ga", 0, [(10, -4.0), (20, -5.0)]),
    row("b", "ga", 1, [(10, -2.0), (20, -3.0), (30, -4.9)]),
    row("b", "sa", 0, [(5, -1.0), (25, -4.99)]),
    row("b", "sa", 1, [(5, -3.0), (30, -3.5)]),
    # left out: a planner, a failed run, an ok run without a history
    row("a", "rrt", 0, [], kind="planner"),
    {**row("a", "ga", 2, [(10, 1.0)]), "status": "failed"},
    row("b", "sa", 2, []),
]


def direct_count(rows, goals, grid, keep):
    """The fraction of (run, target) pairs whose target the run's best so far reached (≤) by
    each evaluation count, counted pair by pair from the raw history rows."""
    pairs = []
    for r in rows:
        if not keep(r) or r["status"] != "ok" or r["kind"] != "algorithm":
            continue
        history = r["result"]["history"]
        if not history:
            continue
        for t in goals[r["scenario"]]:
            best, hit = math.inf, math.inf
            for h in history:
                if h["best"] is not None:
                    best = min(best, h["best"])
                if best <= t:
                    hit = h["evaluations"]
                    break
            pairs.append(hit)
    return [sum(1 for hit in pairs if hit <= e) / len(pairs) for e in grid]


def test_profiles_leave_out_planners_failed_runs_and_runs_without_history():
    def keys(profiles):
        return [(p.scenario, p.algorithm, p.run) for p in profiles]

    assert keys(runtime_profile(ROWS)) == [
        (r["scenario"], r["algorithm"], r["run"]) for r in ROWS[:8]
    ]


def test_a_profile_is_a_step_function_of_evaluations():
    (p,) = [q for q in runtime_profile(ROWS) if (q.scenario, q.algorithm, q.run) == ("a", "sa", 1)]
    assert p.length == 40
    values = p.at([4, 5, 9, 10, 39, 40, 41])
    # before the first generation's end: nothing; null best: inf; past the run's end its final
    # best stands
    assert np.isnan(values[0]) and values[-1] == 10.001
    assert values[1:3].tolist() == [math.inf, math.inf]
    assert values[3:6].tolist() == [19.0, 19.0, 10.001]
    assert p.hitting_times([100.0, 19.0, 18.0, 10.001, 10.0]).tolist() == [
        10.0,
        10.0,
        40.0,
        40.0,
        math.inf,
    ]


def test_targets_are_relative_to_each_scenarios_best_known_fitness():
    profiles = runtime_profile(ROWS)
    assert best_known(profiles) == {"a": 10.0, "b": -5.0}
    goals = targets(profiles)
    assert len(DELTAS) == 13 and DELTAS[0] == pytest.approx(1e-4) and DELTAS[-1] == 1.0
    assert np.allclose(goals["a"], 10.0 + 10.0 * np.array(DELTAS))
    assert np.allclose(goals["b"], -5.0 + 5.0 * np.array(DELTAS))  # |f_best| for a negative one
    assert np.allclose(targets(profiles, f_best={"a": 8.0})["a"], 8.0 * (1 + np.array(DELTAS)))


def test_ecdf_values_equal_a_direct_count_on_hand_written_rows():
    profiles = runtime_profile(ROWS)
    goals = {"a": [10.0, 10.001, 10.5, 12.0, 19.0, 30.0], "b": [-5.0, -4.95, -4.0, -3.0]}
    grid = [1, 5, 9, 10, 11, 15, 20, 25, 29, 30, 35, 40, 1000]
    pooled = ecdf(profiles, goals, grid)
    for algorithm in ("ga", "sa"):
        want = direct_count(ROWS, goals, grid, lambda r, a=algorithm: r["algorithm"] == a)
        assert pooled[algorithm].tolist() == pytest.approx(want)
    single = ecdf(profiles, goals, grid, per_instance=True)
    assert set(single) == {(s, a) for s in "ab" for a in ("ga", "sa")}
    for cell, curve in single.items():
        want = direct_count(
            ROWS, goals, grid, lambda r, cell=cell: (r["scenario"], r["algorithm"]) == cell
        )
        assert curve.tolist() == pytest.approx(want)
    # by hand: after 10 evaluations ga's runs on "a" (best 20 and 30) reach only the target 30;
    # in the end run 0 (10.0) reaches all 6, run 1 (11.0) 12, 19 and 30
    assert single[("a", "ga")][grid.index(10)] == pytest.approx(2 / 12)
    assert single[("a", "ga")][-1] == pytest.approx(9 / 12)
    assert single[("b", "sa")][-1] == pytest.approx(4 / 8)  # -4.99: 3 targets, -3.5: 1


def test_fixed_budget_takes_median_and_quartiles_over_the_runs_carrying_final_bests():
    cells = fixed_budget(runtime_profile(ROWS), (10, 35, 40))
    by = {(c["scenario"], c["algorithm"], c["budget"]): c for c in cells}
    assert by[("a", "ga", 10)] | {} == {
        "scenario": "a",
        "algorithm": "ga",
        "budget": 10,
        "runs": 2,
        "reached": 2,
        "median": 25.0,
        "q25": 22.5,
        "q75": 27.5,
    }
    # run 1 stopped after 30 evaluations at 11.0: that stands at 35, beside run 0's 12.0
    assert by[("a", "ga", 35)]["reached"] == 2 and by[("a", "ga", 35)]["median"] == 11.5
    assert by[("b", "ga", 35)]["reached"] == 2 and by[("b", "ga", 35)]["median"] == -4.95
    assert by[("a", "sa", 40)]["median"] == pytest.approx((10.5 + 10.001) / 2)
    table = fixed_budget_markdown(cells, (10, 35, 40))
    assert "| b | ga | -3.0000 [-3.5000, -2.5000] 2/2 | -4.9500 [-4.9750, -4.9250] 2/2 |" in table
    early = fixed_budget(runtime_profile(ROWS), (4,))
    assert all(c["reached"] == 0 and c["median"] is None for c in early if c["algorithm"] == "sa")


def _ranked_rows(medians):
    """One run per (scenario, algorithm) whose best after 10 evaluations is the given value."""
    return [row(s, a, 0, [(10, v)]) for s, values in medians.items() for a, v in values.items()]


# Median best fitness per scenario and algorithm: sa ranks first everywhere, ga and hgsa swap.
MEDIANS = {
    "s1": {"ga": 3.0, "sa": 1.0, "hgsa": 2.0},
    "s2": {"ga": 6.0, "sa": 4.0, "hgsa": 5.0},
    "s3": {"ga": 2.0, "sa": 1.0, "hgsa": 3.0},
    "s4": {"ga": 9.0, "sa": 7.0, "hgsa": 8.0},
}


def test_friedman_ranks_algorithms_across_scenarios():
    medians = MEDIANS
    ranking = friedman(runtime_profile(_ranked_rows(medians)), 10)
    assert ranking.tested and ranking.scenarios == ("s1", "s2", "s3", "s4")
    assert ranking.average_ranks == {"ga": 2.75, "sa": 1.0, "hgsa": 2.25}
    table = [[medians[s][a] for a in ("ga", "sa", "hgsa")] for s in medians]
    statistic, p = friedmanchisquare(*np.array(table).T)
    assert (ranking.statistic, ranking.p_value) == pytest.approx((statistic, p))
    assert ranking.pairwise.loc["sa", "ga"] < ranking.pairwise.loc["sa", "hgsa"] < 1
    # Demšar (2006), Table 5(a): q_0.05 = 2.343 for 3 algorithms; CD = q·sqrt(k(k+1)/(6N))
    assert ranking.critical_difference == pytest.approx(2.343 * math.sqrt(12 / 24), abs=1e-3)
    assert ranking.ranks_text() == "sa 1.00, hgsa 2.25, ga 2.75"
    # `default` (one evaluation) keeps its one fitness at every budget and is ranked with it
    one_evaluation = _ranked_rows(medians) + [row(s, "default", 0, [(1, 50.0)]) for s in medians]
    with_default = friedman(runtime_profile(one_evaluation), 10)
    assert with_default.tested and with_default.algorithms == ("ga", "sa", "hgsa", "default")
    assert with_default.average_ranks["default"] == 4.0
    # an algorithm whose first generation had not ended by the budget is left out, and named
    late = _ranked_rows(medians) + [row(s, "slow", 0, [(50, 0.5)]) for s in medians]
    without = friedman(runtime_profile(late), 10)
    assert without.tested and without.algorithms == ("ga", "sa", "hgsa")
    assert without.average_ranks == ranking.average_ranks
    assert without.note == "left out at 10 evaluations (no run got that far): slow"


def test_the_critical_difference_diagram_shows_a_dollar_in_a_name_as_typed():
    """A plugin's name is its author's text: between two $ matplotlib read mathematics."""
    medians = {
        s: {"$\\x$" if a == "ga" else a: m for a, m in ms.items()} for s, ms in MEDIANS.items()
    }
    fig = cd_figure(friedman(runtime_profile(_ranked_rows(medians)), 10))
    FigureCanvasAgg(fig).draw()  # a mathtext error would raise here
    assert any("\\$\\x\\$" in t.get_text() for t in fig.findobj(Text))


def test_friedman_says_why_it_does_not_test():
    one = friedman(runtime_profile(_ranked_rows({"s1": {"ga": 1.0, "sa": 2.0, "x": 3.0}})), 10)
    assert not one.tested and "2 scenarios" in one.note and "1 such scenario" in one.note
    two = friedman(
        runtime_profile(_ranked_rows({"s1": {"ga": 1.0, "sa": 2.0}, "s2": {"ga": 2.0, "sa": 1.0}})),
        10,
    )
    assert not two.tested and two.average_ranks == {"ga": 1.5, "sa": 1.5}
    assert "at least 3 algorithms" in two.note
    ties = friedman(
        runtime_profile(
            _ranked_rows({s: {"ga": 1.0, "sa": 1.0, "x": 1.0} for s in ("s1", "s2", "s3")})
        ),
        10,
    )
    assert not ties.tested and "ties" in ties.note and ties.average_ranks["x"] == 2.0
    late = friedman(runtime_profile(_ranked_rows({"s1": {"ga": 1.0}, "s2": {"ga": 2.0}})), 10)
    assert not late.tested and "1 algorithm" in late.note


def test_a_replayed_run_reproduces_its_records():
    (p,) = [q for q in runtime_profile(ROWS) if (q.scenario, q.algorithm, q.run) == ("a", "sa", 1)]
    values = replayed(p)
    assert len(values) == 40
    assert values[:9] == [19.0] * 9  # nothing finite before 10: the first finite record's value
    assert values[9:39] == [19.0] * 30 and values[39] == 10.001


def test_an_output_folder_is_replaced_only_when_complete(tmp_path):
    target = tmp_path / "ioh"
    target.mkdir()
    (target / "old.txt").write_text("old")
    with pytest.raises(RuntimeError), atomic_dir(target) as tmp:
        (tmp / "new.txt").write_text("new")
        raise RuntimeError("half way")
    assert [f.name for f in tmp_path.iterdir()] == ["ioh"]
    assert [f.name for f in target.iterdir()] == ["old.txt"]
    with atomic_dir(target) as tmp:
        (tmp / "new.txt").write_text("new")
    assert [f.name for f in target.iterdir()] == ["new.txt"]
    assert [f.name for f in tmp_path.iterdir()] == ["ioh"]
    (tmp_path / "file").write_text("keep")
    with pytest.raises(NotADirectoryError), atomic_dir(tmp_path / "file"):
        pass
    assert (tmp_path / "file").read_text() == "keep"
    assert sorted(f.name for f in tmp_path.iterdir()) == ["file", "ioh"]


# --------------------------------------------------------------------------------------------
# A small real study: 2 scenarios x 3 algorithms x 2 runs


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("anytime") / "study.db"
    study = StudyDefinition.build(
        [str(REPO / "scenarios" / "env1.json"), str(REPO / "scenarios" / "env2.json")],
        ["ga", "sa", "hgsa"],
        2,
        options={"*": {"pop_size": 10}},
        stop=StopRule(max_evals=300),
    )
    run_study(study, path, workers=1)
    return path


def _ioh_runs(folder: Path):
    """IOHprofiler's folder parsed back: (algorithm, function name) → [(json run, .dat rows)]."""
    out = {}
    for info in sorted(folder.glob("*/IOHprofiler_f*.json")):
        meta = json.loads(info.read_text())
        assert meta["maximization"] is False and meta["attributes"] == ["evaluations", "raw_y"]
        (scenario,) = meta["scenarios"]
        assert scenario["dimension"] == 7
        blocks = (info.parent / scenario["path"]).read_text().split("evaluations raw_y\n")[1:]
        runs = [[(int(e), float(y)) for e, y in map(str.split, b.splitlines())] for b in blocks]
        assert len(runs) == len(scenario["runs"])
        out[(meta["algorithm"]["name"], meta["function_name"])] = list(
            zip(scenario["runs"], runs, strict=True)
        )
    return out


def test_the_exports_hold_the_stores_values(store, tmp_path):
    report = write_anytime(store, tmp_path / "out", budgets=(100, 200), ioh=True)
    assert sorted(f.name for f in (tmp_path / "out").iterdir()) == [
        "anytime.csv",
        "cd.png",
        "ecdf.png",
        "fixed_budget.csv",
        "fixed_budget.md",
        "ioh",
    ]
    rows = [r for r in load_rows(store, with_result=True) if r["status"] == "ok"]
    assert len(rows) == len(report.profiles) == 12
    tidy = list(csv.DictReader(io.StringIO((tmp_path / "out" / "anytime.csv").read_text())))
    assert len(tidy) == sum(len(r["result"]["history"]) for r in rows)
    for r in rows:
        mine = [
            t
            for t in tidy
            if (t["scenario"], t["algorithm"], t["run"])
            == (r["scenario"], r["algorithm"], str(r["run"]))
        ]
        assert [int(t["evaluations"]) for t in mine] == [
            h["evaluations"] for h in r["result"]["history"]
        ]
        assert [float(t["best"]) for t in mine] == [h["best"] for h in r["result"]["history"]]
        assert {t["seed"] for t in mine} == {str(r["seed"])}

    exported = _ioh_runs(tmp_path / "out" / "ioh")
    assert set(exported) == {
        (a, f"navopt_{s}") for a in ("ga", "sa", "hgsa") for s in ("env1", "env2")
    }
    for (algorithm, function), runs in exported.items():
        stored = [
            r for r in rows if r["algorithm"] == algorithm and f"navopt_{r['scenario']}" == function
        ]
        assert len(runs) == len(stored) == 2
        for (info, dat), r in zip(runs, stored, strict=True):
            history = r["result"]["history"]
            assert info["evals"] == history[-1]["evaluations"] == r["evaluations"]
            assert info["best"]["y"] == min(h["best"] for h in history)
            # solve measures its answer again: the same fitness, up to the last bits
            assert info["best"]["y"] == pytest.approx(r["fitness"], rel=1e-12)
            # ioh logs the first evaluation, every strict improvement and the last evaluation
            logged = [(1, history[0]["best"])] + [
                (h["evaluations"], h["best"])
                for before, h in zip(history, history[1:], strict=False)
                if h["best"] < before["best"]
            ]
            if logged[-1][0] != info["evals"]:
                logged.append((info["evals"], history[-1]["best"]))
            assert [e for e, _ in dat] == [e for e, _ in logged]
            assert [y for _, y in dat] == pytest.approx([y for _, y in logged], abs=1e-9)


def test_the_command_writes_the_analysis_and_refuses_bad_input(store, tmp_path):
    runner = CliRunner()
    out = tmp_path / "report"
    done = runner.invoke(
        app, ["anytime", str(store), "--out", str(out), "--budgets", "5,100,200,5000"]
    )
    assert done.exit_code == 0, done.output
    assert "100 evaluations: Friedman p = " in done.output
    # past every run's end the final bests stand; before the first generation ended, nothing
    assert "5,000 evaluations: Friedman p = " in done.output
    assert "no test at 5 evaluations" in done.output
    assert sorted(f.name for f in out.iterdir()) == [
        "anytime.csv",
        "cd.png",
        "ecdf.png",
        "fixed_budget.csv",
        "fixed_budget.md",
    ]
    markdown = (out / "fixed_budget.md").read_text()
    assert "| env1 | ga | " in markdown and "– 0/2 |" in markdown
    again = runner.invoke(app, ["anytime", str(store), "--out", str(out), "--budgets", "5"])
    assert again.exit_code == 0 and "no cd.png" in again.output
    assert not (out / "cd.png").exists()  # not the earlier analysis's
    assert "No budget allowed a Friedman test" in (out / "fixed_budget.md").read_text()
    for args, said in [
        (["--budgets", "100,x"], "--budgets '100,x'"),
        (["--budgets", "0"], "--budgets '0'"),
        (["--budgets", ",".join(["5"] * 21)], "1 to 20"),
    ]:
        bad = runner.invoke(app, ["anytime", str(store), "--out", str(tmp_path / "b"), *args])
        assert bad.exit_code == 2 and said in bad.output and len(bad.output.splitlines()) == 1
    missing = runner.invoke(app, ["anytime", str(tmp_path / "no.db"), "--out", str(tmp_path / "b")])
    assert missing.exit_code == 2 and "no.db: no such study store" in missing.output
    not_a_dir = runner.invoke(app, ["anytime", str(store), "--out", str(store)])
    assert not_a_dir.exit_code == 2 and "--out" in not_a_dir.output
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "ioh").write_text("a file of the user's")
    taken = runner.invoke(app, ["anytime", str(store), "--out", str(tmp_path / "c"), "--ioh"])
    assert taken.exit_code == 2 and "ioh: exists and is not a directory" in taken.output
    assert [f.name for f in (tmp_path / "c").iterdir()] == ["ioh"]
    assert (tmp_path / "c" / "ioh").read_text() == "a file of the user's"
    assert not (tmp_path / "b").exists()


def test_a_store_without_histories_is_refused(tmp_path):
    """A store whose every run failed (written here as the driver would store them)."""
    path = tmp_path / "failed.db"
    study = StudyDefinition.build([str(REPO / "scenarios" / "env1.json")], ["ga"], 2)
    with StudyStore.create_or_resume(path, study) as db:
        for run in range(2):
            reply = {"status": "failed", "error": "boom"}
            db.put(row_from_reply(RunKey("env1", "ga", run), "algorithm", reply, 1))
    with pytest.raises(StudyError, match="failed.db: no run to analyse"):
        write_anytime(path, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_iohinspector_reads_the_exported_runs_back(store, tmp_path):
    """The IOHprofiler folder as the IOH project's own Python reader (iohinspector) loads it:
    every stored run, with the evaluations and best-so-far values ioh logged."""
    from iohinspector import DataManager

    write_anytime(store, tmp_path / "out", budgets=(100,), ioh=True)
    manager = DataManager()
    manager.add_folder(str(tmp_path / "out" / "ioh"))
    overview = manager.overview
    assert overview.height == 12 and manager.dimensions == (7,)
    assert set(overview["algorithm_name"]) == {"ga", "sa", "hgsa"}
    loaded = manager.load(monotonic=False, include_meta_data=True)
    exported = _ioh_runs(tmp_path / "out" / "ioh")
    for (algorithm, function), runs in exported.items():
        mine = loaded.filter(
            (loaded["algorithm_name"] == algorithm) & (loaded["function_name"] == function)
        )
        ids = sorted(set(mine["data_id"]))
        assert len(ids) == len(runs) == 2
        for data_id, (_, dat) in zip(ids, runs, strict=True):
            run = mine.filter(mine["data_id"] == data_id).sort("evaluations")
            assert run["evaluations"].to_list() == [e for e, _ in dat]
            assert run["raw_y"].to_list() == pytest.approx([y for _, y in dat], abs=1e-9)
