"""The report of a study store: Table 1 of the paper for our runs, a significance test, the
algorithms and planners side by side, and figures.

    write_report("study.db", "report/")

writes, each atomically (a temporary file beside it, then os.replace):

- `table.md`, `table.csv`: per scenario and algorithm the runs stored, f* (best fitness),
  mean, std and (CSV only) median fitness, t_ave (mean run time in seconds), mean evaluations,
  the success rate (share of runs that reached the goal without collision), the one-sided
  Mann–Whitney U p-value of "HGSA's fitness is lower than this algorithm's", and the paper's
  published Table 1 values beside ours for reference (not comparable: see `PAPER_NOTE`);
- `comparison.csv`, and a second table in `table.md`: per scenario, algorithm and planner the
  success rate, the median length ratios, d_min, mean clearance and smoothness of the successful
  paths, the time of one query, and for algorithms the time of the tuning run (`side_by_side`);
- `boxplot.png`: fitness per algorithm, one panel per scenario;
- `convergence.png`: best fitness so far against evaluations, the mean over runs with a band from
  the first to the third quartile per algorithm, one panel per scenario;
- `best_paths.png`: the best run's path of each algorithm and planner (columns) in each scenario
  (rows);
- `overlay.png`: those best paths overlaid, one panel per scenario.

Planners have no fitness: the box plot, the convergence figure and Table 1 show algorithms only
(and are left out of a study without algorithms). Only runs stored with status "ok" enter the
statistics; failed runs are counted.
"""

from __future__ import annotations

import csv
import io
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import mannwhitneyu

from navopt.evaluation.navigator import navigate
from navopt.files import write_text
from navopt.options import options_text
from navopt.params import FieldParams
from navopt.planners import describe_budget
from navopt.plot import (
    best_paths_figure,
    boxplot_figure,
    overlay_figure,
    save,
    shown,
    study_convergence_figure,
)
from navopt.scenario import Scenario
from navopt.study.rows import best_run, fitness_of, ok_runs, succeeded
from navopt.study.store import StudyStore

# Zou & Zhu, Table 1: f* (best fitness over 15 runs) and t_ave (mean CPU time, in minutes).
PAPER_TABLE1: dict[str, dict[str, tuple[float, float]]] = {
    "env1": {"ga": (291.9517, 4.4501), "sa": (290.0510, 1.7942), "hgsa": (287.3537, 2.5092)},
    "env2": {"ga": (264.7976, 4.7913), "sa": (263.7880, 1.9054), "hgsa": (261.3471, 3.1549)},
    "env3": {"ga": (265.5475, 3.4564), "sa": (263.5825, 1.4285), "hgsa": (262.6091, 2.6845)},
}
PAPER_NOTE = (
    "Paper columns: Zou & Zhu's published Table 1 (Matlab on a Pentium PC; t_ave in minutes), "
    "shown for reference only. The paper publishes neither its fitness weights w1..w4 nor its "
    "three workspaces: navopt's env1-env3 and default weights are its own, so the fitness values "
    "and times are not comparable with ours - only the ranking of the algorithms is."
)
REFERENCE = "hgsa"

CSV_COLUMNS = (
    "scenario",
    "algorithm",
    "runs",
    "failed",
    "best",
    "mean",
    "std",
    "median",
    "t_ave_s",
    "evaluations_mean",
    "success_rate",
    "p_reference_lower",
    "paper_best",
    "paper_t_ave_min",
)


COMPARISON_COLUMNS = (
    "scenario",
    "algorithm",  # the algorithm's or the planner's name, as in the store
    "kind",
    "runs",
    "failed",
    "success_rate",
    "length_ratio_median",
    "length_ratio_same_clearance_median",
    "d_min_median",
    "mean_clearance_median",
    "angle_over_length_median",
    "max_turn_deg_median",  # degrees, as `navopt plan` prints it
    "cusps_median",
    "query_s",
    "tuning_s",
)
QUERY_REPEATS = 5  # navigations timed per tuned field for an algorithm's query time


@dataclass(frozen=True)
class Report:
    out_dir: Path
    files: dict[str, Path]  # "table.md", "table.csv", "boxplot.png", ... → path
    summary: list[dict[str, Any]]  # the rows of table.csv
    comparison: list[dict[str, Any]]  # the rows of comparison.csv


# --------------------------------------------------------------------------------------------
# The table


