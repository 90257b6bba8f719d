"""The baselines table of docs/results.md: the tuned field against OMPL's planners.

    python benchmarks/baselines.py                       # 10 seeds per method and scenario
    python benchmarks/baselines.py --runs 3 --out t.md   # fewer seeds; also write the table
    python benchmarks/baselines.py --checks              # planners' time in navopt's checks
    python benchmarks/baselines.py --maps --only svg-parking city   # imported maps

For each scenario and seed:
- HGSA: `navopt.solve(scenario, "hgsa", seed=s)` (the paper's stop rule);
- NSGA-II: `navopt.pareto.run_pareto(scenario, s)` (population 100, 10 000 evaluations), and
  from its feasible front the smoothest member (least rd_back, then shortest) and the safest
  (largest d_min);
- the four OMPL planners: `navopt.planners.plan(scenario, name, seed=s)` with the default
  reproducible budget (2000 iterations), once at clearance 0 and once at clearance c, the median
  d_min of HGSA's collision-free paths on that scenario (the field's own safety margin), capped
  by the start's and the goal's clearance (the field stops within Tol of the goal, so it may keep
  more than the goal has, and a planner cannot).

Every path is measured by navopt (navopt.evaluation.metrics,
navopt.geometry.optimum.against_optimum). A run succeeds when
its path reaches the goal collision-free; the other columns are means over the successful runs.
Cost is counted the way each method is used: the field is tuned once per workspace (tune s: the
optimisation's wall time), then each query is one navigation with the tuned parameters (query
ms: median of 20 timed `navopt.navigate` calls); a planner pays its whole search per query
(query ms: median `time_s` of its runs, after one untimed warm-up plan). A trap scenario is run
for the field with and without the navigator's escape; the planners see the same geometry.
`--maps` adds imported maps (`imported_maps`: per map kind of real_maps.py the first pair that
must go round something, and the 4,304-edge city of city.py), in the guided model with the
importer's fitted settings.

Tuned parameters belong to one start and goal. "Other queries" says how far they carry: the
share of OTHER_QUERIES start/goal pairs (uniform in the free space, at least 1 from obstacles
and walls, at least half the workspace's width apart; the same pairs for every method) that the
tuned field navigates collision-free to the goal, averaged over the runs; for a planner, the
share it solves (seed 0, its default budget).
"""

from __future__ import annotations

import argparse
import math
import pathlib
import statistics
import sys
import tempfile
import time

import numpy as np
import shapely

from navopt.evaluation.judge import judge
from navopt.evaluation.navigator import navigate
from navopt.geometry.optimum import optimal_length
from navopt.pareto import run_pareto
from navopt.planners import plan
from navopt.scenario import Scenario
from navopt.solver import solve

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import real_maps  # noqa: E402  (beside this script)

ROOT = pathlib.Path(__file__).resolve().parents[1]
PLANNERS = ("ompl-rrtconnect", "ompl-rrtstar", "ompl-bitstar", "ompl-prmstar")
# (scenario of the field runs, scenario of the planner runs): a trap's escape variant has the
# trap's geometry, so the planners run once per geometry.
SCENARIOS = (
    ("env1", "env1"),
    ("env2", "env2"),
    ("env3", "env3"),
    ("trap_u", "trap_u"),
    ("trap_u_escape", None),
    ("trap_wall", "trap_wall"),
    ("trap_wall_escape", None),
)
QUERY_REPEATS = 20
OTHER_QUERIES = 20


def other_queries(scenario: Scenario, count: int = OTHER_QUERIES) -> list[Scenario]:
    """`count` copies of `scenario` with other start/goal pairs, the same for every method: in
    the largest free region (a ROS map's arena, not its unknown surround), at least
    min(1, 2·Tol) from obstacles and walls, at least half the region's narrower side apart."""
    rng = np.random.default_rng(0)
    blocked = shapely.union_all(scenario.obstacles)
    free = real_maps.largest_free(scenario.bounds, blocked)
    xmin, ymin, xmax, ymax = free.bounds
    margin = min(1.0, 2 * scenario.tolerance)
    apart = 0.5 * min(xmax - xmin, ymax - ymin)
    out = []
    while len(out) < count:
        start, goal = rng.uniform(
            [xmin + margin, ymin + margin], [xmax - margin, ymax - margin], (2, 2)
        )
        if (
            math.dist(start, goal) < apart
            or min(blocked.distance(shapely.Point(start)), blocked.distance(shapely.Point(goal)))
            < margin
            or not free.contains(shapely.MultiPoint([start, goal]))
        ):
            continue
        spec = {**scenario.to_dict(), "start": start.tolist(), "goal": goal.tolist()}
        out.append(Scenario.from_dict(spec))
    return out


def _end_clearance(scenario: Scenario) -> float:
    """How far the start and the goal are from the obstacles and the walls."""
    blocked = shapely.union_all(scenario.obstacles)
    xmin, ymin, xmax, ymax = scenario.bounds
    return min(
        min(blocked.distance(shapely.Point(p)), p[0] - xmin, xmax - p[0], p[1] - ymin, ymax - p[1])
        for p in (scenario.start, scenario.goal)
    )


