"""Outputs never destroy user data: inputs, devices, FIFOs and sockets are never replaced, an
unwritable place is refused before the work, and a killed writer's temporary is cleaned up."""

from __future__ import annotations

import json
import os
import socket
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import invoke, one_error_line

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


def test_import_refuses_to_overwrite_its_map(tmp_path):
    grid = tmp_path / "grid.map"
    grid.write_bytes(GRID.read_bytes())
    one_error_line(invoke("import", grid, *IMPORT, "--out", grid), f"MAP {grid}")
    assert grid.read_bytes() == GRID.read_bytes()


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


@pytest.mark.skipif(not os.access("/proc", os.F_OK), reason="needs /proc")
def test_a_directory_nobody_can_write_in_is_refused_before_the_work(env2_copy, tmp_path):
    # /proc refuses new files even to root, as a read-only mount would
    res = invoke("solve", env2_copy, "--out", "/proc/r.json")
    one_error_line(res, "--out /proc/r.json", "cannot write in /proc")
    res = invoke("study", env2_copy, "--algo", "ga", "--store", "/proc/s.db", "--out", tmp_path)
    one_error_line(res, "--store /proc/s.db", "cannot write in /proc")
    res = invoke(
        "study", env2_copy, "--algo", "ga", "--store", tmp_path / "s.db", "--out", "/proc/rep"
    )
    one_error_line(res, "--out /proc/rep", "/proc")
    assert not (tmp_path / "s.db").exists()
    res = invoke("pareto", env2_copy, "--out", "/proc/front")
    one_error_line(res, "--out /proc/front")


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
