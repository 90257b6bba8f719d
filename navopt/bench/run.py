"""`navopt bench`: every instance × algorithm × run of a suite as one study (navopt.study: its
store, resume after kill -9, seeds, Dask), then the anytime report of single-objective fitness
and, for multi-objective algorithms, of hypervolume."""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from navopt.algorithms.termination import StopRule
from navopt.anytime_report import (
    AnytimeReport,
    Profile,
    in_study_order,
    runtime_profile,
    write_profiles,
)
from navopt.bench.suite import Suite
from navopt.files import write_text
from navopt.study import StudyDefinition, StudyOutcome, StudyStore, run_study
from navopt.study.definition import StudyError

MAX_BUDGET = 1_000_000  # evaluations per run: the history keeps a row per generation
HYPERVOLUME = "loss 1 − HV (HV: normalised hypervolume of the feasible rows evaluated so far)"


def bench_stop(budget: int) -> StopRule:
    """A fixed budget: `budget` evaluations, no stall rule (a run that stalls keeps searching,
    as in a fixed-budget benchmark), at most as many generations as evaluations."""
    if isinstance(budget, bool) or not isinstance(budget, int) or not 1 <= budget <= MAX_BUDGET:
        raise StudyError(f"budget must be a whole number of evaluations in 1..{MAX_BUDGET:,}")
    return StopRule(max_evals=budget, stall_generations=budget, max_generations=budget)


def bench_definition(
    suite: Suite, algorithms: Iterable[str], runs: int, budget: int
) -> StudyDefinition:
    """The study of a suite: its instances under their suite-qualified names, each algorithm
    with its defaults, `runs` runs of `budget` evaluations."""
    return StudyDefinition.build(
        suite.scenarios(),
        algorithms,
        runs,
        stop=bench_stop(budget),
        problems=suite.problems(),
        multi_objective=True,
    )


def run_bench(
    suite: Suite,
    algorithms: Iterable[str],
    runs: int,
    budget: int,
    store: str | os.PathLike,
    **kwargs,
) -> StudyOutcome:
    """Run (or resume) a suite's study in `store`; `kwargs` go to navopt.study.run_study
    (workers, scheduler, progress, ...)."""
    return run_study(bench_definition(suite, algorithms, runs, budget), store, **kwargs)


def default_budgets(budget: int) -> list[int]:
    """The fixed-budget columns: the powers of ten from 100 below `budget`, and `budget`."""
    return [10**k for k in range(2, 7) if 10**k < budget] + [budget]


def hypervolume_profiles(rows: Iterable[Mapping[str, Any]]) -> list[Profile]:
    """A Profile per multi-objective run whose `best` is the loss 1 − HV of its anytime
    hypervolume record (navopt.study.hypervolume), so lower is better as for fitness."""
    out = []
    for row in rows:
        record = row.get("hypervolume")
        if row["status"] != "ok" or not record:
            continue
        losses = ((e, 1.0 - float(h)) for e, h in record)
        out.append(Profile.of(row, losses, "hypervolume"))
    return out


def write_bench_report(
    store: str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    budgets: Sequence[int],
    suite: Suite | None = None,
) -> dict[str, AnytimeReport]:
    """Write under `out_dir` the anytime report of the single-objective runs (ecdf.png, cd.png,
    fixed_budget.md/.csv, anytime.csv), that of the multi-objective runs' hypervolume in
    hypervolume/, and bench.md (what was run; the map-level problems' held-out figures).
    Returns the reports by part ("fitness", "hypervolume"); StudyError if there is none."""
    with StudyStore.read(store) as db:
        study, scenarios, rows = db.study, db.scenarios(), db.rows(with_result=True)
    names = [*scenarios, *study["algorithms"]]
    try:
        parts = {
            "fitness": (in_study_order(runtime_profile(rows), names), "fitness (eq. 12)"),
            "hypervolume": (in_study_order(hypervolume_profiles(rows), names), HYPERVOLUME),
        }
    except (KeyError, TypeError, ValueError) as exc:
        raise StudyError(f"{store}: a stored run cannot be read ({exc})") from None
    if any((r.get("result") or {}).get("map_tuning") for r in rows):
        parts["fitness"] = (parts["fitness"][0], "objective of the map-level problem")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    reports = {}
    for part, (profiles, measure) in parts.items():
        if profiles:
            where = out if part == "fitness" else out / part
            reports[part] = write_profiles(
                Path(store).name, profiles, rows, scenarios, where, budgets=budgets,
                measure=measure,
            )  # fmt: skip
    if not reports:
        raise StudyError(f"{store}: no run to analyse (no run is stored ok with a history)")
    write_text(out / "bench.md", bench_markdown(store, study, rows, reports, suite))
    return reports


def bench_markdown(store, study, rows, reports, suite: Suite | None) -> str:
    lines = [f"# Benchmark: {suite.label if suite else Path(store).name}", ""]
    if suite is not None:
        lines += [suite.description, "", "| Instance | Kind | SHA-256 |", "|---|---|---|"]
        lines += [f"| {i.name} | {i.kind} | `{i.sha256}` |" for i in suite.instances]
        lines.append("")
    ok = sum(r["status"] == "ok" for r in rows)
    lines += [
        f"Algorithms {', '.join(study['algorithms'])}; {study['runs']} run(s) per instance and "
        f"algorithm, each of at most "
        f"{study['max_evals']:,} evaluations; {ok} of {len(rows)} stored runs ok "
        f"(store {Path(store).name}, navopt {study['navopt_version']}).",
        "",
    ]
    if "fitness" in reports:
        lines += ["- single-objective runs: fixed_budget.md, ecdf.png, cd.png (if tested)", ""]
    if "hypervolume" in reports:
        lines += [
            "- multi-objective runs: hypervolume/fixed_budget.md, hypervolume/ecdf.png: the loss "
            "1 − HV, HV the hypervolume of the feasible non-dominated rows evaluated so far, "
            "objectives divided by the scenario's fixed reference point (navopt.pareto."
            "reference_point: max_steps × the step's upper bound, max_steps, 1/D_MIN_FLOOR)",
            "",
        ]
    lines += heldout_markdown(rows)
    return "\n".join(lines) + "\n"


def heldout_markdown(rows) -> list[str]:
    """The map-level problems' tuned fields on their training and held-out queries."""
    cells: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in rows:
        result = r.get("result") or {}
        if r["status"] == "ok" and result.get("map_tuning"):
            cells.setdefault((r["scenario"], r["algorithm"]), []).append(result)
    if not cells:
        return []
    lines = [
        "## Map-level problems: the tuned fields on their queries",
        "",
        "| Instance | Algorithm | Runs | Training success | Held-out success | "
        "Held-out median length ratio |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for (scenario, algorithm), results in cells.items():
        ratios = [
            r["held_out"]["length_ratio"]["median"]
            for r in results
            if r["held_out"]["length_ratio"]["median"] is not None
        ]
        lines.append(
            f"| {scenario} | {algorithm} | {len(results)} "
            f"| {np.median([r['training']['success'] for r in results]):.2f} "
            f"| {np.median([r['held_out']['success'] for r in results]):.2f} "
            f"| {np.median(ratios) if ratios else math.nan:.3f} |"
        )
    lines += [
        "",
        "Medians over the runs: the share of queries reached collision-free, and the median "
        "ratio of path length to the optimum (clearance 0) over the held-out queries reached.",
        "",
    ]
    return lines