def summarise(
    rows: Sequence[Mapping[str, Any]],
    *,
    scenarios: Sequence[str] | None = None,
    algorithms: Sequence[str] | None = None,
    reference: str = REFERENCE,
) -> list[dict[str, Any]]:
    """One summary per (scenario, algorithm), in the given (else first-seen) order; planner
    rows (kind "planner") have no fitness and are left out unless named in `algorithms`.

    `p_reference_lower` is the p-value of scipy's one-sided Mann–Whitney U test with H1: the
    `reference` algorithm's fitness is stochastically lower than this algorithm's (None for the
    reference itself, or when either side has no run)."""
    scenarios = list(scenarios or dict.fromkeys(r["scenario"] for r in rows))
    algorithms = list(
        algorithms
        or dict.fromkeys(r["algorithm"] for r in rows if r.get("kind", "algorithm") == "algorithm")
    )
    by_cell: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in rows:
        by_cell.setdefault((r["scenario"], r["algorithm"]), []).append(r)
    out = []
    for scenario in scenarios:
        ref_fit = fitness_of(by_cell.get((scenario, reference), []))
        for algo in algorithms:
            cell = by_cell.get((scenario, algo), [])
            ok = [r for r in cell if r["status"] == "ok"]
            fit = fitness_of(cell)
            p = None
            if algo != reference and len(ref_fit) and len(fit):
                p = float(mannwhitneyu(ref_fit, fit, alternative="less").pvalue)
            paper = PAPER_TABLE1.get(scenario, {}).get(algo)
            out.append(
                {
                    "scenario": scenario,
                    "algorithm": algo,
                    "runs": len(ok),
                    "failed": len(cell) - len(ok),
                    "best": float(fit.min()) if len(fit) else None,
                    "mean": float(fit.mean()) if len(fit) else None,
                    "std": float(fit.std(ddof=1)) if len(fit) > 1 else None,
                    "median": float(np.median(fit)) if len(fit) else None,
                    "t_ave_s": _mean(r["time_s"] for r in ok),
                    "evaluations_mean": _mean(r["evaluations"] for r in ok),
                    "success_rate": (
                        sum(1 for r in ok if r["reached"] and not r["collision"]) / len(ok)
                        if ok
                        else None
                    ),
                    "p_reference_lower": p,
                    "paper_best": paper[0] if paper else None,
                    "paper_t_ave_min": paper[1] if paper else None,
                }
            )
    return out


def side_by_side(
    rows: Sequence[Mapping[str, Any]],
    scenarios: Mapping[str, Scenario],
    kinds: Mapping[str, str],
    *,
    query_repeats: int = QUERY_REPEATS,
) -> list[dict[str, Any]]:
    """Algorithms and planners side by side: one row per scenario and name of `kinds` (name →
    "algorithm" or "planner"), with COMPARISON_COLUMNS.

    `rows` carry their parsed result (`with_result=True`). The success rate counts the ok runs
    that reached the goal collision-free; the path columns are medians over those successful
    runs only (None when there is none): the length ratios (to the visibility-graph optimum at
    clearance 0, and at the path's own clearance, see `length_ratio_at_equal_clearance`),
    d_min, mean clearance, angle over length, largest turn and cusps. `query_s` is the time of
    one query: a planner's median planning time, and for an algorithm the median of
    `query_repeats` navigations with its best run's tuned parameters, timed here (a measurement
    of this machine, not stored). `tuning_s` is an algorithm's mean tuning (run) time: the cost
    paid once before its queries."""
    out = []
    for scenario in scenarios:
        for name, kind in kinds.items():
            ok = ok_runs(rows, scenario, name)
            cell = [r for r in rows if r["scenario"] == scenario and r["algorithm"] == name]
            good = [r for r in ok if succeeded(r)]
            best = best_run(ok, kind)
            if kind == "planner":
                query = _median(r["time_s"] for r in ok)
            else:
                query = _query_time(scenarios[scenario], best, query_repeats) if best else None
            out.append(
                {
                    "scenario": scenario,
                    "algorithm": name,
                    "kind": kind,
                    "runs": len(ok),
                    "failed": len(cell) - len(ok),
                    "success_rate": len(good) / len(ok) if ok else None,
                    "length_ratio_median": _median(r["result"].get("length_ratio") for r in good),
                    "length_ratio_same_clearance_median": _median(
                        length_ratio_at_equal_clearance(r["result"]) for r in good
                    ),
                    **{
                        f"{m}_median": _median(r[f"metric_{m}"] for r in good)
                        for m in ("d_min", "mean_clearance", "angle_over_length")
                    },
                    "max_turn_deg_median": _degrees(_median(r["metric_max_turn"] for r in good)),
                    "cusps_median": _median(r["metric_cusps"] for r in good),
                    "query_s": query,
                    "tuning_s": _mean(r["time_s"] for r in ok) if kind == "algorithm" else None,
                }
            )
    return out


