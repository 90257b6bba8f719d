"""Shared helpers for the core-model tests.

The helpers here are deliberately independent of the code under test: reference integrals come
from `scipy.integrate.quad`, reference geometry from Shapely, and scenarios are built from plain
dicts through the public `Scenario.from_dict`.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import time
import warnings
from pathlib import Path

import numba
import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from scipy.integrate import IntegrationWarning, quad

REPO = Path(__file__).resolve().parents[1]


def _numba_cache_dir() -> str:
    """A numba cache keyed by the content of the whole navopt package.

    numba's `cache=True` invalidates a kernel only when its *own* source file changes, not when
    a kernel it calls (inlined from another module) does: after an edit to workspace.py the
    cached metrics/navigator kernels would still run the old code. Keying the cache directory
    on every source file of the package that uses numba makes the tests always exercise the
    current code (and edits elsewhere in the package cost no recompilation).
    """
    digest = hashlib.sha256()
    for path in sorted((REPO / "navopt").rglob("*.py")):
        source = path.read_bytes()
        if b"numba" in source:
            digest.update(str(path.relative_to(REPO)).encode())
            digest.update(source)
    return os.path.join(tempfile.gettempdir(), f"navopt-numba-{digest.hexdigest()[:16]}")


if "NUMBA_CACHE_DIR" not in os.environ:  # an explicit choice wins
    os.environ["NUMBA_CACHE_DIR"] = _numba_cache_dir()  # for subprocesses too
    numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]  # read when navopt is imported

from typer.testing import CliRunner  # noqa: E402

from navopt import FieldParams, Scenario  # noqa: E402
from navopt.cli import app  # noqa: E402

SCENARIO_DIR = REPO / "scenarios"
SHIPPED_SCENARIOS = sorted(SCENARIO_DIR.glob("*.json"))

BIG_BOUNDS = [-1000.0, -1000.0, 1000.0, 1000.0]


def build(obstacles, start=(-900.0, -900.0), goal=(900.0, 900.0), bounds=None, **extra) -> Scenario:
    """A scenario from plain data (large bounds unless told otherwise)."""
    data = {
        "name": extra.pop("name", "test"),
        "bounds": list(BIG_BOUNDS if bounds is None else bounds),
        "start": list(start),
        "goal": list(goal),
        "obstacles": [[list(map(float, v)) for v in ring] for ring in obstacles],
    }
    data.update(extra)
    return Scenario.from_dict(data)


def params(**overrides) -> FieldParams:
    values = dict(q_goal=1.0, k1=1.0, q_obstacle=1.0, k2=1.0, d1=1.0, d2=3.0, step=0.4)
    values.update(overrides)
    return FieldParams(**values)


def quad_edge(r, a, b, d1):
    """Reference ∫ over the segment a→b of (r − s)/(|r − s|² − D1²)^{3/2} ds, by scipy quad.

    The segment is parametrised by arc length τ ∈ [0, L]; the foot of the perpendicular (where
    the integrand peaks) is passed to quad as a break point when it lies inside the segment.
    """
    r = np.asarray(r, dtype=float)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    length = math.hypot(*(b - a))
    u = (b - a) / length
    foot = float(np.dot(r - a, u))
    points = [foot] if 0.0 < foot < length else None

    def component(k):
        def f(tau):
            sx = a[0] + tau * u[0]
            sy = a[1] + tau * u[1]
            dx = r[0] - sx
            dy = r[1] - sy
            q = dx * dx + dy * dy - d1 * d1
            return (dx, dy)[k] / q**1.5

        with warnings.catch_warnings():
            # quad warns that it cannot certify 1e-13 near the peak; it still gets ~1e-13.
            warnings.simplefilter("ignore", IntegrationWarning)
            val, _ = quad(f, 0.0, length, epsabs=0.0, epsrel=1e-13, limit=200, points=points)
        return val

    return np.array([component(0), component(1)])


def quad_polygon(r, ring, d1):
    """Reference integral over all edges of a (not closed) ring of vertices."""
    ring = [np.asarray(v, dtype=float) for v in ring]
    total = np.zeros(2)
    for k in range(len(ring)):
        total += quad_edge(r, ring[k], ring[(k + 1) % len(ring)], d1)
    return total


def rel_err(got, want) -> float:
    got = np.asarray(got, dtype=float)
    want = np.asarray(want, dtype=float)
    return float(np.linalg.norm(got - want) / np.linalg.norm(want))


def rotation(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def step_lengths(points) -> np.ndarray:
    d = np.diff(np.asarray(points), axis=0)
    return np.hypot(d[:, 0], d[:, 1])


# A workspace with several obstacles of different shapes: boxes, a thin sliver, a thin oblique
# triangle, a concave L and an oblique quadrilateral.
CLUTTER_OBSTACLES = [
    [[5, 5], [10, 5], [10, 9], [5, 9]],
    [[14, 2], [14.08, 2], [14.08, 16], [14, 16]],  # a 0.08-wide wall
    [[20, 20], [30, 22], [20, 20.3]],  # a thin oblique sliver
    [[3, 20], [9, 20], [9, 22], [5, 22], [5, 28], [3, 28]],  # concave L
    [[24, 6], [31, 9], [28, 14], [22, 12]],
    [[12, 30], [18, 30], [18, 30.05], [12, 30.05]],  # very thin horizontal plank
]


@pytest.fixture(scope="session")
def env2() -> Scenario:
    return Scenario.load(SCENARIO_DIR / "env2.json")


@pytest.fixture(scope="session")
def clutter() -> Scenario:
    return build(
        CLUTTER_OBSTACLES,
        start=(1.0, 1.0),
        goal=(38.0, 38.0),
        bounds=[0, 0, 40, 40],
        name="clutter",
    )


@pytest.fixture(scope="session")
def empty() -> Scenario:
    return build(
        [],
        start=(0.0, 0.0),
        goal=(30.0, 40.0),
        bounds=[-10, -10, 60, 60],
        name="empty",
        max_steps=400,
    )


# -- the CLI in process, for tests of its error lines --------------------------------------------

_runner = CliRunner()


def invoke(*args):
    """`navopt ARGS...` through Typer's runner, 200 columns wide (rich wraps at 80)."""
    return _runner.invoke(app, [str(a) for a in args], env={"COLUMNS": "200"})


