"""Throughput of navopt's compiled kernels against a plain-numpy reference of the same model.

    python benchmarks/throughput.py [--quick] [--threads N] [--seed S]

Prints, as plain text:
1. a parity check: navopt's paths against benchmarks/numpy_reference.py's (same parameters);
2. navigations/s, navopt against numpy, for a population of 50 (`navopt.navigate_batch`) and for
   single parameter sets (`navopt.navigate`), and full evaluations/s (`navopt.evaluate`:
   navigation + metrics + fitness) at population 50, on scenarios/env2.json (40×40);
3. scaling with the number of obstacle edges (10, 100, 1,000) and with the population
   (1, 50, 1,000);
4. the project's throughput targets, each met or missed.

Parameters are drawn uniformly from the scenario's bounds with a fixed seed. Every figure is
timed after a warm-up call (numba compiles or loads its cache there) with time.perf_counter over
several rounds that together last at least --min-time seconds (0.5 s with --quick); the figure is
the best round (as timeit advises: other work on the machine only ever slows a round down).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np

import navopt

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy_reference as ref  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ENV2 = ROOT / "scenarios" / "env2.json"

# Targets on the project's 2-core machine.
TARGET_SPEEDUP_BATCH = 20.0  # navopt / numpy, population 50
TARGET_SPEEDUP_SINGLE = 100.0  # navopt / numpy, one parameter set
TARGET_RATE_BATCH = 25_000.0  # navigations/s, population 50

PARITY_TOL = 1e-9  # max |Δ| of path points, for paths with the same step count


# --------------------------------------------------------------------------- timing


def load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


def rate(fn: Callable[[], object], per_call: int, min_time: float, rounds: int) -> float:
    """Items per second of `fn` (which handles `per_call` items a call), after one warm-up call:
    the best of `rounds` timed rounds of at least min_time / rounds seconds each (fewer rounds,
    but at least 3, when single calls are slow; at least min_time seconds in all).

    The best round, as `timeit` advises: other work on the machine only ever slows a round down.
    """
    fn()
    slice_time = min_time / rounds
    rates: list[float] = []
    total = 0.0
    while len(rates) < rounds and not (len(rates) >= 3 and total >= 2 * min_time):
        calls = 0
        t0 = time.perf_counter()
        while True:
            fn()
            calls += 1
            elapsed = time.perf_counter() - t0
            if elapsed >= slice_time:
                break
        total += elapsed
        rates.append(per_call * calls / elapsed)
    return max(rates)


# --------------------------------------------------------------------------- workspaces


def draw_params(scenario: navopt.Scenario, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(scenario.lower, scenario.upper, size=(n, len(navopt.PARAM_NAMES)))


def scattered_scenario(n_edges: int, seed: int) -> navopt.Scenario:
    """A 40×40 workspace with exactly `n_edges` obstacle edges: about n_edges / 4 small convex
    polygons (squares, a few pentagons or more to make up the count), one per cell of a square
    grid, randomly rotated and sized, keeping clear of the start (2, 2) and the goal (38, 38)."""
    rng = np.random.default_rng(seed)
    start, goal = np.array([2.0, 2.0]), np.array([38.0, 38.0])
    n_poly = max(1, n_edges // 4)
    counts = np.full(n_poly, n_edges // n_poly)
    counts[: n_edges - counts.sum()] += 1
    if counts.min() < 3:
        raise ValueError(f"cannot make {n_edges} edges")
    g = math.ceil(math.sqrt(n_poly))
    while True:
        cell = 40.0 / g
        radius = 0.3 * cell
        grid = np.stack(np.meshgrid(np.arange(g), np.arange(g)), axis=-1).reshape(-1, 2)
        centres = (grid + 0.5) * cell
        clear = (np.hypot(*(centres - start).T) > radius + 1.0) & (
            np.hypot(*(centres - goal).T) > radius + 1.0
        )
        if clear.sum() >= n_poly:
            break
        g += 1
    chosen = centres[rng.permutation(np.flatnonzero(clear))[:n_poly]]
    rings = []
    for (cx, cy), count in zip(chosen, counts, strict=True):
        r = radius * rng.uniform(0.6, 1.0)
        phase = rng.uniform(0.0, 2.0 * math.pi)
        angles = phase + 2.0 * math.pi * np.arange(count) / count
        rings.append(np.column_stack([cx + r * np.cos(angles), cy + r * np.sin(angles)]).tolist())
    return navopt.Scenario.from_dict(
        {
            "name": f"scattered-{n_edges}",
            "bounds": [0, 0, 40, 40],
            "start": start.tolist(),
            "goal": goal.tolist(),
            "obstacles": rings,
        }
    )


# --------------------------------------------------------------------------- parity


def compare_paths(scenario: navopt.Scenario, X: np.ndarray) -> tuple[int, int, int, float]:
    """(paths, step counts that differ, reached flags that differ, max |Δ| of points over the
    paths with equal step counts) between navopt.navigate_batch and the numpy reference."""
    batch = navopt.navigate_batch(scenario, X)
    points, steps, reached = ref.navigate_batch(ref.Workspace.from_scenario(scenario), X)
    same = steps == batch.steps
    worst = 0.0
    for k in np.flatnonzero(same):
        n = steps[k] + 1
        worst = max(worst, float(np.abs(points[k, :n] - batch.points[k, :n]).max()))
    return len(X), int((~same).sum()), int((reached != batch.reached).sum()), worst


def check(ok: bool, message: str) -> None:
    """An assertion that `python -O` keeps."""
    if not ok:
        raise AssertionError(message)


def parity(scenarios: dict[str, navopt.Scenario], X: np.ndarray, X_more: np.ndarray) -> None:
    print("Parity: navopt's kernel against the numpy reference (same parameter rows)")
    print(
        f"  {'workspace':<16}{'paths':>7}{'steps differ':>14}{'reached differ':>16}"
        f"{'max |Δ| (equal steps)':>24}"
    )
    worst_all = 0.0
    cases = [(name, sc, X) for name, sc in scenarios.items()]
    cases.insert(1, ("env2 (more)", scenarios["env2"], X_more))
    for name, sc, rows in cases:
        n, d_steps, d_reached, worst = compare_paths(sc, rows)
        worst_all = max(worst_all, worst)
        print(f"  {name:<16}{n:>7}{d_steps:>14}{d_reached:>16}{worst:>24.3g}")
    env2 = scenarios["env2"]
    ws = ref.Workspace.from_scenario(env2)

    # Single navigations (navopt.navigate), including the collision verdict.
    step_diffs = verdict_diffs = 0
    for row in X:
        mine = navopt.navigate(env2, navopt.FieldParams.from_array(row))
        points, reached, collision, steps = ref.navigate(ws, row)
        if steps != mine.steps:
            step_diffs += 1
            continue
        worst_all = max(worst_all, float(np.abs(points - mine.points).max()))
        verdict_diffs += (collision, reached) != (mine.collision, mine.reached)
    print(
        f"  navopt.navigate on env2: {len(X)} paths, {step_diffs} differ in steps, "
        f"{verdict_diffs} of the others in (collision, reached)"
    )

    # The field itself at random points.
    rng = np.random.default_rng(12345)
    P = rng.uniform(env2.lower, env2.upper, size=(500, 7))
    R = rng.uniform(0.0, 40.0, size=(500, 2))
    mine = np.vstack(
        [navopt.field(env2, navopt.FieldParams.from_array(p), r) for p, r in zip(P, R, strict=True)]
    )
    theirs = ref.field(ws, P, R)
    rel = float(
        (np.abs(mine - theirs).max(axis=1) / np.maximum(np.abs(mine).max(axis=1), 1e-300)).max()
    )
    print(f"  navopt.field at 500 random points: max relative |Δ| {rel:.3g}")
    check(worst_all <= PARITY_TOL, f"paths differ by {worst_all:.3g} > {PARITY_TOL:g}")
    check(verdict_diffs == 0, "collision or reached verdicts differ")
    check(rel <= PARITY_TOL, f"field differs by {rel:.3g} (relative) > {PARITY_TOL:g}")
    print(f"  OK: paths agree within {PARITY_TOL:g} wherever their step counts agree")
    print()


# --------------------------------------------------------------------------- report


def fmt_rate(x: float) -> str:
    return f"{x:,.0f}" if x >= 100 else f"{x:,.1f}"


LABEL = 34  # width of a table's first column
COL = 12  # width of the other columns


def row(label: str, fast: float, slow: float | None, *extra: str) -> str:
    """A table row: label, navopt/s, numpy/s, speed-up, then any extra columns."""
    if slow is None:
        cells = f"{fmt_rate(fast):>{COL}}{'—':>{COL}}{'—':>{COL}}"
    else:
        cells = f"{fmt_rate(fast):>{COL}}{fmt_rate(slow):>{COL}}{f'{fast / slow:.0f}×':>{COL}}"
    return f"  {label:<{LABEL}}{cells}" + "".join(f"{x:>{COL}}" for x in extra)


def header(first: str, *extra: str) -> str:
    names = ("navopt/s", "numpy/s", "speed-up", *extra)
    return f"  {first:<{LABEL}}" + "".join(f"{x:>{COL}}" for x in names)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer and shorter timing rounds")
    parser.add_argument("--threads", type=int, default=None, help="numba threads (set_num_threads)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the parameter draws")
    parser.add_argument(
        "--min-time", type=float, default=None, help="seconds per figure (default 2, quick 0.5)"
    )
    args = parser.parse_args(argv)
    if args.threads is not None:
        if not 1 <= args.threads <= numba.config.NUMBA_NUM_THREADS:
            parser.error(f"--threads must be 1..{numba.config.NUMBA_NUM_THREADS}")
        numba.set_num_threads(args.threads)
    min_time = args.min_time if args.min_time is not None else (0.5 if args.quick else 2.0)
    rounds = 5 if args.quick else 10

    env2 = navopt.Scenario.load(ENV2)
    X50 = draw_params(env2, 50, args.seed)
    scaled = {f"{n} edges": scattered_scenario(n, seed=args.seed + n) for n in (10, 100, 1000)}
    # The numpy reference models the paper's navigator, without navopt's optional escape.
    check(
        not any(getattr(sc, "escape", False) for sc in (env2, *scaled.values())),
        "a benchmark workspace turns the navigator's escape on",
    )
    navopt.navigate_batch(env2, X50)  # compile (or load the cache) before anything is timed

    print("navopt throughput benchmark")
    print(
        f"  python {platform.python_version()}, numpy {np.__version__}, "
        f"numba {numba.__version__}, {platform.machine()}, "
        f"{numba.config.NUMBA_NUM_THREADS} CPUs seen by numba"
    )
    print(
        f"  numba threads used: {numba.get_num_threads()} "
        f"(threading layer: {numba.threading_layer()})"
    )
    print(
        f"  workspace: {env2.name} ({ENV2.relative_to(ROOT)}), 40×40, "
        f"{len(env2.obstacles)} obstacles, {env2.edges.count} edges, "
        f"Tol {env2.tolerance}, max_steps {env2.max_steps}"
    )
    print(f"  parameters: uniform in the scenario's bounds, seed {args.seed}")
    print("  navigator: the paper's (local-minimum escape off, as in every workspace here)")
    print(f"  timing: best of {rounds} rounds, ≥ {min_time:g} s per figure, after a warm-up")
    print(f"  load average at start: {load()} (other work on the machine slows the figures, the")
    print("  parallel ones most: a thread that is descheduled holds up its whole batch)")
    print()

    parity({"env2": env2, **scaled}, X50, draw_params(env2, 200 if args.quick else 1000, 99))

    ws2 = ref.Workspace.from_scenario(env2)
    params50 = [navopt.FieldParams.from_array(r) for r in X50]
    steps50 = navopt.navigate_batch(env2, X50).steps

    def time_pair(sc, X, batch=None):
        """(navopt, numpy) navigations/s over the rows of X, `batch` rows a call (all at once
        by default)."""
        ws = ref.Workspace.from_scenario(sc)
        chunks = [X] if batch is None else [X[i : i + batch] for i in range(0, len(X), batch)]

        def fast_fn():
            for chunk in chunks:
                navopt.navigate_batch(sc, chunk)

        def slow_fn():
            for chunk in chunks:
                ref.navigate_batch(ws, chunk)

        return rate(fast_fn, len(X), min_time, rounds), rate(slow_fn, len(X), min_time, rounds)

    def singles_navopt():
        for p in params50:
            navopt.navigate(env2, p)

    def singles_numpy():
        for r in X50:
            ref.navigate(ws2, r)

    batch_fast, batch_slow = time_pair(env2, X50)
    single_fast = rate(singles_navopt, len(X50), min_time, rounds)
    single_slow = rate(singles_numpy, len(X50), min_time, rounds)
    eval_fast = rate(lambda: navopt.evaluate(env2, X50), len(X50), min_time, rounds)

    print(
        f"Navigations per second on {env2.name} "
        f"(mean {steps50.mean():.0f} steps a path, {np.mean(steps50 == env2.max_steps):.0%}"
        f" stop at max_steps)"
    )
    print(header("workload"))
    print(row("population of 50 (navigate_batch)", batch_fast, batch_slow))
    print(row("single parameter set (navigate)¹", single_fast, single_slow))
    print(row("evaluate, population of 50²", eval_fast, None))
    print("  ¹ one call per parameter set, over the same 50 sets; both sides include the")
    print("    collision check of the returned path")
    print("  ² evaluations/s: navigation + metrics + fitness (navopt.evaluate); no numpy twin")
    print()

    print("Scaling with the number of obstacle edges (population of 50; generated 40×40")
    print("workspaces of small scattered polygons, start and goal kept free)")
    print(header("workspace", "steps/path"))
    for sc in [env2, *scaled.values()]:
        steps = navopt.navigate_batch(sc, X50).steps
        fast, slow = time_pair(sc, X50)
        label = f"{sc.edges.count:>5} edges, {len(sc.obstacles):>3} obstacles"
        label += " (env2)" if sc is env2 else ""
        print(row(label, fast, slow, f"{steps.mean():.0f}"))
    print()

    print(f"Scaling with the population ({env2.name}, navigate_batch; evaluate/s alongside)")
    print(header("population", "evaluate/s", "steps/path"))
    X1000 = draw_params(env2, 1000, args.seed + 1000)
    for n, X in ((1, X50), (50, X50), (1000, X1000)):
        fast, slow = time_pair(env2, X, batch=n)
        chunks = [X[i : i + n] for i in range(0, len(X), n)]

        def evaluate_all(chunks=chunks):
            for chunk in chunks:
                navopt.evaluate(env2, chunk)

        ev = rate(evaluate_all, len(X), min_time, rounds)
        steps = navopt.navigate_batch(env2, X).steps
        label = f"{n:>5}" + (" (50 sets, one a call)" if n < len(X) else "")
        print(row(label, fast, slow, fmt_rate(ev), f"{steps.mean():.0f}"))
    print()

    print("Targets (2-core machine)")
    checks = [
        (
            f"navigate_batch, population 50: ≥ {TARGET_SPEEDUP_BATCH:.0f}× numpy",
            batch_fast / batch_slow >= TARGET_SPEEDUP_BATCH,
            f"{batch_fast / batch_slow:.0f}×",
        ),
        (
            f"navigate, single parameter set: ≥ {TARGET_SPEEDUP_SINGLE:.0f}× numpy",
            single_fast / single_slow >= TARGET_SPEEDUP_SINGLE,
            f"{single_fast / single_slow:.0f}×",
        ),
        (
            f"navigate_batch, population 50: ≥ {TARGET_RATE_BATCH:,.0f} navigations/s",
            batch_fast >= TARGET_RATE_BATCH,
            f"{batch_fast:,.0f}/s",
        ),
    ]
    for label, ok, value in checks:
        print(f"  {label:<56}{value:>12}   {'met' if ok else 'MISSED'}")
    print(f"  load average at end: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
