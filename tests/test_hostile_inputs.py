"""benchmarks/hostile_inputs.py (issue 17's measurements): on two cheap cases its table has one
row per command with the columns it names and the load before and after; a command that runs
too long or too large is killed and reported as a bug, as is an exit 1 or a traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest
from conftest import REPO

sys.path.insert(0, str(REPO / "benchmarks"))
import hostile_inputs as hi  # noqa: E402  (a script, not a package)

SCRIPT = REPO / "benchmarks" / "hostile_inputs.py"


def test_the_markdown_table_has_a_row_per_command_and_the_load():
    done = subprocess.run(
        [sys.executable, SCRIPT, "--markdown", "--only", "svg-use-cycle", "scenario-name-ansi"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    assert lines[0].startswith("load average at start: ")
    assert lines[-1].startswith("load average at end: ")
    header, rule, *rows = lines[1:-1]
    assert header == "| " + " | ".join(hi.COLUMNS) + " |"
    assert rule.count("|") == len(hi.COLUMNS) + 1
    cells = [[c.strip() for c in row.strip("|").split(" | ")] for row in rows]
    assert [len(c) for c in cells] == [len(hi.COLUMNS)] * 3  # one command, then two
    table = [dict(zip(hi.COLUMNS, c, strict=True)) for c in cells]
    cycle, validate, solve = table
    assert cycle["case"] == "svg-use-cycle" and cycle["issue"] == "RecursionError (exit 1)"
    assert cycle["command"].startswith("`navopt import m.svg --start")
    assert (cycle["exit"], cycle["verdict"], cycle["lines"]) == ("2", "refused", "1")
    assert cycle["stderr"].startswith("error: m.svg: <use> cycle")
    assert [validate["command"], solve["command"]] == [
        "`navopt validate s.json`", "`navopt solve s.json --max-evals 20 -o pop_size=4`"
    ]  # fmt: skip
    assert (validate["verdict"], solve["verdict"]) == ("done", "done")  # no escape code shown
    for row in table:
        assert float(row["wall s"]) > 0 and float(row["peak MB"]) > 20  # a Python process


def test_an_unknown_case_is_refused():
    done = subprocess.run([sys.executable, SCRIPT, "--only", "no-such-case"], capture_output=True,
                          text=True, timeout=60)  # fmt: skip
    assert done.returncode == 2 and "unknown case(s): no-such-case" in done.stderr


def test_case_names_are_unique():
    names = [case.name for case in hi.cases()]
    assert len(names) == len(set(names)) > 40


@pytest.mark.parametrize(
    ("timeout", "max_mb", "status"), [(0.5, 1e6, "timeout"), (60, 1, "over memory")]
)
def test_a_command_past_its_bound_is_killed_and_a_bug(tmp_path, timeout, max_mb, status):
    (tmp_path / "env1.json").write_text(hi.ENV1.read_text())
    outcome = hi.run(["solve", "env1.json"], tmp_path, {}, timeout, max_mb)
    assert outcome.status == status and outcome.seconds < 30
    assert hi.verdict(outcome) == f"BUG: {status}"


@pytest.mark.parametrize(
    ("status", "stderr", "stdout", "expected"),
    [
        ("2", ["error: m.svg: bad"], "", "refused"),
        ("0", [], "ok", "done"),
        ("1", ["internal error"], "", "BUG: exit 1"),
        ("2", ["Traceback (most recent call last):", "error: x"], "", "BUG: traceback"),
        ("2", ["warning: w", "error: x"], "", "BUG: 2 stderr lines"),
        ("0", [], "name \x1b[31m", "BUG: control character on the terminal"),
    ],
)
def test_the_verdict(status, stderr, stdout, expected):
    assert hi.verdict(hi.Outcome(status, 1.0, 100.0, stderr, stdout)) == expected


def test_a_command_after_a_failed_one_is_not_run():
    case = hi.Case("t", "x", hi.write("s.json", "{"), [["validate", "s.json"], ["solve", "s.json"]])
    first, second = hi.run_case(case, 60, 1e6)
    assert (first["exit"], first["verdict"]) == ("2", "refused")
    assert first["stderr"].startswith("error: s.json: invalid JSON")
    assert (second["exit"], second["verdict"], second["command"]) == (
        "-",
        "not run",
        "navopt solve s.json",
    )
