"""Outputs never destroy user data: inputs, devices, FIFOs and sockets are never replaced, an
unwritable place is refused before the work, and a killed writer's temporary is cleaned up."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import sqlite3
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
import typer.main
from conftest import invoke, one_error_line

from navopt.cli import app
from navopt.files import OutputError, atomic_path, check_output, check_output_dir, write_text

ROOT = Path(__file__).resolve().parents[1]
GRID = ROOT / "tests" / "data" / "maps" / "grid.map"
IMPORT = ["--start", "0.5,-5.5", "--goal", "9.5,-5.5"]


@pytest.fixture
def env2_copy(tmp_path) -> Path:
    copy = tmp_path / "env2.json"
    copy.write_bytes((ROOT / "scenarios" / "env2.json").read_bytes())
    return copy


@pytest.fixture(scope="module")
def result_file(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("outputs") / "result.json"
    res = invoke(
        "solve", ROOT / "scenarios" / "env1.json", "--max-evals", "40", "-o", "pop_size=4",
        "--out", out,
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    return out


# -- an output that is an input ---------------------------------------------------------------


def test_solve_and_plan_refuse_to_overwrite_their_scenario(env2_copy):
    before = env2_copy.read_bytes()
    for command in (["solve"], ["plan", "--planner", "ompl-rrtconnect"]):
        for option in ("--out", "--plot"):
            name = (
                env2_copy.parent / ".." / env2_copy.parent.name / env2_copy.name
            )  # other spelling
            res = invoke(*command[:1], env2_copy, *command[1:], option, name)
            one_error_line(res, option, f"SCENARIO {env2_copy}", "refusing to overwrite")
    assert env2_copy.read_bytes() == before


def test_an_input_reached_through_a_hard_link_or_symlink_is_refused(env2_copy, tmp_path):
    hard = tmp_path / "hard.json"
    os.link(env2_copy, hard)
    soft = tmp_path / "soft.json"
    soft.symlink_to(env2_copy)
    for alias in (hard, soft):
        one_error_line(invoke("solve", env2_copy, "--out", alias), f"--out {alias}")
    assert json.loads(env2_copy.read_text())["name"] == "env2"


def test_two_outputs_of_one_command_may_not_be_one_file(env2_copy, tmp_path):
    out = tmp_path / "r.json"
    one_error_line(invoke("solve", env2_copy, "--out", out, "--plot", out), "--plot", "--out")


def test_plot_field_and_compare_refuse_to_overwrite_the_result(result_file, env2_copy):
    before = result_file.read_bytes()
    one_error_line(invoke("plot", result_file, "--out", result_file), f"RESULT {result_file}")
    one_error_line(
        invoke("compare", result_file, "--params", "1,1,1,1,1,2,1", "--out", result_file),
        f"RESULT {result_file}",
    )
    one_error_line(
        invoke("field", env2_copy, "--result", result_file, "--plot", result_file),
        f"--result {result_file}",
    )
    one_error_line(
        invoke("field", env2_copy, "--params", "1,1,1,1,1,2,1", "--plot", env2_copy),
        f"SCENARIO {env2_copy}",
    )
    assert result_file.read_bytes() == before


def test_pareto_and_study_refuse_outputs_that_are_their_inputs(tmp_path):
    folder = tmp_path / "front"
    folder.mkdir()
    scenario = folder / "front.json"  # where pareto would write its front
    scenario.write_bytes((ROOT / "scenarios" / "env1.json").read_bytes())
    one_error_line(invoke("pareto", scenario, "--out", folder), f"SCENARIO {scenario}")
    res = invoke("study", scenario, "--algo", "ga", "--store", scenario, "--out", tmp_path / "r")
    one_error_line(res, f"--store {scenario}", "SCENARIO")
    report = tmp_path / "report"
    report.mkdir()
    table = report / "table.md"
    table.write_bytes(scenario.read_bytes())
    res = invoke("study", table, "--algo", "ga", "--store", tmp_path / "s.db", "--out", report)
    one_error_line(res, f"--out {table}")
    assert not (tmp_path / "s.db").exists()
    assert json.loads(scenario.read_text())["name"] == "env1"


# -- devices, FIFOs, sockets -----------------------------------------------------------------


def test_a_character_device_is_written_in_place_not_replaced(tmp_path):
    node = tmp_path / "null.json"
    try:
        os.mknod(node, stat.S_IFCHR | 0o644, os.makedev(1, 3))  # /dev/null's numbers
    except PermissionError:
        pytest.skip("mknod is not permitted here")
    res = invoke("import", GRID, *IMPORT, "--out", node)
    assert res.exit_code == 0, res.output
    assert stat.S_ISCHR(node.stat().st_mode) and node.stat().st_rdev == os.makedev(1, 3)
    assert [p.name for p in tmp_path.iterdir()] == ["null.json"]


def test_a_write_that_fails_is_bad_input_naming_the_option_and_leaves_nothing(
    tmp_path, monkeypatch
):
    """/dev/full, or a disk that fills, ended in OSError as an internal error (exit 1)."""
    res = invoke("import", GRID, *IMPORT, "--out", "/dev/full")  # written in place: ENOSPC
    one_error_line(res, "--out /dev/full: cannot be written (No space left on device)")

    def full(self, *args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Path, "write_text", full)  # a regular file on a disk that is full
    out = tmp_path / "s.json"
    one_error_line(invoke("import", GRID, *IMPORT, "--out", out), "--out", "No space left")
    assert list(tmp_path.iterdir()) == []  # the temporary file is gone too


def test_a_fifo_with_no_reader_is_refused_at_once(tmp_path):
    fifo = tmp_path / "out.json"
    os.mkfifo(fifo)
    with pytest.raises(OutputError, match="a FIFO with no reader"):
        write_text(fifo, "x")  # would hang forever if opened blocking
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    res = invoke("import", GRID, *IMPORT, "--out", fifo)
    one_error_line(res, f"--out {fifo}: a FIFO with no reader")


def test_a_fifo_with_a_reader_receives_the_output(tmp_path):
    fifo = tmp_path / "out.json"
    os.mkfifo(fifo)
    reader = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # a reader there before the writer
    try:
        check_output(fifo)  # opens it before the work, and holds it open till the write:
        with pytest.raises(BlockingIOError):
            os.read(reader, 1000)  # no data yet, but no end of stream either
        write_text(fifo, '{"a": 1}\n')  # small enough for the pipe's buffer: no wait
        assert os.read(reader, 1000) == b'{"a": 1}\n'
    finally:
        os.close(reader)
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_a_socket_or_a_directory_is_refused_never_replaced(tmp_path):
    path = tmp_path / "sock.json"
    server = socket.socket(socket.AF_UNIX)
    server.bind(str(path))
    try:
        for check in (check_output, lambda p: write_text(p, "x")):
            with pytest.raises(OutputError, match="not a regular file"):
                check(path)
        one_error_line(invoke("import", GRID, *IMPORT, "--out", path), f"--out {path}")
        assert stat.S_ISSOCK(path.stat().st_mode)
    finally:
        server.close()
    with pytest.raises(OutputError, match="is a directory"):
        write_text(tmp_path, "x")


# -- unwritable places, found before the work --------------------------------------------------


def test_an_output_under_a_regular_file_is_refused_before_the_work(tmp_path, env2_copy):
    plain = tmp_path / "plain"
    plain.write_text("keep")
    res = invoke("solve", env2_copy, "--out", plain / "r.json")
    one_error_line(res, f"--out {plain / 'r.json'}")
    res = invoke("pareto", env2_copy, "--out", plain / "sub" / "front")
    one_error_line(res, f"--out {plain / 'sub' / 'front'}", f"{plain} exists and is not a dir")
    with pytest.raises(OutputError):
        check_output_dir(plain / "x")
    assert plain.read_text() == "keep"


# -- every output option of every command, against every way it can be wrong ---------------------

PARAMS = ["--params", "1,1,1,1,1,2,1"]
# Budgets that make an optimisation run for minutes (each was measured past 30 s).
LONG = ["--max-evals", "1000000", "--stall", "10000", "--max-generations", "10000"]
# Each command with an output option: its arguments, and for each output option the input it may
# not be. A check made after the work would take minutes where these allow 10 s; import, field,
# plot, compare, go and anytime work for a second or two: for them the test is that nothing else
# was written (before the fix, solve --plot FIFO wrote --out first).
COMMANDS = {
    "solve": (["solve", "env1", *LONG], {"--out": "env1", "--plot": "env1"}),
    "plan": (
        ["plan", "env1", "--planner", "ompl-prmstar", "--budget", "60s"],
        {"--out": "env1", "--plot": "env1"},
    ),
    "import": (["import", "grid", *IMPORT], {"--out": "grid"}),
    "pareto": (["pareto", "env1", *LONG], {"--out": "env1"}),
    "field": (["field", "env1", *PARAMS], {"--plot": "env1"}),
    "plot": (["plot", "result"], {"--out": "result"}),
    "compare": (["compare", "result", *PARAMS], {"--out": "result"}),
    "study": (["study", "env1", "--algo", "ga", *LONG], {"--store": "env1", "--out": "env1"}),
    "anytime": (["anytime", "store"], {"--out": "store"}),
    "bench": (
        ["bench", "suite", "--algo", "ga", "--budget", "1000000"],
        {"--store": "suite", "--out": "suite"},
    ),
    "tune": (["tune", "env2", *LONG], {"--out": "env2"}),
    "go": (
        ["go", "tuned", "--scenario", "env2", "--start", "30,2", "--goal", "3,20"],
        {"--out": "tuned", "--plot": "env2"},
    ),
}
FOLDERS = {("pareto", "--out"), ("study", "--out"), ("anytime", "--out"), ("bench", "--out")}
FIGURES = {("plot", "--out"), ("compare", "--out")}
CASES = [
    (command, option, case)
    for command, (_, options) in COMMANDS.items()
    for option in options
    for case in ("an input", "a FIFO", "read-only", "a foreign SQLite file")
    if case != "a foreign SQLite file" or option == "--store"
]


def test_the_table_holds_every_output_option_of_every_command():
    commands = typer.main.get_command(app).commands
    found = {
        (name, flag)
        for name, command in commands.items()
        for param in command.params
        for flag in param.opts
        if flag in ("--out", "--plot", "--store")
    }
    assert found == {(name, option) for name, (_, opts) in COMMANDS.items() for option in opts}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, result_file) -> dict[str, Path]:
    """One file of each kind the commands read: shipped ones copied, the others made."""
    folder = tmp_path_factory.mktemp("inputs")
    shipped = {
        "env1": "scenarios/env1.json",
        "env2": "scenarios/env2.json",
        "grid": "tests/data/maps/grid.map",
        "suite": "tests/data/bench/tiny-v1.json",
    }
    found = {key: folder / Path(source).name for key, source in shipped.items()}
    for key, source in shipped.items():
        shutil.copy(ROOT / source, found[key])
    shutil.copytree(ROOT / "tests" / "data" / "bench" / "tiny", folder / "tiny")
    found["result"] = folder / "result.json"
    shutil.copy(result_file, found["result"])
    found["store"], found["tuned"] = folder / "s.db", folder / "tuned.json"
    res = invoke("study", found["env1"], "--algo", "random", "--runs", 1, "--max-evals", 20,
                 "--store", found["store"], "--out", folder / "report")  # fmt: skip
    assert res.exit_code == 0, res.output
    res = invoke("tune", found["env2"], "--queries", 2, "--heldout", 1, "--max-evals", 40,
                 "--out", found["tuned"])  # fmt: skip
    assert res.exit_code == 0, res.output
    return found


def _suffix(command: str, option: str) -> str:
    if (command, option) in FOLDERS:
        return ""
    if option == "--plot" or (command, option) in FIGURES:
        return ".png"
    return ".db" if option == "--store" else ".json"


def _digests(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.rglob("*")
            if p.is_file()}  # fmt: skip


@pytest.mark.skipif(not os.access("/proc", os.F_OK), reason="needs /proc")
@pytest.mark.parametrize(("command", "option", "case"), CASES)
def test_a_bad_output_is_refused_before_the_work_and_nothing_is_touched(
    tmp_path, monkeypatch, inputs, command, option, case
):
    """/proc stands for a read-only folder: it refuses new files even to root, as a read-only
    mount does (the tests run as root, for whom a folder's mode bits are no bar)."""
    monkeypatch.chdir(tmp_path)  # where study.db and bench.db would go by default
    base, options = COMMANDS[command]
    suffix = _suffix(command, option)
    if case == "an input":
        bad = inputs[options[option]]
    elif case == "a FIFO":
        bad = tmp_path / f"fifo{suffix}"
        os.mkfifo(bad)
    elif case == "read-only":
        bad = Path("/proc") / f"navopt-out{suffix}"
    else:
        bad = tmp_path / "contacts.db"
        with sqlite3.connect(bad) as conn:
            conn.execute("CREATE TABLE people (name TEXT)")
        conn.close()
        assert bad.read_bytes()[18] == 1  # a rollback-journal database, as most are
    others = [(o, tmp_path / f"other{_suffix(command, o)}") for o in options if o != option]
    args = [str(inputs.get(a, a)) for a in base] + [option, str(bad)]
    args += [str(a) for pair in others for a in pair]
    before, listing = _digests(inputs["env1"].parent), sorted(os.listdir(tmp_path))
    store_before = bad.read_bytes() if case == "a foreign SQLite file" else None
    started = time.perf_counter()
    res = invoke(*args)
    seconds = time.perf_counter() - started
    line = one_error_line(res, str(bad))
    assert seconds < 10, (seconds, line)
    assert _digests(inputs["env1"].parent) == before  # no input touched
    assert sorted(os.listdir(tmp_path)) == listing  # no other output, no -wal, -shm or .lock
    if case == "a FIFO":
        assert stat.S_ISFIFO(bad.stat().st_mode)
    if case == "a foreign SQLite file":
        assert bad.read_bytes() == store_before and "not a navopt study store" in line
    if case == "read-only":
        assert "cannot write in /proc" in line


def test_writable_places_pass_the_checks_and_leave_nothing(tmp_path):
    check_output(tmp_path / "new.json")
    check_output_dir(tmp_path / "a" / "b")
    assert list(tmp_path.iterdir()) == []


# -- temporaries of killed writers ------------------------------------------------------------


def _temporaries(folder: Path, target: str) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(f".{target}."))


