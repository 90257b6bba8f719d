"""Issue 17 §6: success and planning time of the OMPL planners against their budget, per map.

    python benchmarks/planner_budgets.py --out pb          # the seven real_maps kinds + aisles
    python benchmarks/planner_budgets.py --out pb --map warehouse-20-40-10-2-1.map \\
        --map Paris_1_256.map --map AR0015SR.map           # MovingAI maps too (not shipped)

Maps: the seven kinds of benchmarks/real_maps.py (its draw of seed 0, one start/goal pair
each), tests/data/maps/aisles.map (one pair drawn by real_maps.pairs from seed 0), and each
`--map` (the same). Per map, each planner (`--planners`, default RRT-Connect, RRT*, BIT*,
PRM*) plans the pair with `--seeds` seeds (default 0-4) under each budget: `--budgets` fixed
iteration budgets (default 2000 and 20000, kept exactly) and navopt's default (2,000
iterations doubled while the planner has no path, up to the planner's cap: its
`default_budget`).
A run is `navopt.planners.plan` without its reference optimum (the reference searches take
seconds on the MovingAI maps): the planner's call, timed as `time_s`, then its path judged by
navopt.evaluation.judge; it succeeds when the path reaches the goal collision-free. The length
is relative to the shortest successful path any planner found on that map in this run (not the
optimum), to show what a budget buys.

OUT/runs.json holds every run (written after each map); OUT/table.md the table.

`--first-path` measures instead when BIT* finds its first path, with OMPL's settings and with
rewire factor 2 and 500 samples a batch (BIT*'s `setStopOnSolnImprovement`, so its solve
returns at its first path, within 400,000 iterations): OUT/first_path.md.

`--options` measures instead what the planner options cost at and past the bounds navopt gives
them (navopt.planners.ompl.OPTIONS, docs/cli.md): each setting of OPTION_RUNS, set through
OMPL's setters directly (past a bound the plugin would refuse it), plans env2 and env2 with
its goal walled in (no path: the default budget doubles to the planner's cap), seed 0, with
navopt's default budget: OUT/options.md.
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import sys
import tempfile
import time

import numpy as np

from navopt.evaluation.judge import judge
from navopt.files import write_json, write_text
from navopt.planners import Budget
from navopt.planners.ompl import OmplPlanner
from navopt.registry import PLANNERS as PLANNERS_GROUP
from navopt.registry import load_plugin
from navopt.scenario import Scenario

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import real_maps  # noqa: E402  (beside this script)

AISLES = pathlib.Path(__file__).resolve().parent.parent / "tests" / "data" / "maps" / "aisles.map"
PLANNERS = {
    "ompl-rrtconnect": "RRT-Connect",
    "ompl-rrtstar": "RRT*",
    "ompl-bitstar": "BIT*",
    "ompl-prmstar": "PRM*",
}
DEFAULT = "default"
BITSTAR_SETTINGS = {"OMPL's": {}, "rewire 2, 500 a batch": {"setRewireFactor": 2.0,
                                                            "setSamplesPerBatch": 500}}  # fmt: skip

# (OMPL planner, its setters and values): at the bounds of ompl.OPTIONS and past them.
OPTION_RUNS = [
    ("RRTstar", {"setRewireFactor": 1.0}),
    ("RRTstar", {"setRewireFactor": 2.0}),
    ("RRTstar", {"setRewireFactor": 4.0}),
    ("RRTstar", {"setRewireFactor": 10.0}),
    ("BITstar", {}),
    ("BITstar", {"setSamplesPerBatch": 1000}),
    ("BITstar", {"setSamplesPerBatch": 10_000}),
    ("BITstar", {"setRewireFactor": 10.0, "setSamplesPerBatch": 10_000}),
]
ENV2 = pathlib.Path(__file__).resolve().parent.parent / "scenarios" / "env2.json"
# Two bars closing env2's corner round its goal (38, 38).
GOAL_WALLS = [[[35, 35], [40, 35], [40, 36], [35, 36]], [[35, 35], [36, 35], [36, 40], [35, 40]]]


def option_costs() -> str:
    """OUT/options.md's table: per OPTION_RUNS setting and map, the plan's time, iterations
    and whether it arrived."""
    env2 = Scenario.load(ENV2)
    walled = Scenario.from_dict({**env2.to_dict(), "obstacles": [*env2.to_dict()["obstacles"],
                                                                 *GOAL_WALLS]})  # fmt: skip
    lines = [
        "| planner | options | map | time s | iterations | arrived |",
        "|---|---|---|---:|---:|---|",
    ]
    for kind, setters in OPTION_RUNS:

        def configure(planner, setters=setters):
            for setter, value in setters.items():
                getattr(planner, setter)(value)

        planner = OmplPlanner(kind, configure)
        for name, scenario in (("env2", env2), ("env2, goal walled in", walled)):
            row = run(scenario, planner, 0, planner.default_budget)
            shown = ", ".join(f"{k} {v:g}" for k, v in setters.items()) or "OMPL's"
            lines.append(f"| {kind} | {shown} | {name} | {row['time_s']:.2f} "
                         f"| {row['iterations']:,} | {row['arrived']} |")  # fmt: skip
            print(lines[-1], flush=True)
    return "\n".join(lines) + "\n"


def maps(directory: pathlib.Path, files: list[pathlib.Path]) -> dict[str, Scenario]:
    """One scenario per map: the real_maps kinds' first pair of seed 0, then aisles and
    `files`, each with one pair drawn from seed 0."""
    kinds = real_maps.ORDER
    found = {
        kind: Scenario.from_dict(scenarios[0], source=kind)
        for kind, _, scenarios in real_maps.drawn(directory, 0, kinds, 1)
    }
    for path in [AISLES, *files]:
        pair = real_maps.pairs(path, 1, np.random.default_rng(0), None)[0]
        found[path.stem] = Scenario.from_dict(pair, source=str(path))
    return found


def run(scenario: Scenario, planner, seed: int, budget: Budget) -> dict:
    """One plan, as navopt.planners.plan makes it (the planner's call timed, its path judged)
    without the reference optimum."""
    began = time.perf_counter()
    planned = planner.plan(scenario, seed=seed, clearance=0.0, budget=budget, simplify=False)
    time_s = time.perf_counter() - began
    verdict = judge(scenario, np.asarray(planned.points, dtype=float), reference=False)
    return {
        "arrived": verdict.arrived,
        "length": verdict.metrics["length"] if verdict.arrived else None,
        "time_s": time_s,
        "iterations": planned.iterations,
        "used": budget.used(planned.iterations),
        "status": planned.status,
    }


def measure_map(scenario: Scenario, planners, seeds, budgets) -> list[dict]:
    rows = []
    for name in planners:
        planner = load_plugin(name, PLANNERS_GROUP).build({})
        for label, budget in budgets.items():
            if label == DEFAULT:  # as navopt.planners.plan resolves it: the planner's own cap
                budget = getattr(planner, "default_budget", budget)
            for seed in seeds:
                row = {"planner": name, "budget": label, "seed": seed}
                rows.append(row | run(scenario, planner, seed, budget))
                print(f"  {name:16s} {label:>8s} seed {seed}: {rows[-1]}", flush=True)
    return rows


def first_paths(scenario: Scenario, seeds) -> dict[str, list[dict]]:
    """Per BIT* setting, per seed: the iterations, time and length of its first path."""
    found = {}
    for label, setters in BITSTAR_SETTINGS.items():

        def configure(planner, setters=setters):
            for setter, value in setters.items():
                getattr(planner, setter)(value)
            planner.setStopOnSolnImprovement(True)

        bitstar = OmplPlanner("BITstar", configure)
        found[label] = [run(scenario, bitstar, seed, Budget(400_000)) for seed in seeds]
    return found


def first_path_table(found: dict[str, dict[str, list[dict]]]) -> str:
    head = "| map | BIT* settings | first path at iteration (seeds) | median | median s | length |"
    lines = [head, "|---|---|---|---:|---:|---:|"]
    for name, by_setting in found.items():
        for label, rows in by_setting.items():
            ok = [r for r in rows if r["arrived"]]
            lengths = statistics.median(r["length"] for r in ok) if ok else float("nan")
            iterations = ", ".join(f"{r['iterations']:,}" for r in rows)
            lines.append(
                f"| {name} | {label} | {iterations} "
                f"| {statistics.median(r['iterations'] for r in rows):,.0f} "
                f"| {statistics.median(r['time_s'] for r in rows):.2f} | {lengths:.1f} |"
            )
    return "\n".join(lines) + "\n"


def table(runs: dict[str, list[dict]], labels: list[str]) -> str:
    """Per map and planner, per budget: successes, median planning time, median length over
    the shortest found (default budget: the median iteration budget it ended with too)."""
    head = ["map", "planner"] + [f"{_label(b)}: success, median s, length" for b in labels]
    lines = ["| " + " | ".join(head) + " |", "|---|---" + "|---:" * len(labels) + "|"]
    for name, rows in runs.items():
        lengths = [r["length"] for r in rows if r["arrived"]]
        best = min(lengths) if lengths else None
        for planner in dict.fromkeys(r["planner"] for r in rows):
            cells = []
            for label in labels:
                cell = [r for r in rows if r["planner"] == planner and r["budget"] == label]
                ok = [r for r in cell if r["arrived"]]
                time_s = statistics.median(r["time_s"] for r in cell)
                ratio = statistics.median(r["length"] / best for r in ok) if ok else None
                text = f"{len(ok)}/{len(cell)}, {time_s:.2f}, "
                text += "–" if ratio is None else f"{ratio:.2f}"
                if label == DEFAULT:
                    used = statistics.median(r["used"] for r in cell)
                    text += f" (used {used:,.0f})"
                cells.append(text)
            lines.append(
                f"| {name} | {PLANNERS.get(planner, planner)} | " + " | ".join(cells) + " |"
            )
    return "\n".join(lines) + "\n"


def _label(budget: str) -> str:
    return "default" if budget == DEFAULT else f"{int(budget):,}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, required=True)
    parser.add_argument("--map", type=pathlib.Path, action="append", default=[])
    parser.add_argument("--planners", default=",".join(PLANNERS))
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--budgets", default="2000,20000", help="fixed iteration budgets")
    parser.add_argument("--first-path", action="store_true", help="BIT*'s first path instead")
    parser.add_argument("--options", action="store_true", help="the options' cost instead")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    if args.options:
        args.out.mkdir(parents=True, exist_ok=True)
        write_text(args.out / "options.md", option_costs())
        return
    if args.first_path:
        args.out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory() as tmp:
            found = {
                n: first_paths(sc, seeds) for n, sc in maps(pathlib.Path(tmp), args.map).items()
            }
        write_text(args.out / "first_path.md", first_path_table(found))
        print(first_path_table(found))
        return
    budgets = {b: Budget(int(b)) for b in args.budgets.split(",")} | {DEFAULT: Budget.default()}
    args.out.mkdir(parents=True, exist_ok=True)
    runs: dict[str, list[dict]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, scenario in maps(pathlib.Path(tmp), args.map).items():
            print(f"{name}: {len(scenario.obstacles)} obstacles", flush=True)
            runs[name] = measure_map(scenario, args.planners.split(","), seeds, budgets)
            write_json(args.out / "runs.json", runs)
    write_text(args.out / "table.md", table(runs, list(budgets)))
    print(table(runs, list(budgets)))


if __name__ == "__main__":
    main()
