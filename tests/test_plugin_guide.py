"""docs/plugins.md followed to the letter: its three files, taken from the guide's code blocks,
make a package that setuptools configures with two top-level modules in a flat layout, that
navopt finds through its metadata, whose factory checks its option types, whose own test
passes, and whose real-coded GA the stall tolerance stops early.

The package is configured by setuptools' `egg_info` (offline, no wheel package needed), which
writes its metadata into a temporary site directory; the modules that metadata names are copied
beside it and the directory goes first on sys.path: what an install gives.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import SCENARIO_DIR
from typer.testing import CliRunner

import navopt
from navopt.algorithms.termination import StopRule
from navopt.cli import app
from navopt.registry import find_plugins

GUIDE = Path(__file__).resolve().parents[1] / "docs" / "plugins.md"
FILES = ("pyproject.toml", "my_navopt_algos.py", "test_my_navopt_algos.py")


def guide_file(name: str) -> str:
    """The code block that follows the guide's line "`name`...:"."""
    text = GUIDE.read_text(encoding="utf-8")
    match = re.search(rf"^`{re.escape(name)}`[^\n]*:\n\n```\w+\n(.*?)^```", text, re.M | re.S)
    assert match, f"docs/plugins.md has no code block for {name}"
    return match.group(1)


def egg_info(project: Path, site: Path) -> subprocess.CompletedProcess:
    """setuptools' configuration and metadata step, as `pip install` runs it."""
    return subprocess.run(
        [sys.executable, "-c", "import setuptools; setuptools.setup()", "egg_info"]
        + ["--egg-base", str(site)],
        cwd=project,
        capture_output=True,
        text=True,
        check=False,
    )


@pytest.fixture(scope="module")
def guide_package(tmp_path_factory):
    """The guide's package, configured, its metadata and the modules that metadata names
    installed into a site directory on sys.path; yields (project, site)."""
    project = tmp_path_factory.mktemp("my-navopt-algos")
    for name in FILES:
        (project / name).write_text(guide_file(name), encoding="utf-8")
    site = tmp_path_factory.mktemp("site")
    done = egg_info(project, site)
    assert done.returncode == 0, done.stderr
    (info,) = site.glob("*.egg-info")
    for module in (info / "top_level.txt").read_text().split():
        shutil.copy(project / f"{module}.py", site)
    sys.path.insert(0, str(site))
    find_plugins.cache_clear()
    yield project, site
    sys.path.remove(str(site))
    sys.modules.pop("my_navopt_algos", None)
    find_plugins.cache_clear()


def test_the_guides_pyproject_configures_with_two_top_level_modules(guide_package, tmp_path):
    project, site = guide_package
    assert sorted(p.name for p in project.glob("*.py")) == sorted(FILES[1:])
    (info,) = site.glob("*.egg-info")
    assert (info / "top_level.txt").read_text().split() == ["my_navopt_algos"]
    assert "rga = my_navopt_algos:real_ga" in (info / "entry_points.txt").read_text()
    # Without its module list the same project is refused, as the issue found.
    bare = tmp_path / "bare"
    bare.mkdir()
    for name in FILES:
        (bare / name).write_text(guide_file(name), encoding="utf-8")
    pyproject = guide_file("pyproject.toml")
    (bare / "pyproject.toml").write_text(pyproject[: pyproject.index("[tool.setuptools]")])
    refused = egg_info(bare, tmp_path)
    assert refused.returncode != 0 and "Multiple top-level modules" in refused.stderr


def test_navopt_finds_the_guides_plugin_and_its_own_test_passes(guide_package):
    found = find_plugins()["rga"]
    assert found.package == "my-navopt-algos" and found.target == "my_navopt_algos:real_ga"
    scope: dict = {}
    exec(compile(guide_file("test_my_navopt_algos.py"), "test_my_navopt_algos.py", "exec"), scope)
    scope["test_the_same_seed_gives_the_same_result"]()


@pytest.mark.parametrize(("value", "shown"), [("3.5", "3.5"), ("abc", "'abc'"), ("1", "1")])
def test_the_guides_factory_refuses_a_wrong_option_in_one_line(guide_package, value, shown):
    env2 = str(SCENARIO_DIR / "env2.json")
    res = CliRunner().invoke(app, ["solve", env2, "--algo", "rga", "--option", f"pop_size={value}"])
    assert res.exit_code == 2, res.output
    (line,) = res.stderr.strip().splitlines()
    assert line.endswith(f"pop_size must be an integer >= 2, got {shown}"), line


def test_the_stall_tolerance_stops_the_guides_rga_early(guide_package, env2):
    """The paper's rule would not have stopped here: the best still fell within the last 20
    generations, by less than the tolerance. (Without one, this run goes on to 200.)"""
    tolerance = 1e-4
    result = navopt.solve(env2, "rga", seed=2, stop=StopRule(stall_tolerance=tolerance))
    assert result.stop_reason == "stalled" and result.generations < 100
    best = [row["best"] for row in result.history]
    anchor, last = best[-21], best[-20:]
    assert min(last) < anchor  # strict gains: the rule without tolerance was reset by them
    assert min(last) >= anchor * (1 - tolerance)  # but none counted past the tolerance