def _detours(scenario: Scenario) -> bool:
    return optimal_length(scenario) > 1.01 * math.dist(scenario.start, scenario.goal)


def imported_maps() -> dict[str, Scenario]:
    """Per map kind of benchmarks/real_maps.py (the same seed and draw order as that script),
    the first of its 10 start/goal pairs whose straight line is blocked (the optimum 1 % longer),
    and the city's route of benchmarks/city.py, imported by navopt.importers: maps nobody drew
    for navopt's own workspaces."""
    from city import city_scenario

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for kind, _, drawn in real_maps.drawn(pathlib.Path(tmp), 0, real_maps.KINDS, 10):
            pairs = [Scenario.from_dict(d, source=kind) for d in drawn]
            out[kind] = next((p for p in pairs if _detours(p)), pairs[0])
    out["city"] = city_scenario()
    return out


def _carries(queries: list[Scenario], params) -> float:
    """The share of `queries` the field with `params` navigates collision-free to the goal."""
    paths = [navigate(q, params) for q in queries]
    return statistics.fmean(p.reached and not p.collision for p in paths)


def _row(
    scenario: Scenario,
    points: np.ndarray,
    tune_s: float | None,
    query_s: float,
    carries: float | None = None,
) -> dict:
    verdict = judge(scenario, points)
    metrics, ok = verdict.metrics, verdict.arrived
    return {
        "ok": ok,
        "ratio": verdict.reference["length_ratio_same_clearance"] if ok else None,
        "d_min": metrics["d_min"],
        "aol": metrics["angle_over_length"],
        "turn": math.degrees(metrics["max_turn"]),
        "cusps": metrics["cusps"],
        "tune_s": tune_s,
        "query_s": query_s,
        "carries": carries,
    }


def _query_time(scenario: Scenario, params) -> float:
    navigate(scenario, params)  # warm
    times = []
    for _ in range(QUERY_REPEATS):
        started = time.perf_counter()
        navigate(scenario, params)
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def field_rows(scenario: Scenario, seeds: range) -> dict[str, list[dict]]:
    rows: dict[str, list[dict]] = {"hgsa": [], "nsga2 smoothest": [], "nsga2 safest": []}
    queries = other_queries(scenario)
    for seed in seeds:
        result = solve(scenario, "hgsa", seed=seed)
        query_s = _query_time(scenario, result.params)
        carries = _carries(queries, result.params)
        rows["hgsa"].append(_row(scenario, result.path, result.time_s, query_s, carries))
        front = run_pareto(scenario, seed)
        if front.front:
            smoothest = min(
                front.front, key=lambda p: (p.objectives["smoothness"], p.objectives["length"])
            )
            safest = min(
                front.front, key=lambda p: (p.objectives["safety"], p.objectives["length"])
            )
            for key, point in (("nsga2 smoothest", smoothest), ("nsga2 safest", safest)):
                query_s = _query_time(scenario, point.params)
                carries = _carries(queries, point.params)
                rows[key].append(_row(scenario, point.path, front.time_s, query_s, carries))
        else:  # no feasible member: both picks fail
            for key in ("nsga2 smoothest", "nsga2 safest"):
                rows[key].append(
                    {"ok": False, "tune_s": front.time_s, "query_s": None, "carries": None}
                )
        print(f"  {scenario.name} seed {seed}: field done", file=sys.stderr, flush=True)
    return rows


def planner_rows(scenario: Scenario, seeds: range, clearance: float) -> dict[str, list[dict]]:
    rows: dict[str, list[dict]] = {}
    for name in PLANNERS:
        plan(scenario, name, seed=seeds.start, clearance=clearance)  # warm-up, untimed
        label = name if clearance == 0 else f"{name} c={clearance:.2f}"
        rows[label] = []
        for seed in seeds:
            r = plan(scenario, name, seed=seed, clearance=clearance)
            rows[label].append(_row(scenario, r.path, None, r.time_s))
        if clearance == 0:
            solved = [plan(q, name).to_dict() for q in other_queries(scenario)]
            rows[label][0]["carries"] = statistics.fmean(
                d["reached"] and not d["collision"] for d in solved
            )
    return rows