def one_error_line(res, *needles: str) -> str:
    """The one error line of a bad-input exit (status 2, no traceback), holding each needle."""
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("error: ") and "Traceback" not in res.output
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


# -- hostile input through the CLI (tests/test_hostile.py, tests/test_hostile_vector.py) -------

HOSTILE = REPO / "tests" / "data" / "hostile"
HOSTILE_SECONDS = 10  # the bound on any one refusal or mutated file


def run_input(path: Path, out: Path, *options: str):
    """`navopt validate` for a scenario, `navopt import` for a map; (result, seconds)."""
    if path.suffix == ".json":
        args = ["validate", str(path)]
    else:
        args = ["import", str(path), "--start", "0.5,-0.5", "--goal", "1.5,-1.5", "--out", str(out)]
        args += options
    begin = time.perf_counter()
    result = _runner.invoke(app, args)
    return result, time.perf_counter() - begin


def assert_refused(path: Path, out: Path, fragment: str = "") -> None:
    result, seconds = run_input(path, out)
    lines = result.stderr.strip().splitlines()
    assert result.exit_code == 2, result.output
    assert len(lines) == 1 and lines[0].startswith(f"error: {path}"), result.stderr
    assert fragment in lines[0], lines[0]
    assert "Traceback" not in result.output and not out.exists()
    assert seconds < HOSTILE_SECONDS


def assert_clean(result, seconds, path: Path, out: Path) -> None:
    """Exit 0 with a scenario written, or exit 2 with one line naming the file and no --out."""
    assert result.exit_code in (0, 2), result.output
    assert "Traceback" not in result.output and "internal error" not in result.output
    assert seconds < HOSTILE_SECONDS
    if result.exit_code == 2:
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and str(path) in lines[0], result.stderr
        assert not out.exists()
    elif path.suffix != ".json":
        Scenario.load(out)  # an import that succeeds writes a scenario navopt can run


NASTY = st.sampled_from(
    [0, -1, 1e308, -1e308, 1e-320, 10**19, "x", "\x1b[2J\n", None, True, [], {}, [[[]]], 2.5]
)


def mutated(draw, value, depth=0, nasty=NASTY, deepest=4):
    """`value` with one random part, at most `deepest` levels down, replaced, deleted or left."""

    def deeper(part):
        return mutated(draw, part, depth + 1, nasty, deepest)

    if isinstance(value, dict) and value and depth < deepest:
        key = draw(st.sampled_from(sorted(value)))
        action = draw(st.sampled_from(["replace", "delete", "descend"]))
        if action == "delete":
            return {k: v for k, v in value.items() if k != key}
        return {**value, key: draw(nasty) if action == "replace" else deeper(value[key])}
    if isinstance(value, list) and value and depth < deepest:
        i = draw(st.integers(0, len(value) - 1))
        new = draw(nasty) if draw(st.booleans()) else deeper(value[i])
        return [*value[:i], new, *value[i + 1 :]]
    return draw(nasty)


def truncated(draw, text: str, odds: int = 2) -> str:
    """`text`, or (one time in `odds`) a random beginning of it: a file cut short."""
    return text[: draw(st.integers(0, len(text)))] if draw(st.integers(1, odds)) == odds else text


FAST = settings(  # each property test well under 30 s on a loaded 2-core machine
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