def test_a_killed_writers_temporary_is_removed_by_the_next_write(tmp_path):
    target = tmp_path / "x.json"
    script = (
        "import os, sys, time\n"
        "from navopt.files import atomic_path\n"
        "with atomic_path(sys.argv[1]) as tmp:\n"
        "    tmp.write_text('half')\n"
        "    print(tmp.name, flush=True)\n"
        "    time.sleep(60)\n"
    )
    writer = subprocess.Popen(
        [sys.executable, "-c", script, str(target)], stdout=subprocess.PIPE, text=True
    )
    name = writer.stdout.readline().strip()
    assert name.startswith(f".x.json.{writer.pid}.") and name.endswith(".json")
    write_text(target, "other")  # the writer is alive: its temporary stays
    assert _temporaries(tmp_path, "x.json") == [name]
    writer.kill()
    writer.wait()
    writer.stdout.close()
    write_text(target, "done")
    assert _temporaries(tmp_path, "x.json") == [] and target.read_text() == "done"


def test_only_temporaries_of_dead_pids_for_that_target_are_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    keep = [
        f".x.json.{os.getpid()}.abcd1234.json",  # a live writer (this process)
        ".x.json.abcd1234.json",  # no pid: not provably stale
        f".y.json.{dead}.abcd1234.json",  # another target
        f".x.json.{dead}.abcd1234.png",  # another suffix
        "x.json.bak",
    ]
    stale = [f".x.json.{dead}.abcd1234.json", f".x.json.{10**30}.zz_9zz99.json"]
    for name in keep + stale:
        (tmp_path / name).write_text("t")
    write_text(tmp_path / "x.json", "{}")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*keep, "x.json"])


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "x.json"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("new")
        raise RuntimeError("boom")
    assert target.read_text() == "old" and _temporaries(tmp_path, "x.json") == []


def test_a_symlinked_output_keeps_its_link_and_updates_its_file(tmp_path):
    real = tmp_path / "real.json"
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    write_text(link, "new")
    assert link.is_symlink() and link.resolve() == real and real.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.json", "real.json"]