def _degrees(radians: float | None) -> float | None:
    return None if radians is None else math.degrees(radians)


def length_ratio_at_equal_clearance(result: Mapping[str, Any]) -> float | None:
    """A successful path's length over the optimum that keeps the path's own clearance
    (`navopt.geometry.optimum.against_optimum`). A path that touches an obstacle (d_min 0) keeps
    clearance 0, so
    its ratio at equal clearance is its ratio to the clearance-0 optimum."""
    ratio = result.get("length_ratio_same_clearance")
    if ratio is None and result["metrics"].get("d_min") == 0.0:
        return result.get("length_ratio")
    return ratio


def _query_time(scenario: Scenario, run: Mapping[str, Any], repeats: int) -> float:
    """Median wall time of one navigation with a run's tuned parameters (after one untimed call
    that loads the compiled kernel)."""
    params = FieldParams.from_dict(run["result"]["params"])
    navigate(scenario, params)
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        navigate(scenario, params)
        times.append(time.perf_counter() - started)
    return float(np.median(times))


def _mean(values) -> float | None:
    values = [float(v) for v in values]
    return float(np.mean(values)) if values else None


def _median(values) -> float | None:
    """The median of the values that exist (None and NaN are left out)."""
    values = [float(v) for v in values if v is not None and not math.isnan(v)]
    return float(np.median(values)) if values else None


def table_csv(summary: Sequence[Mapping[str, Any]], columns: Sequence[str] = CSV_COLUMNS) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in summary:
        writer.writerow({k: "" if row[k] is None else row[k] for k in columns})
    return buf.getvalue()


def _p(value) -> str:
    if value is None:
        return "–"
    return f"{value:.2e}" if value < 1e-3 else f"{value:.3f}"


