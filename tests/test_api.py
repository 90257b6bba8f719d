"""The top-level API and the modules docs/api.md lists: `navopt.field`, `navopt.solve` are the
functions, and the modules they live in import as modules (their names differ)."""

from __future__ import annotations

import importlib
import inspect
import json
import re
import subprocess
import sys
from pathlib import Path

import navopt

REPO = Path(__file__).resolve().parents[1]


def test_the_modules_import_as_modules_with_their_functions():
    import navopt.evaluation.navigator as m
    import navopt.solver as solver

    assert inspect.ismodule(m) and inspect.ismodule(solver)
    assert callable(m.navigate) and m.field is navopt.field
    assert solver.solve is navopt.solve and callable(solver.read_result)
    assert callable(solver.optimise) and solver.SolveResult is navopt.SolveResult


def test_the_top_level_names_stay_the_functions():
    assert inspect.isfunction(navopt.field) and inspect.isfunction(navopt.solve)
    assert "field" in navopt.__all__ and "solve" in navopt.__all__


def test_the_cli_imports_no_numerical_library_until_a_command_needs_it():
    """`navopt --help` and a refused input do not wait for numba, scipy or shapely (most of a
    second): the top-level names are imported on first use."""
    probe = (
        "import sys, navopt.cli; heavy = ('numba', 'scipy', 'shapely', 'matplotlib'); "
        "print(*[m for m in heavy if m in sys.modules]); navopt.Scenario; "
        "print(*[m for m in heavy if m in sys.modules])"
    )
    before, after = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    ).stdout.splitlines()
    assert before == "" and {"numba", "shapely"} <= set(after.split())


def test_a_missing_input_is_refused_before_a_numerical_library_loads(tmp_path):
    """A mistyped file name is refused by every command that reads one, in its one line, before
    the modules of the work are loaded (`time navopt solve nope.json`: 0.4 s, 1.2 s before)."""
    missing, out = str(tmp_path / "nope.json"), str(tmp_path / "out")
    commands = [
        ["solve", missing],
        ["plan", missing, "--planner", "ompl-rrtconnect"],
        ["validate", missing],
        ["import", str(tmp_path / "nope.map"), "--start", "1,1", "--goal", "2,2", "--out", out],
        ["plot", missing, "--out", out + ".png"],
        ["field", missing, "--params", "1,1,1,1,1,2,0.1", "--plot", out + ".png"],
        ["compare", missing, "--params", "1,1,1,1,1,2,0.1", "--out", out + ".png"],
        ["pareto", missing, "--out", out],
        ["study", missing, "--algo", "ga", "--store", out + ".db", "--out", out],
        ["tune", missing, "--out", out + ".json"],
        ["go", missing, "--scenario", missing, "--start", "1,1", "--goal", "2,2"],
    ]
    probe = (
        "import sys, json; from typer.testing import CliRunner; from navopt.cli import app\n"
        f"for args in {commands!r}:\n"
        "    r = CliRunner().invoke(app, args)\n"
        "    print(json.dumps([r.exit_code, r.output]))\n"
        "heavy = ('numba', 'scipy', 'shapely', 'matplotlib')\n"
        "print(json.dumps([m for m in heavy if m in sys.modules]))"
    )
    lines = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    ).stdout.splitlines()
    for args, line in zip(commands, lines[:-1], strict=True):
        refused = f"error: {args[1]}: cannot read file: No such file or directory\n"
        assert json.loads(line) == [2, refused], args
    assert json.loads(lines[-1]) == []


def test_every_module_docs_api_lists_imports_as_a_module():
    """`import navopt.X as m` binds the attribute navopt.X: a function of that name would
    shadow the module (as navopt.field and navopt.solve once did)."""
    table = (REPO / "docs" / "api.md").read_text(encoding="utf-8")
    names = re.findall(r"^\| `navopt\.([\w.]+)` \|", table, flags=re.MULTILINE)
    assert {"models.paper", "solver", "evaluation.navigator", "options"} <= set(names)
    for name in names:
        scope: dict = {}
        exec(f"import navopt.{name} as m", scope)
        assert inspect.ismodule(scope["m"]), name


def test_every_dotted_name_the_docs_give_imports():
    """Each `navopt.a.b.c` in docs/*.md and the README names a module or an attribute of one."""
    texts = [p.read_text(encoding="utf-8") for p in sorted((REPO / "docs").glob("*.md"))]
    texts.append((REPO / "README.md").read_text(encoding="utf-8"))
    names = {n for t in texts for n in re.findall(r"navopt(?:\.[A-Za-z_]\w*)+", t)}
    assert len(names) > 50
    missing = []
    for name in sorted(names):
        parts = name.split(".")
        for k in range(len(parts), 0, -1):
            try:
                found = importlib.import_module(".".join(parts[:k]))
                break
            except ImportError:
                continue
        for attribute in parts[k:]:
            found = getattr(found, attribute, None)
        if found is None:
            missing.append(name)
    assert missing == []
