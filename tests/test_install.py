"""What an install leaves behind: numba's compiled kernels live in a user cache folder, never in
the package (a leftover site-packages/navopt/__pycache__ once shadowed the next install), and the
CLI's error handler ends in one line even when part of navopt cannot be imported."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import navopt
from navopt.kernel_cache import cache_folder

PACKAGE = Path(navopt.__file__).resolve().parent


@pytest.mark.parametrize("first", ["", "import numba\n"], ids=["navopt-first", "numba-first"])
def test_compiled_kernels_are_cached_outside_the_package(tmp_path, first):
    """In a process of its own, without the NUMBA_CACHE_DIR the test suite sets for itself: the
    kernels' cache is navopt's user folder, not the package's __pycache__, whether numba was
    imported before navopt or by it."""
    code = first + (
        "from navopt.models import guided, paper\n"
        "for k in (paper.field_at, paper.navigate_many, guided.navigate_many):\n"
        "    print(k._cache._cache_path)"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NAVOPT_CACHE_DIR")}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    paths = [Path(line).resolve() for line in out.stdout.split()]
    assert len(paths) == 3
    for where in paths:
        assert PACKAGE not in where.parents
        assert (tmp_path / "navopt" / "numba").resolve() in where.parents


def test_the_cache_folder_follows_navopt_cache_dir_and_skips_what_cannot_be_written(
    tmp_path, monkeypatch
):
    monkeypatch.setenv("NAVOPT_CACHE_DIR", str(tmp_path / "mine"))
    assert cache_folder() == tmp_path / "mine"
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("NAVOPT_CACHE_DIR", str(blocker / "below-a-file"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_folder() == tmp_path / "xdg" / "navopt" / "numba"


def test_a_user_numba_cache_dir_is_left_alone(tmp_path):
    code = "import os, navopt; print(os.environ['NUMBA_CACHE_DIR'])"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == str(tmp_path)


def test_the_error_handler_ends_in_one_line_when_a_navopt_module_cannot_be_imported(tmp_path):
    # A broken part of the install (here navopt.planners) must not turn the handler's own
    # lookup of the bad-input error types into a traceback.
    code = (
        "import sys; sys.modules['navopt.planners'] = None\n"
        "from navopt.cli import main; sys.argv = ['navopt', 'validate', sys.argv[1]]; main()"
    )
    missing = str(tmp_path / "missing.json")
    out = subprocess.run([sys.executable, "-c", code, missing], capture_output=True, text=True)
    assert "Traceback" not in out.stderr
    assert out.returncode in (1, 2)
    assert len(out.stderr.strip().splitlines()) == 1