def check_share(name: str = "env2", seeds: range = range(5)) -> None:
    """How much of each planner's query time goes to navopt's exact check, which OMPL calls
    back into Python for every state and motion (median over `seeds`, warm)."""
    from navopt.planners import ompl

    scenario = Scenario.load(ROOT / "scenarios" / f"{name}.json")
    test = ompl.SegmentTest.__call__
    spent = {"calls": 0, "s": 0.0}

    def timed(self, *segment):
        started = time.perf_counter()
        free = test(self, *segment)
        spent["s"] += time.perf_counter() - started
        spent["calls"] += 1
        return free

    ompl.SegmentTest.__call__ = timed
    try:
        for planner in PLANNERS:
            plan(scenario, planner, seed=seeds.start)  # warm-up
            shares, calls, each = [], [], []
            for seed in seeds:
                spent.update(calls=0, s=0.0)
                r = plan(scenario, planner, seed=seed)
                shares.append(spent["s"] / r.time_s)
                calls.append(spent["calls"])
                each.append(spent["s"] / spent["calls"])
            print(
                f"{name} {planner}: {statistics.median(calls):.0f} checks per query, "
                f"{1e6 * statistics.median(each):.1f} us each, "
                f"{100 * statistics.median(shares):.0f}% of the query time"
            )
    finally:
        ompl.SegmentTest.__call__ = test


def _mean(rows: list[dict], key: str) -> float | None:
    values = [r[key] for r in rows if r["ok"]]
    return statistics.fmean(values) if values else None


def _fmt(value: float | None, spec: str) -> str:
    return "–" if value is None else format(value, spec)


def table(results: dict[str, dict[str, list[dict]]]) -> str:
    lines = [
        "| Scenario | Method | Success | Length ratio (equal clearance) | d_min | "
        "Angle/length (rad/unit) | Largest turn (°) | Cusps | Tune (s) | Query (ms) | "
        "Other queries |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for scenario, methods in results.items():
        for method, rows in methods.items():
            ok = sum(r["ok"] for r in rows)
            ratios = [r["ratio"] for r in rows if r["ok"] and r["ratio"] is not None]
            ratio = (
                f"{statistics.fmean(ratios):.3f} ({min(ratios):.3f}–{max(ratios):.3f})"
                if ratios
                else "–"
            )
            tunes = [r["tune_s"] for r in rows if r["tune_s"] is not None]
            queries = [r["query_s"] for r in rows if r["query_s"] is not None]
            carries = [r["carries"] for r in rows if r["carries"] is not None]
            lines.append(
                f"| {scenario} | {method} | {ok}/{len(rows)} | {ratio} | "
                f"{_fmt(_mean(rows, 'd_min'), '.3f')} | {_fmt(_mean(rows, 'aol'), '.4f')} | "
                f"{_fmt(_mean(rows, 'turn'), '.1f')} | {_fmt(_mean(rows, 'cusps'), '.1f')} | "
                f"{_fmt(statistics.fmean(tunes) if tunes else None, '.2f')} | "
                f"{_fmt(1e3 * statistics.median(queries) if queries else None, '.3f')} | "
                f"{_fmt(100 * statistics.fmean(carries) if carries else None, '.0f')}"
                f"{'%' if carries else ''} |"
            )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10, help="seeds 0..runs-1 per method")
    parser.add_argument("--out", type=pathlib.Path, help="also write the table here")
    parser.add_argument(
        "--only", nargs="+", help="these scenarios of the table only (e.g. env2 trap_u)"
    )
    parser.add_argument(
        "--checks", action="store_true", help="only time the planners' collision checks"
    )
    parser.add_argument(
        "--maps", action="store_true", help="add the imported maps (svg-parking ... city)"
    )
    args = parser.parse_args()
    if args.checks:
        check_share()
        return
    scenarios = {name: Scenario.load(ROOT / "scenarios" / f"{name}.json") for name, _ in SCENARIOS}
    geometry_of = {name: planner for name, planner in SCENARIOS}
    if args.maps:
        maps = imported_maps()
        scenarios.update(maps)
        geometry_of.update({name: name for name in maps})
    chosen = [name for name in scenarios if not args.only or name in args.only]
    seeds = range(args.runs)
    results: dict[str, dict[str, list[dict]]] = {}
    field_d_min: dict[str, list[float]] = {}  # HGSA's successful d_min, by geometry
    started = time.perf_counter()
    for name in chosen:
        results[name] = field_rows(scenarios[name], seeds)
        geometry = name.removesuffix("_escape")
        field_d_min.setdefault(geometry, [])
        field_d_min[geometry] += [r["d_min"] for r in results[name]["hgsa"] if r["ok"]]
    for name in chosen:
        planner_name = geometry_of[name]
        if planner_name is None:
            continue
        scenario = scenarios[planner_name]
        rows = planner_rows(scenario, seeds, 0.0)
        if field_d_min[planner_name]:
            # the field stops within Tol of the goal, so it may keep more than the goal has
            c = min(statistics.median(field_d_min[planner_name]), _end_clearance(scenario))
            rows.update(planner_rows(scenario, seeds, math.floor(100 * c) / 100))
        results[name].update(rows)
        print(f"  {planner_name}: planners done", file=sys.stderr, flush=True)
    text = table(results)
    print(text)
    print(f"\n{time.perf_counter() - started:.0f} s in all", file=sys.stderr)
    if args.out is not None:
        from navopt.files import write_text

        write_text(args.out, text + "\n")


if __name__ == "__main__":
    main()
