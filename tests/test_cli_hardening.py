"""Bad input the CLI meets, each refused with one clean line and exit status 2: foreign and
damaged study stores, sizes beyond navopt's limits, seeds no generator takes, terminal control
characters in user strings, library warnings before an error."""

from __future__ import annotations

import json
import math
import os
import sqlite3
import sys
import time
import warnings
from pathlib import Path
from types import SimpleNamespace

import pytest
import typer
from conftest import invoke, one_error_line

from navopt.cli import MAX_RUNS, UsageProblem, _progress, _reported
from navopt.options import MAX_MOVES, MAX_POPULATION
from navopt.planners import PlannerError
from navopt.planners.ompl import OMPL_SEEDS, _ompl_seed
from navopt.report import write_report
from navopt.scenario import Scenario
from navopt.solver import solve
from navopt.study import StudyDefinition, StudyError, StudyStore, print_progress
from navopt.study.store import row_from_reply

ROOT = Path(__file__).resolve().parents[1]
ENV1 = ROOT / "scenarios" / "env1.json"


# -- study stores ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("content", "needle"), [(b"hello\n", "not an SQLite database"), (b"SQLite format 3\x00", "")]
)
def test_a_file_that_is_not_sqlite_is_refused_before_any_file_appears(tmp_path, content, needle):
    junk = tmp_path / "s.db"
    junk.write_bytes(content)
    definition = StudyDefinition.build([str(ENV1)], ["ga"], 1)
    with pytest.raises(StudyError, match=f"not a navopt study store.*{needle}"):
        StudyStore.create_or_resume(junk, definition)
    assert [p.name for p in tmp_path.iterdir()] == ["s.db"] and junk.read_bytes() == content


def test_a_store_that_is_not_a_regular_file_is_refused(tmp_path):
    definition = StudyDefinition.build([str(ENV1)], ["ga"], 1)
    with pytest.raises(StudyError, match="not a regular file"):
        StudyStore.create_or_resume(Path("/dev/null"), definition)


@pytest.fixture
def stored(tmp_path) -> Path:
    """A store of one finished run of ga on env1, as the driver writes it."""
    path = tmp_path / "s.db"
    definition = StudyDefinition.build([str(ENV1)], ["ga"], 1)
    (key,) = definition.keys()
    result = solve(Scenario.load(ENV1), "ga", seed=key.seed, options={"pop_size": 4})
    reply = {"status": "ok", "result": result.to_dict(), "worker": "test"}
    with StudyStore.create_or_resume(path, definition) as db:
        db.put(row_from_reply(key, "algorithm", reply, attempts=1))
    with StudyStore.read(path) as db:
        assert len(db.rows(with_result=True)) == 1  # sound before it is damaged
    return path


def _sql(path: Path, statement: str) -> None:
    conn = sqlite3.connect(path)
    with conn:
        conn.execute(statement)
    conn.close()


@pytest.mark.parametrize(
    ("statement", "needle"),
    [
        ("UPDATE runs SET fitness = 'abc'", "run env1/ga/0: fitness: not a number"),
        ("UPDATE runs SET result = '{\"path\": [1, '", "run env1/ga/0: result: not valid JSON"),
        ("UPDATE runs SET result = '[1, 2]'", "run env1/ga/0: result: not a JSON object"),
        ("UPDATE study SET scenarios = 'x'", "study.scenarios: not valid JSON"),
        # What the report reads of a result: each was a KeyError (exit 1), and nesting past
        # Python's stack a RecursionError.
        (
            "UPDATE runs SET result = json_remove(result, '$.path')",
            "run env1/ga/0: result: path: missing",
        ),
        (
            "UPDATE runs SET result = json_remove(result, '$.metrics')",
            "run env1/ga/0: result: metrics: miss",
        ),
        (
            "UPDATE runs SET result = json_remove(result, '$.params')",
            "run env1/ga/0: result: params: miss",
        ),
        (
            "UPDATE runs SET result = json_set(result, '$.path[0]', json('[\"a\", 1]'))",
            r"run env1/ga/0: result: path\[0\]\[0\]: Input should be a valid number",
        ),
        (
            f"UPDATE runs SET anytime = '{'[' * 100_000}{']' * 100_000}'",
            "run env1/ga/0: anytime: not valid JSON",
        ),
    ],
    ids=lambda value: value if len(value) < 80 else f"{value[:40]}...",
)
def test_a_bad_stored_value_is_bad_input_naming_the_store_and_the_run(
    stored, tmp_path, statement, needle
):
    _sql(stored, statement)
    with pytest.raises(StudyError, match=f"^{stored}: {needle}"):
        write_report(stored, tmp_path / "report")