def table_markdown(
    summary: Sequence[Mapping[str, Any]],
    study: Mapping[str, Any] | None = None,
    *,
    reference: str = REFERENCE,
    title: str = "Study report",
) -> str:
    ref = reference.upper()
    lines = [f"# {title}", ""]
    if study:
        stop = (
            f"best unchanged for {study['stall_generations']} generations, at most "
            f"{study['max_generations']} generations"
        )
        if study.get("max_evals"):
            stop += f" or {study['max_evals']} evaluations"
        names = ", ".join(s["name"] for s in study["scenarios"])
        planners = ", ".join(study.get("planners", {})) or "none"
        lines += [
            f"Scenarios {names}; algorithms {', '.join(study['algorithms']) or 'none'}; "
            f"planners {planners}; {study['runs']} runs each; navopt {study['navopt_version']}.",
            "",
        ]
        if not study["algorithms"]:
            return "\n".join([*lines, "No algorithms: no fitness table (Table 1).", ""])
        lines += [
            f"Algorithms' stop: {stop}. Options: "
            + "; ".join(
                f"{a}: {options_text(study['options'].get(a, {}))}" for a in study["algorithms"]
            )
            + ".",
            "",
        ]
    lines += [
        f"| Scenario | Algorithm | Runs | Failed | f* | Mean | Std | t_ave (s) | Evaluations "
        f"| Success | p ({ref} lower) | Paper f* | Paper t_ave (min) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in summary:
        lines.append(
            f"| {r['scenario']} | {r['algorithm']} | {r['runs']} | {r['failed']} "
            f"| {shown(r['best'], '.4f')} | {shown(r['mean'], '.4f')} | {shown(r['std'], '.4f')} "
            f"| {shown(r['t_ave_s'], '.3f')} | {shown(r['evaluations_mean'], '.0f')} "
            f"| {shown(r['success_rate'], '.0%')} | {_p(r['p_reference_lower'])} "
            f"| {shown(r['paper_best'], '.4f')} | {shown(r['paper_t_ave_min'], '.4f')} |"
        )
    lines += [
        "",
        "f*: the best fitness (eq. 12, lower is better) over the runs; Mean, Std (sample), over "
        "the runs; t_ave: mean wall time of one run, in seconds; Evaluations: mean number of "
        "fitness evaluations; Success: share of runs whose best path reached the goal without "
        "collision.",
        "",
        f"p ({ref} lower): one-sided Mann–Whitney U test (scipy.stats.mannwhitneyu, "
        f"alternative='less') of H1: {ref}'s fitness is stochastically lower than this "
        "algorithm's, per scenario.",
        "",
        PAPER_NOTE,
        "",
    ]
    return "\n".join(lines)


def comparison_markdown(
    comparison: Sequence[Mapping[str, Any]], study: Mapping[str, Any] | None = None
) -> str:
    """The side-by-side table of `side_by_side`, as a section of table.md."""
    lines = ["## Algorithms and planners side by side", ""]
    if study and study.get("planners"):
        lines += [
            "Planners: "
            + "; ".join(
                f"{name}: {options_text(spec['options'])}, "
                f"budget {describe_budget(spec['budget'])}, "
                f"clearance {spec['clearance']:g}{', simplified' if spec['simplify'] else ''}"
                for name, spec in study["planners"].items()
            )
            + ".",
            "",
        ]
    lines += [
        "| Scenario | Algorithm / planner | Kind | Runs | Failed | Success | Length ratio "
        "| Ratio at equal clearance | d_min | Mean clearance | Angle / length | Largest turn (°) "
        "| Cusps | Query (s) | Tuning (s) |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in comparison:
        lines.append(
            f"| {r['scenario']} | {r['algorithm']} | {r['kind']} | {r['runs']} | {r['failed']} "
            f"| {shown(r['success_rate'], '.0%')} | {shown(r['length_ratio_median'], '.3f')} "
            f"| {shown(r['length_ratio_same_clearance_median'], '.3f')} "
            f"| {shown(r['d_min_median'], '.3f')} | {shown(r['mean_clearance_median'], '.3f')} "
            f"| {shown(r['angle_over_length_median'], '.3f')} "
            f"| {shown(r['max_turn_deg_median'], '.1f')} "
            f"| {shown(r['cusps_median'], '.0f')} | {shown(r['query_s'], '.2e')} "
            f"| {shown(r['tuning_s'], '.3f')} |"
        )
    lines += [
        "",
        "Success: share of the stored runs whose path reached the goal collision-free. The "
        "path columns are medians over those successful runs (– when there is none): length "
        "over the visibility-graph optimum at clearance 0 (Length ratio) and at the path's own "
        "clearance (Ratio at equal clearance), the least distance to an obstacle (d_min), the "
        "mean clearance (a mean over the path's vertices: a planner's few vertices are not "
        "a field's equal steps, so this column compares planners with fields only roughly), "
        "the sum of turning angles over length (rad per unit), the largest turn "
        "(degrees) and the number of cusps. Query: the cost of one query, median wall time — for a "
        "planner its planning time, for an algorithm one navigation with its best run's tuned "
        f"parameters (timed by the report, {QUERY_REPEATS} repeats, on the machine that wrote "
        "it). Tuning: an algorithm's mean run time, paid once before any number of queries.",
        "",
    ]
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------


def write_report(
    store: str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    reference: str = REFERENCE,
    figures: bool = True,
    dpi: int = 110,
) -> Report:
    """Write table.md, table.csv, comparison.csv and (with `figures`) boxplot.png,
    convergence.png (both only for a study with algorithms), best_paths.png and overlay.png for
    the study in `store` under `out_dir` (created if missing)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with StudyStore.read(store) as db:
        study = db.study
        scenarios = db.scenarios()
        rows = db.rows(with_result=True)
    scenario_names = list(scenarios)
    algorithms = list(study["algorithms"])
    names = [*algorithms, *study["planners"]]
    summary = summarise(rows, scenarios=scenario_names, algorithms=algorithms, reference=reference)
    comparison = side_by_side(
        rows,
        scenarios,
        {name: "planner" if name in study["planners"] else "algorithm" for name in names},
    )
    files = {
        "table.md": out / "table.md",
        "table.csv": out / "table.csv",
        "comparison.csv": out / "comparison.csv",
    }
    write_text(
        files["table.md"],
        table_markdown(
            summary, study, reference=reference, title=f"Study report: {Path(store).name}"
        )
        + "\n"
        + comparison_markdown(comparison, study),
    )
    write_text(files["table.csv"], table_csv(summary))
    write_text(files["comparison.csv"], table_csv(comparison, COMPARISON_COLUMNS))
    if figures:
        makers = {
            "best_paths.png": lambda: best_paths_figure(rows, scenarios, names),
            "overlay.png": lambda: overlay_figure(rows, scenarios, names),
        }
        if algorithms:
            makers = {
                "boxplot.png": lambda: boxplot_figure(rows, scenario_names, algorithms),
                "convergence.png": lambda: study_convergence_figure(
                    rows, scenario_names, algorithms
                ),
                **makers,
            }
        for name, make in makers.items():
            files[name] = out / name
            save(make(), files[name], dpi=dpi)
    return Report(out_dir=out, files=files, summary=summary, comparison=comparison)
