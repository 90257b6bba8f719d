"""The command line, through Typer's CliRunner and through the installed `navopt` executable."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from typer.testing import CliRunner

from navopt.cli import app
from navopt.params import PARAM_NAMES

ROOT = Path(__file__).resolve().parents[1]
ENV2 = str(ROOT / "scenarios" / "env2.json")
FAST = ["--max-evals", "400", "--option", "pop_size=20"]

runner = CliRunner()


def invoke(*args: str):
    return runner.invoke(app, list(args), env={"COLUMNS": "200"})


@pytest.fixture(scope="module")
def result_file(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "result.json"
    res = invoke("solve", ENV2, "--algo", "hgsa", "--seed", "3", *FAST, "--out", str(out))
    assert res.exit_code == 0, res.output
    return out


def test_solve_writes_the_documented_result(result_file):
    data = json.loads(result_file.read_text())
    for key in (
        "scenario",
        "algorithm",
        "seed",
        "params",
        "fitness",
        "objectives",
        "metrics",
        "reached",
        "collision",
        "path",
        "evaluations",
        "time_s",
        "navopt_version",
    ):
        assert key in data, key
    assert list(data["params"]) == list(PARAM_NAMES)
    assert data["algorithm"] == "hgsa" and data["seed"] == 3 and data["scenario"] == "env2"
    assert data["path"][0] == [2.0, 2.0]
    assert set(data["objectives"]) == {"length", "smoothness", "safety"}
    assert not any(p.name.startswith(".result") for p in result_file.parent.iterdir())


def test_solve_summary_and_json_output():
    res = invoke("solve", ENV2, "--algo", "ga", *FAST)
    assert res.exit_code == 0, res.output
    assert "fitness" in res.stdout and "evaluations" in res.stdout
    summary = res.stdout
    res = invoke("solve", ENV2, "--algo", "ga", *FAST, "--json")
    assert res.exit_code == 0
    doc = json.loads(res.stdout)
    assert doc["algorithm"] == "ga" and len(doc["path"]) >= 2
    # the summary shows how close the path is to the optimum, beside its length
    assert doc["reached"] and not doc["collision"] and doc["length_ratio_same_clearance"] >= 1
    length = f"length {doc['metrics']['length']:.2f}"
    assert f"{length} ({doc['length_ratio_same_clearance']:.3f}× the optimum)" in summary
    assert f"at equal clearance {doc['reference_clearance']:.2f}" in summary
    assert f"at clearance 0 (ratio {doc['length_ratio']:.3f})" in summary


def test_stall_tolerance_from_the_cli():
    # With a 50 % tolerance nothing after generation 1 counts: stalled after 1 + 20 generations.
    res = invoke("solve", ENV2, "--algo", "ga", "--option", "pop_size=20", "--stall-tol", "0.5")
    assert res.exit_code == 0, res.output
    assert "21 generations (stalled)" in res.stdout
    res = invoke("solve", ENV2, "--stall-tol", "1.5")
    assert res.exit_code == 2 and "--stall-tol" in res.stderr


def test_same_seed_same_result_from_the_cli():
    a = json.loads(invoke("solve", ENV2, "--algo", "sa", *FAST, "--json").stdout)
    b = json.loads(invoke("solve", ENV2, "--algo", "sa", *FAST, "--json").stdout)
    assert a["params"] == b["params"] and a["fitness"] == b["fitness"]


def test_algos_lists_builtins():
    res = invoke("algos", "--json")
    assert res.exit_code == 0
    rows = {row["name"]: row for row in json.loads(res.stdout)}
    assert {"ga", "sa", "hgsa", "nsga2"} <= set(rows)
    assert rows["nsga2"]["kind"] == "multi-objective"
    assert rows["hgsa"]["package"] == "navopt"
    assert "hgsa" in invoke("algos").stdout


def test_validate_describes_a_good_scenario():
    res = invoke("validate", ENV2)
    assert res.exit_code == 0
    assert "ok" in res.stdout and "14 obstacles" in res.stdout and "56 edges" in res.stdout


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ("{not json", "invalid JSON"),
        ('{"name": "x"}', "bounds"),
        ("[1, 2]", "top level"),
    ],
)
def test_bad_scenario_exits_2_with_one_line(tmp_path, content, needle):
    bad = tmp_path / "bad.json"
    bad.write_text(content)
    for command in (["validate", str(bad)], ["solve", str(bad)]):
        res = invoke(*command)
        assert res.exit_code == 2
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and str(bad) in lines[0] and needle in lines[0]
        assert "Traceback" not in res.output


def test_a_key_twice_in_a_scenario_or_a_result_is_exit_2_naming_it(tmp_path, result_file):
    """json.loads kept the last one silently."""
    scenario, result, fig = tmp_path / "s.json", tmp_path / "r.json", tmp_path / "p.png"
    scenario.write_text('{"bounds": [0, 0, 1, 1], ' + Path(ENV2).read_text().lstrip()[1:])
    result.write_text('{"fitness": 0, ' + result_file.read_text().lstrip()[1:])
    for command, name, key in (
        (["validate", scenario], scenario, "bounds"),
        (["plot", result, "--out", fig], result, "fitness"),
    ):
        res = invoke(*map(str, command))
        assert res.exit_code == 2, res.output
        assert res.stderr.strip() == f"error: {name}: duplicate key '{key}'"
    assert not fig.exists()


def test_unknown_algorithm_and_bad_options_exit_2(tmp_path):
    res = invoke("solve", ENV2, "--algo", "nope")
    assert res.exit_code == 2 and "unknown algorithm 'nope'" in res.stderr
    res = invoke("solve", ENV2, "--option", "pop_size=3")
    assert res.exit_code == 2 and "pop_size" in res.stderr
    for value, shown in (("4.0", "4.0"), ("abc", "'abc'")):
        res = invoke("solve", ENV2, "--algo", "ga", "--option", f"pop_size={value}")
        assert res.exit_code == 2, res.output
        assert f"pop_size must be an integer, got {shown}" in res.stderr
        assert len(res.stderr.strip().splitlines()) == 1 and "internal" not in res.stderr
    res = invoke("solve", ENV2, "--option", "colour=blue")
    assert res.exit_code == 2 and "colour" in res.stderr
    res = invoke("solve", ENV2, "--option", "novalue")
    assert res.exit_code == 2 and "--option" in res.stderr
    res = invoke("solve", ENV2, "--max-evals", "0")
    assert res.exit_code == 2
    out = tmp_path / "missing" / "r.json"
    res = invoke("solve", ENV2, *FAST, "--out", str(out))
    assert res.exit_code == 2 and "--out" in res.stderr and not out.exists()


def test_field_and_plot_commands(tmp_path, result_file):
    fig = tmp_path / "field.png"
    res = invoke("field", ENV2, "--params", "1,1,1,1,0.5,3,0.5", "--plot", str(fig))
    assert res.exit_code == 0, res.output
    assert fig.stat().st_size > 10_000
    fig2 = tmp_path / "field2.png"
    res = invoke("field", ENV2, "--result", str(result_file), "--plot", str(fig2))
    assert res.exit_code == 0 and fig2.exists()
    redraw = tmp_path / "redraw.png"
    res = invoke("plot", str(result_file), "--out", str(redraw))
    assert res.exit_code == 0 and redraw.stat().st_size > 10_000


def test_compare_draws_poor_beside_optimised(tmp_path, result_file):
    fig = tmp_path / "compare.png"
    res = invoke(
        "compare", str(result_file), "--params", "5,5,0.1,0.1,0.1,0.5,1", "--out", str(fig)
    )
    assert res.exit_code == 0, res.output
    assert fig.stat().st_size > 10_000
    res = invoke("compare", str(result_file), "--params", "5,5", "--out", str(fig))
    assert res.exit_code == 2 and "--params" in res.stderr


def test_a_result_drawn_over_another_scenario_is_refused(tmp_path, result_file):
    env3 = str(ROOT / "scenarios" / "env3.json")
    fig = tmp_path / "p.png"
    for command in ("plot", "compare"):
        extra = ["--params", "5,5,0.1,0.1,0.1,0.5,1"] if command == "compare" else []
        res = invoke(command, str(result_file), *extra, "--out", str(fig), "--scenario", env3)
        assert res.exit_code == 2, res.output
        (line,) = res.stderr.strip().splitlines()
        assert env3 in line and str(result_file) in line
        assert "'env3'" in line and "'env2'" in line and "obstacles" in line
        assert not fig.exists()
    # the same scenario from its file is fine, and so is a result without scenario_spec whose
    # scenario name matches; a name that does not match is refused
    res = invoke("plot", str(result_file), "--out", str(fig), "--scenario", ENV2)
    assert res.exit_code == 0 and fig.exists(), res.output
    bare = tmp_path / "bare.json"
    doc = json.loads(result_file.read_text())
    del doc["scenario_spec"]
    bare.write_text(json.dumps(doc))
    res = invoke("plot", str(bare), "--out", str(tmp_path / "q.png"), "--scenario", ENV2)
    assert res.exit_code == 0, res.output
    res = invoke("plot", str(bare), "--out", str(tmp_path / "r.png"), "--scenario", env3)
    assert res.exit_code == 2 and "name differ" in res.stderr


def test_field_and_plot_errors(tmp_path):
    fig = tmp_path / "f.png"
    res = invoke("field", ENV2, "--params", "1,2,3", "--plot", str(fig))
    assert res.exit_code == 2 and "--params" in res.stderr and not fig.exists()
    res = invoke("field", ENV2, "--plot", str(fig))
    assert res.exit_code == 2 and "exactly one" in res.stderr
    broken = tmp_path / "r.json"
    broken.write_text(json.dumps({"scenario": "env2", "params": {"d1": 1}, "path": []}))
    res = invoke("plot", str(broken), "--out", str(fig))
    assert res.exit_code == 2 and str(broken) in res.stderr and "params" in res.stderr


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"history": "oops"}, "history"),
        ({"history": [{"generation": 1, "evaluations": 50, "best": "x"}]}, "history[0].best"),
        # rows navopt never writes; the first two made `navopt plot` exit 1 (its axis overflowed)
        (
            {"history": [{"generation": 1, "evaluations": -5, "best": 1e308}]},
            "history[0].evaluations: Input should be greater than or equal to 0",
        ),
        (
            {"history": [{"generation": 1, "evaluations": 5, "best": -1e308}]},
            "history[0].best: Input should be greater than or equal to 0",
        ),
        ({"history": [{"generation": 1.0, "evaluations": 5, "best": 1}]}, "history[0].generation"),
        (
            {
                "history": [
                    {"generation": 1, "evaluations": 50, "best": 2},
                    {"generation": 2, "evaluations": 40, "best": 1},
                ]
            },
            "history[1].evaluations: 40 after 50: goes back",
        ),
        (
            {
                "history": [
                    {"generation": 2, "evaluations": 50, "best": None},
                    {"generation": 1, "evaluations": 60, "best": 1},
                ]
            },
            "history[1].generation: 1 after 2: goes back",
        ),
        ({"fitness": "x"}, "fitness"),
        ({"metrics": {"d_min": "far"}}, "metrics.d_min"),
        (
            {
                "params": {
                    "q_goal": 1,
                    "k1": 1,
                    "q_obstacle": 1,
                    "k2": 1,
                    "d1": 1,
                    "d2": 2,
                    "step": -1,
                }
            },
            "step: must be a positive",
        ),
        ({"reference_clearance": None}, "reference_clearance"),
        ({"seed": 1.5}, "seed"),
    ],
)
def test_a_result_file_the_figures_cannot_use_exits_2(tmp_path, result_file, change, needle):
    doc = json.loads(result_file.read_text())
    assert doc["optimal_path_same_clearance"]  # the reference_clearance case needs one
    broken = tmp_path / "r.json"
    broken.write_text(json.dumps({**doc, **change}))
    fig = tmp_path / "p.png"
    commands = [["plot", str(broken), "--out", str(fig)]]
    if "params" in change:
        commands.append(["field", ENV2, "--result", str(broken), "--plot", str(fig)])
    for command in commands:
        res = invoke(*command)
        assert res.exit_code == 2, res.output
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and str(broken) in lines[0] and needle in lines[0], lines
        assert not fig.exists()


def test_version():
    res = invoke("--version")
    assert res.exit_code == 0 and res.stdout.startswith("navopt ")


def test_installed_command_in_a_subprocess(tmp_path, result_file):
    assert shutil.which("navopt"), "the navopt console script is not installed"
    env = {**os.environ, "COLUMNS": "200"}
    out = tmp_path / "r.json"
    done = subprocess.run(
        ["navopt", "solve", ENV2, "--algo", "hgsa", "--seed", "3", *FAST, "--out", str(out)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    # Another process, the same seed: the same result to the bit as the in-process run.
    here, there = json.loads(result_file.read_text()), json.loads(out.read_text())
    assert there["params"] == here["params"] and there["fitness"] == here["fitness"]
    assert there["path"] == here["path"]
    bad = subprocess.run(
        ["navopt", "validate", str(tmp_path / "absent.json")],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "absent.json" in bad.stderr
    usage = subprocess.run(["navopt", "solve"], capture_output=True, text=True, check=False)
    assert usage.returncode == 2


def test_pareto_writes_a_feasible_front(tmp_path):
    out = tmp_path / "pareto"
    res = invoke("pareto", ENV2, "--out", str(out), "--max-evals", "600", "--pop-size", "20")
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "front.json").read_text())
    assert doc["front"] and 0 < doc["hypervolume"] <= 1
    for point in doc["front"]:
        assert point["reached"] and not point["collision"]
        assert set(point["objectives"]) == {"length", "smoothness", "safety"}
    assert (out / "front.png").stat().st_size > 10_000
    a_file = tmp_path / "file"
    a_file.write_text("x")
    res = invoke("pareto", ENV2, "--out", str(a_file))
    assert res.exit_code == 2 and "--out" in res.stderr


def test_study_runs_resumes_and_refuses_another_definition(tmp_path):
    store, out = tmp_path / "s.db", tmp_path / "report"
    args = [
        "study",
        ENV2,
        "--algo",
        "ga",
        "--runs",
        "2",
        "--store",
        str(store),
        "--out",
        str(out),
        "--workers",
        "1",
        "--max-evals",
        "300",
        "--option",
        "pop_size=20",
    ]
    res = invoke(*args)
    assert res.exit_code == 0, res.output
    assert "2/2 runs stored" in res.stdout and (out / "table.md").exists()
    res = invoke(*args)
    assert res.exit_code == 0 and "2 found" in res.stdout
    res = invoke(*[a if a != "ga" else "sa" for a in args])
    assert res.exit_code == 2 and str(store) in res.stderr
    res = invoke("study", "--algo", "ga", "--store", str(store), "--out", str(out))
    assert res.exit_code == 2 and "SCENARIO" in res.stderr
    res = invoke("study", "--paper", ENV2, "--store", str(store), "--out", str(out))
    assert res.exit_code == 2 and "--paper" in res.stderr


def test_study_mixes_algorithms_and_planners(tmp_path):
    store, out = tmp_path / "s.db", tmp_path / "report"
    args = ["study", ENV2, "--runs", "1", "--store", str(store), "--out", str(out)]
    args += ["--workers", "1", "--planner", "ompl-rrtconnect", "--budget", "200"]
    res = invoke(*args, "--algo", "ga", *FAST)
    assert res.exit_code == 0, res.output
    assert "2/2 runs stored" in res.stdout
    text = (out / "table.md").read_text()
    assert "| env2 | ga | algorithm |" in text and "| env2 | ompl-rrtconnect | planner |" in text
    res = invoke(*args, "--algo", "ga", *FAST, "--clearance", "0.2")
    assert res.exit_code == 2 and "definition of planner ompl-rrtconnect" in res.stderr
    res = invoke(*args[:-2], "--budget", "soon")
    assert res.exit_code == 2 and "budget" in res.stderr and len(res.stderr.splitlines()) == 1
    res = invoke("study", ENV2, "--algo", "ga", "--budget", "200", "--store", str(store))
    assert res.exit_code == 2 and "need a --planner" in res.stderr


def test_bad_outputs_and_inputs_are_refused_before_any_work(tmp_path, result_file):
    res = invoke("solve", ENV2, *FAST, "--out", str(tmp_path))
    assert res.exit_code == 2 and "--out" in res.stderr and "directory" in res.stderr
    res = invoke("solve", ENV2, *FAST, "--plot", str(tmp_path / "p.jpg"))
    assert res.exit_code == 2 and "--plot" in res.stderr and "fitness" not in res.stdout
    res = invoke("field", ENV2, "--params", "1,1,1,1,0,3,0.5", "--plot", str(tmp_path / "f.png"))
    assert res.exit_code == 2 and "--params" in res.stderr and "positive" in res.stderr
    res = invoke("field", ENV2, "--params", "1_0,1,1,1,1,3,0.5", "--plot", str(tmp_path / "f.png"))
    assert res.exit_code == 2 and "'1_0' is not a number" in res.stderr  # float() read 10
    # Q_o past any scenario's param_bounds: every step of the path was NaN, then a GEOS error
    res = invoke(
        "field", ENV2, "--params", "1,1,1e308,1,1,3,0.5", "--plot", str(tmp_path / "f.png")
    )
    assert res.exit_code == 2 and "q_obstacle: must be a positive number of at most" in res.stderr
    doc = json.loads(result_file.read_text())
    broken = tmp_path / "r.json"
    broken.write_text(json.dumps({**doc, "path": [[1, 2, 3]]}))
    res = invoke("plot", str(broken), "--out", str(tmp_path / "p.png"))
    assert res.exit_code == 2 and str(broken) in res.stderr and "path" in res.stderr
    a_file = tmp_path / "file"
    a_file.write_text("x")
    args = ["study", ENV2, "--algo", "ga", "--runs", "1", "--store", str(tmp_path / "s.db")]
    res = invoke(*args, "--out", str(a_file))
    assert res.exit_code == 2 and "--out" in res.stderr
    assert not (tmp_path / "s.db").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "r.json"]


@pytest.mark.parametrize("command", [["validate", ENV2], ["algos"]], ids=["validate", "algos"])
def test_a_closed_stdout_pipe_ends_quietly(command):
    """`navopt validate ... | head -c 0`, `navopt algos | true`: no 'internal error', the shell's
    141 (rich's own handler would exit 1 for algos' table). The pipe's reading end is closed
    before navopt starts, so its output always meets a broken pipe."""
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        done = subprocess.run(
            ["navopt", *command],
            stdout=write_end,
            stderr=subprocess.PIPE,
            text=True,
            check=False,
        )
    finally:
        os.close(write_end)
    assert done.returncode == 141, done.stderr
    assert "internal error" not in done.stderr


def test_solve_and_plan_say_which_reference_was_not_computed(monkeypatch):
    from navopt.geometry import optimum

    optimum._solve.cache_clear()  # a reference computed before would be reused
    optimum._region.cache_clear()
    monkeypatch.setenv("NAVOPT_MAX_BUFFER_PAIRS", "1")
    res = invoke("solve", ENV2, "--algo", "ga", "--seed", "5", *FAST)
    assert res.exit_code == 0, res.output
    assert "× the optimum at clearance 0" in res.output
    assert "  not computed: the reference at clearance " in res.output
    assert "over the limit of 1 (raise with NAVOPT_MAX_BUFFER_PAIRS=N)" in res.output
    res = invoke("solve", ENV2, "--algo", "ga", "--seed", "5", *FAST, "--json")
    assert "over the limit of 1 " in json.loads(res.stdout)["reference_skipped"]
    res = invoke("plan", ENV2, "--planner", "ompl-rrtconnect", "--seed", "5")
    assert res.exit_code == 0, res.output
    assert "no ratio: its reference was not computed" in res.output
    assert "  not computed: the reference at clearance " in res.output