def _damage_page(path: Path, page: int) -> None:
    """Overwrite one page of the database file with noise, as a bad disk sector would."""
    conn = sqlite3.connect(path)
    conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    size = conn.execute("PRAGMA page_size").fetchone()[0]
    conn.close()
    with open(path, "r+b") as handle:
        handle.seek((page - 1) * size)
        handle.write(bytes(range(256)) * (size // 256))


def test_a_corrupted_page_is_bad_input_not_an_internal_error(stored, tmp_path):
    runs_page = (
        sqlite3.connect(stored)
        .execute("SELECT rootpage FROM sqlite_master WHERE name = 'runs'")
        .fetchone()[0]
    )
    _damage_page(stored, runs_page)
    with pytest.raises(StudyError, match=f"^{stored}: damaged study store"):
        write_report(stored, tmp_path / "report")
    res = invoke("study", ENV1, "--algo", "ga", "--runs", "1", "--store", stored, "--out",
                 tmp_path / "report")  # fmt: skip
    one_error_line(res, str(stored), "damaged study store")


# -- sizes and seeds -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["study", ENV1, "--algo", "ga", "--runs", "1000000000"], ["--runs", str(MAX_RUNS)]),
        (["study", ENV1, "--algo", "ga", "--workers", "100000"], ["--workers", "at most"]),
        (["solve", ENV1, "--max-generations", "10000000"], ["--max-generations", "at most"]),
        (["solve", ENV1, "--stall", "10000000"], ["--stall", "at most"]),
        (["pareto", ENV1, "--out", "f", "--seeds", "1000000"], ["--seeds", "at most"]),
        (["pareto", ENV1, "--out", "f", "--pop-size", "10**9"], ["--pop-size"]),
        (["solve", ENV1, "-o", "pop_size=1000000000"], ["pop_size", str(MAX_POPULATION)]),
        (["solve", ENV1, "--algo", "nsga2", "-o", "pop_size=1000000"], ["pop_size", "at most"]),
        (["solve", ENV1, "--algo", "hgsa", "-o", "sa_moves=10**9"], ["sa_moves", str(MAX_MOVES)]),
        (["study", ENV1, "--algo", "ga", "-o", "pop_size=1000000000"], ["pop_size", "at most"]),
        (["plan", ENV1, "--planner", "ompl-prmstar", "--budget", "10**9"], ["--budget", "at most"]),
        (["study", ENV1, "--planner", "ompl-prmstar", "--budget", "10**9"], ["--budget", "1000"]),
    ],
)  # fmt: skip
def test_a_size_beyond_the_limit_is_refused_in_seconds(tmp_path, monkeypatch, args, needles):
    monkeypatch.chdir(tmp_path)
    args = [str(a).replace("10**9", "1000000000") for a in args]
    started = time.perf_counter()
    res = invoke(*args)
    assert time.perf_counter() - started < 20
    if "--pop-size" in args:  # Typer parses it; navopt's limit refuses it
        needles = ["--pop-size", str(MAX_POPULATION)]
    one_error_line(res, *needles)
    assert not (tmp_path / "study.db").exists()


@pytest.mark.parametrize("seed", ["-1", str(2**64)])
@pytest.mark.parametrize(
    "command", [["solve"], ["pareto", "--out", "front"], ["tune", "--out", "t.json"]]
)
def test_a_seed_below_0_or_over_64_bits_is_bad_input(tmp_path, monkeypatch, command, seed):
    """Over 64 bits a seed would be written into a result that navopt's readers refuse."""
    monkeypatch.chdir(tmp_path)
    res = invoke(command[0], ENV1, *command[1:], "--seed", seed)
    one_error_line(res, f"--seed {seed}", "non-negative integer of at most 64 bits")
    assert list(tmp_path.iterdir()) == []


def test_the_largest_seed_gives_a_result_navopt_reads_back(tmp_path):
    out = tmp_path / "r.json"
    res = invoke("solve", ENV1, "--max-evals", "50", "--seed", str(2**64 - 1), "--out", out)
    assert res.exit_code == 0, res.output
    res = invoke("plot", out, "--out", tmp_path / "r.png")
    assert res.exit_code == 0, res.output


def test_ompl_seeds_are_one_to_one_or_refused():
    assert _ompl_seed(0) == 1 and _ompl_seed(OMPL_SEEDS - 1) == 2**32 - 1
    assert len({_ompl_seed(s) for s in (0, 1, 2**31, OMPL_SEEDS - 1)}) == 4
    for seed in (OMPL_SEEDS, 2**32, 2**64, -1):  # collided with 0 or 1 before
        with pytest.raises(PlannerError, match="OMPL's planners take seeds 0 to 4294967294"):
            _ompl_seed(seed)
    res = invoke("plan", ENV1, "--planner", "ompl-rrtconnect", "--seed", str(2**32 - 1))
    one_error_line(res, "seed 4294967295")


# -- one clean line --------------------------------------------------------------------------


def test_control_characters_of_a_scenario_name_never_reach_the_terminal(tmp_path):
    spec = json.loads(ENV1.read_text())
    spec["name"] = "evil\x1b[2J\x1b[31m\nforged line\r"
    hostile = tmp_path / "hostile.json"
    hostile.write_text(json.dumps(spec))
    outputs = [
        invoke("validate", hostile).stdout,
        invoke("solve", hostile, "--max-evals", "20", "-o", "pop_size=4").stdout,
    ]
    grid = ROOT / "tests" / "data" / "maps" / "grid.map"
    res = invoke("import", grid, "--start", "0.5,-5.5", "--goal", "9.5,-5.5",
                 "--out", tmp_path / "g.json", "--name", "a\nb\x1b[0m")  # fmt: skip
    assert res.exit_code == 0, res.output
    outputs.append(res.stdout)
    for text in outputs:
        assert "\x1b" not in text and "\r" not in text and "forged line\n" not in text
    assert "evil\\x1b[2J\\x1b[31m\\nforged line\\r" in outputs[0]
    assert "a\\nb\\x1b[0m" in outputs[2]
    assert len(outputs[0].splitlines()) == 1


def test_a_library_warning_is_not_printed_before_the_error_line(capsys):
    with pytest.raises(typer.Exit) as stop, _reported():
        warnings.warn("overflow encountered in multiply", RuntimeWarning, stacklevel=1)
        raise UsageProblem("--option x: bad")
    assert stop.value.exit_code == 2
    assert capsys.readouterr().err == "error: --option x: bad\n"


def test_a_library_warning_of_a_good_run_is_one_line_after_it(capsys):
    with _reported():
        warnings.warn("overflow encountered\nin multiply", RuntimeWarning, stacklevel=1)
        warnings.warn("overflow encountered\nin multiply", RuntimeWarning, stacklevel=1)
        print("result")
    captured = capsys.readouterr()
    assert captured.out == "result\n"
    assert captured.err == "warning: RuntimeWarning: overflow encountered\\nin multiply\n"


def test_a_library_warning_of_a_command_that_exits_0_early_is_shown_and_the_exit_kept(capsys):
    with pytest.raises(typer.Exit) as stop, _reported():
        warnings.warn("deprecated", DeprecationWarning, stacklevel=1)
        raise typer.Exit(0)
    assert stop.value.exit_code == 0
    assert capsys.readouterr().err == "warning: DeprecationWarning: deprecated\n"


def test_flags_are_not_shown_as_taking_a_value():
    for command in ([], ["solve"], ["pareto"], ["algos"]):
        res = invoke(*command, "--help")
        assert res.exit_code == 0, res.output
        assert "<bool>" not in res.stdout and "--help" in res.stdout
    listing = invoke("--help").stdout
    assert "--version" in listing and "compare   The paper's Fig. 3 beside its Fig. 5" in listing
    res = invoke("--version")
    assert res.exit_code == 0 and res.stdout.startswith("navopt ")


def test_a_study_progress_line_escapes_the_scenario_name(capsys):
    row = {"scenario": "a\x1b[31m\nb", "algorithm": "ga", "run": 0, "status": "ok", "fitness": 1.0}
    print_progress(1, 2, row)
    assert capsys.readouterr().err == "[1/2] a\\x1b[31m\\nb ga run 0: 1.0000\n"


def test_the_live_line_shows_a_name_with_brackets_as_text(monkeypatch, capsys):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    with _progress("a[/b] \x1b[2J") as report:  # rich markup would fail on the unmatched tag
        report(SimpleNamespace(generation=1, evaluations=10, best=2.5))
    assert "\x1b[2J" not in capsys.readouterr().err


def test_a_study_report_folder_may_not_be_its_store(tmp_path):
    both = tmp_path / "same"
    res = invoke("study", ENV1, "--algo", "ga", "--store", both, "--out", both)
    one_error_line(res, f"--out {both}", f"--store {both}")
    assert not both.exists()


@pytest.mark.parametrize(
    "bad, message",
    [
        ("fifo", "it is a FIFO, not a regular file"),
        ('{"path": ' + "[" * 10_000 + "]" * 10_000 + "}", "nesting depth: 10,001 levels"),
        ('{"seed": ' + "9" * 30 + "}", "an integer: 30 digits"),
    ],
    ids=["fifo", "deep", "long-integer"],
)
@pytest.mark.parametrize(
    "command",
    [
        ["plot", "RESULT", "--out", "r.png"],
        ["field", str(ENV1), "--result", "RESULT", "--plot", "r.png"],
        ["compare", "RESULT", "--params", ",".join(["1"] * 7), "--out", "r.png"],
    ],
    ids=["plot", "field", "compare"],
)
def test_a_hostile_result_file_is_refused_within_the_limits(tmp_path, command, bad, message):
    """Result files are read within navopt.limits, like every other input: a FIFO used to hang
    `plot`, and nesting or a long integer were internal errors (exit 1)."""
    result = tmp_path / "result.json"
    if bad == "fifo":
        os.mkfifo(result)
    else:
        result.write_text(bad)
    started = time.perf_counter()
    res = invoke(*[str(result) if a == "RESULT" else a for a in command])
    assert time.perf_counter() - started < 20
    one_error_line(res, "result.json", message)
    assert not (tmp_path / "r.png").exists()


@pytest.mark.parametrize(
    "option, message",
    [
        ("pop_size=" + "9" * 5000, "--option pop_size: a value navopt cannot read"),
        ("pop_size=" + "x" * 100_000, "algorithm 'hgsa' rejected its options {'pop_size': 'xx"),
        ("k" * 100_000 + "=3", "algorithm 'hgsa' rejected its options {'kkk"),
    ],
    ids=["5000-digits", "long-value", "long-key"],
)
def test_an_option_value_is_read_and_shown_within_bounds(option, message):
    """A 5,000-digit integer was an internal error; a long value was echoed whole, twice."""
    res = invoke("solve", ENV1, "--max-evals", "50", "-o", option)
    one_error_line(res, message)
    assert len(res.stderr) < 1000


def test_an_option_given_twice_is_refused_not_the_last_taken():
    res = invoke("solve", ENV1, "--max-evals", "50", "-o", "pop_size=10", "-o", "pop_size= 20")
    one_error_line(res, "--option 'pop_size': given twice")


@pytest.mark.parametrize("value", ["9" * 5000, "z" * 5000])
def test_a_long_params_value_is_shown_cut_short(tmp_path, value):
    res = invoke("field", ENV1, "--params", f"q_goal={value}", "--plot", tmp_path / "f.png")
    one_error_line(res, "--params 'q_goal=")
    assert len(res.stderr) < 500 and not (tmp_path / "f.png").exists()


@pytest.mark.parametrize(
    "args",
    [
        ["solve", str(ENV1), "-o", "x" * 100_000],
        ["go", "t.json", "--scenario", str(ENV1), "--start", "1;" * 50_000, "--goal", "1,1"],
        [
            "import",
            "m.map",
            "--start",
            "1,1",
            "--goal",
            "2,2",
            "--bounds",
            "0;" * 50_000,
            "--out",
            "o.json",
        ],  # fmt: skip
    ],
    ids=["option", "start", "bounds"],
)
def test_a_long_malformed_argument_is_shown_cut_short(tmp_path, monkeypatch, args):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "m.map").write_text("type octile\nheight 2\nwidth 2\nmap\n..\n..\n")
    res = invoke(*args)
    assert res.exit_code == 2 and len(res.stderr.splitlines()) == 1, res.output[:300]
    assert len(res.stderr) < 300


def test_a_stored_result_with_no_obstacle_in_sight_reads_back(tmp_path):
    """d_min is inf where no obstacle is in sight, and a store keeps it so: the stored result
    is checked as its file would hold it (inf as null), not refused."""
    data = {**Scenario.load(ENV1).to_dict(), "name": "open", "obstacles": []}
    scenario = tmp_path / "open.json"
    scenario.write_text(json.dumps(data))
    path = tmp_path / "s.db"
    definition = StudyDefinition.build([str(scenario)], ["ga"], 1)
    (key,) = definition.keys()
    result = solve(Scenario.load(scenario), "ga", seed=key.seed, options={"pop_size": 4})
    assert result.metrics["d_min"] == math.inf
    reply = {"status": "ok", "result": result.to_dict(), "worker": "test"}
    with StudyStore.create_or_resume(path, definition) as db:
        db.put(row_from_reply(key, "algorithm", reply, attempts=1))
    write_report(path, tmp_path / "report")
    res = invoke("solve", scenario, "--max-evals", "50", "--json")
    assert res.exit_code == 0 and json.loads(res.stdout)["metrics"]["d_min"] is None
