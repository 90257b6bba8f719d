"""Anytime analysis of a study store: how good each algorithm's best-so-far fitness is after any
number of evaluations, not only when its run stopped (issue 20 §4, §5). Contracts:
docs/studies.md, "Anytime analysis".

    profiles = runtime_profile(load_rows("study.db", with_result=True))
    curves = ecdf(profiles, targets(profiles), evaluation_grid(profiles))
    cells = fixed_budget(profiles, (100, 1_000, 10_000))
    ranking = friedman(profiles, 1_000)

A run's record is its result's `history`: the best-so-far fitness (eq. 12) after every
generation. A generation's evaluations are known only at its end, so every improvement is dated
to the end of the generation that made it (at most one generation late), and nothing is known
before the first generation ends. `write_anytime(store, out_dir)` writes the figures, tables and
exports (`navopt anytime`).
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from scipy.stats import friedmanchisquare, rankdata, studentized_range

from navopt.files import atomic_dir, write_text
from navopt.params import PARAM_NAMES
from navopt.plot import plain, save, series_color, shown
from navopt.report import table_csv
from navopt.scenario import Scenario
from navopt.study.store import StudyError, StudyStore

BUDGETS = (100, 1_000, 10_000)
FITNESS = "fitness (eq. 12)"  # what a Profile's `best` measures, unless told otherwise
# Targets f_best + Δ·|f_best|: Δ from 1e-4 to 1, three per decade (13 targets per instance).
DELTAS = tuple(float(d) for d in np.logspace(-4, 0, 13))
ALPHA = 0.05  # significance level of the Nemenyi post-hoc test drawn in the CD figure


@dataclass(frozen=True, eq=False)  # arrays: compared by identity
class Profile:
    """One run's best-so-far fitness as a step function of evaluations: `best[i]` holds from
    `evaluations[i]` evaluations until the next record; inf where nothing feasible was known."""

    scenario: str
    algorithm: str
    run: int
    seed: int
    evaluations: np.ndarray  # int, non-decreasing
    best: np.ndarray  # non-increasing
    params: tuple[float, ...]  # the run's final parameters (PARAM_NAMES order)

    @classmethod
    def of(cls, row: Mapping[str, Any], points: Iterable, record: str) -> Profile:
        """The profile of a stored run (`row`) from its `record` (the name its errors give):
        `points` yields (evaluations, value) pairs, read here, the best so far their running
        minimum; StudyError if the record or the run's params cannot be read."""
        try:
            pairs = [(int(e), float(v)) for e, v in points]
            return cls(
                scenario=row["scenario"],
                algorithm=row["algorithm"],
                run=int(row["run"]),
                seed=int(row["seed"]),
                evaluations=np.array([e for e, _ in pairs], dtype=np.int64),
                best=np.minimum.accumulate(np.array([v for _, v in pairs], dtype=float)),
                params=tuple(float(row["result"]["params"][n]) for n in PARAM_NAMES),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise StudyError(
                f"run {row['scenario']}/{row['algorithm']}/{row['run']}: its result's {record} "
                f"or params cannot be read ({type(exc).__name__}: {exc})"
            ) from None

    @property
    def length(self) -> int:
        """Evaluations the run used."""
        return int(self.evaluations[-1])

    def at(self, budgets) -> np.ndarray:
        """The best so far after each of `budgets` evaluations; NaN before the run's first
        generation ended. A run that stopped earlier (its stop rule, or `default`'s one
        evaluation) keeps its final best at every larger budget: its answer stands, as in a
        fixed-budget comparison of anytime algorithms."""
        budgets = np.asarray(budgets, dtype=float)
        at = np.searchsorted(self.evaluations, budgets, side="right") - 1
        return np.where(at >= 0, self.best[np.clip(at, 0, None)], np.nan)

    def hitting_times(self, targets) -> np.ndarray:
        """The evaluations after which the best so far first reached (≤) each target; inf for a
        target never reached."""
        first = np.searchsorted(-self.best, -np.asarray(targets, dtype=float), side="left")
        hit = self.evaluations[np.minimum(first, len(self.best) - 1)].astype(float)
        return np.where(first < len(self.best), hit, np.inf)


def runtime_profile(rows: Iterable[Mapping[str, Any]]) -> list[Profile]:
    """The `Profile` of every run in `rows` (`load_rows(store, with_result=True)`) that has a
    history: planner runs, failed runs, runs without a history and multi-objective runs (in a
    `navopt bench` store; their history is of length) are left out."""
    out = []
    for row in rows:
        result = row.get("result") or {}
        history = result.get("history") or []
        if row.get("kind", "algorithm") != "algorithm" or row["status"] != "ok" or not history:
            continue
        if result.get("multi_objective"):  # its history is of length, not eq. 12 (navopt bench)
            continue
        points = ((h["evaluations"], _real(h["best"])) for h in history)
        out.append(Profile.of(row, points, "history"))
    return out


def _real(value) -> float:
    """A history's best as a float: null (nothing feasible yet) and NaN become inf."""
    value = math.inf if value is None else float(value)
    return math.inf if math.isnan(value) else value


def _names(profiles: Sequence[Profile], attribute: str) -> list[str]:
    return list(dict.fromkeys(getattr(p, attribute) for p in profiles))


# --------------------------------------------------------------------------------------------
# Fixed targets: ECDFs


def best_known(profiles: Sequence[Profile]) -> dict[str, float]:
    """Each scenario's best known fitness: the least best-so-far over its stored runs."""
    out: dict[str, float] = {}
    for p in profiles:
        out[p.scenario] = min(out.get(p.scenario, math.inf), float(p.best[-1]))
    return out


def targets(
    profiles: Sequence[Profile],
    *,
    f_best: Mapping[str, float] | None = None,
    deltas: Sequence[float] = DELTAS,
) -> dict[str, np.ndarray]:
    """Per scenario the targets f_best + Δ·|f_best| for Δ in `deltas`; f_best is `best_known`
    unless given. A scenario with no finite f_best (nothing feasible in any run) gets none."""
    known = {**best_known(profiles), **(f_best or {})}
    deltas = np.asarray(deltas, dtype=float)
    return {s: f + deltas * abs(f) for s, f in known.items() if math.isfinite(f)}


def evaluation_grid(profiles: Sequence[Profile]) -> np.ndarray:
    """Every evaluation count at which some run has a record: where an ECDF can change."""
    return np.unique(np.concatenate([p.evaluations for p in profiles])).astype(float)


def ecdf(
    profiles: Sequence[Profile],
    targets: Mapping[str, Sequence[float]],
    grid: Sequence[float],
    *,
    per_instance: bool = False,
) -> dict[Any, np.ndarray]:
    """The fraction of (run, target) pairs whose target the run had reached after each
    evaluation count of `grid`: pooled over the scenarios per algorithm (keys: algorithm), or
    per scenario and algorithm (`per_instance`, keys: (scenario, algorithm)). Runs of
    scenarios without targets are left out."""
    hits: dict[Any, list[np.ndarray]] = {}
    for p in profiles:
        if p.scenario not in targets:
            continue
        key = (p.scenario, p.algorithm) if per_instance else p.algorithm
        hits.setdefault(key, []).append(p.hitting_times(targets[p.scenario]))
    grid = np.asarray(grid, dtype=float)
    out = {}
    for key, times in hits.items():
        pooled = np.sort(np.concatenate(times))
        out[key] = np.searchsorted(pooled, grid, side="right") / len(pooled)
    return out


# --------------------------------------------------------------------------------------------
# Fixed budgets


FIXED_BUDGET_COLUMNS = (
    "scenario",
    "algorithm",
    "budget",
    "runs",
    "reached",
    "median",
    "q25",
    "q75",
)


def fixed_budget(profiles: Sequence[Profile], budgets: Sequence[int] = BUDGETS) -> list[dict]:
    """Per scenario, algorithm and budget the best so far after that many evaluations: median
    and quartiles over the runs that got that far (`reached` of `runs`; None where none did)."""
    cells: dict[tuple[str, str], list[Profile]] = {}
    for p in profiles:
        cells.setdefault((p.scenario, p.algorithm), []).append(p)
    out = []
    for (scenario, algorithm), runs in cells.items():
        values = np.array([p.at(budgets) for p in runs])  # runs × budgets
        for k, budget in enumerate(budgets):
            got = values[:, k][~np.isnan(values[:, k])]
            quartiles = np.percentile(got, [50, 25, 75]) if len(got) else (None,) * 3
            out.append(
                {
                    "scenario": scenario,
                    "algorithm": algorithm,
                    "budget": int(budget),
                    "runs": len(runs),
                    "reached": len(got),
                    **dict(zip(("median", "q25", "q75"), _floats(quartiles), strict=True)),
                }
            )
    return out


def _floats(values) -> list[float | None]:
    return [None if v is None else float(v) for v in values]


def fixed_budget_csv(cells: Sequence[Mapping[str, Any]]) -> str:
    return table_csv(cells, FIXED_BUDGET_COLUMNS)


def fixed_budget_markdown(cells: Sequence[Mapping[str, Any]], budgets: Sequence[int]) -> str:
    """One row per scenario and algorithm, one column per budget: `median [q25, q75] n/N`."""
    by_cell: dict[tuple[str, str], dict[int, Mapping[str, Any]]] = {}
    for c in cells:
        by_cell.setdefault((c["scenario"], c["algorithm"]), {})[c["budget"]] = c
    lines = [
        "| Scenario | Algorithm | " + " | ".join(f"{b:,} evaluations" for b in budgets) + " |",
        "|---|---|" + "---:|" * len(budgets),
    ]
    for (scenario, algorithm), row in by_cell.items():
        shown_cells = []
        for b in budgets:
            c = row[b]
            if c["median"] is None:
                shown_cells.append(f"– 0/{c['runs']}")
            else:
                shown_cells.append(
                    f"{c['median']:.4f} [{c['q25']:.4f}, {c['q75']:.4f}] {c['reached']}/{c['runs']}"
                )
        lines.append(f"| {scenario} | {algorithm} | " + " | ".join(shown_cells) + " |")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# Across instances: Friedman test, average ranks, Nemenyi post-hoc


@dataclass(frozen=True)
class Ranking:
    """The algorithms ranked per scenario by their median best so far after `budget`
    evaluations (1 = least), over the scenarios where every algorithm has a run that got that
    far; an algorithm none of whose runs got that far is left out, and `note` names it.
    `statistic`/`p_value` are scipy's Friedman test; `pairwise` the Nemenyi p-values
    (scikit-posthocs, a DataFrame) and `critical_difference` the least difference of average
    ranks it calls significant at ALPHA. Without a test they are None and `note` says why."""

    budget: int
    scenarios: tuple[str, ...]
    algorithms: tuple[str, ...]
    average_ranks: dict[str, float] = field(default_factory=dict)
    statistic: float | None = None
    p_value: float | None = None
    pairwise: Any = None
    critical_difference: float | None = None
    note: str = ""

    @property
    def tested(self) -> bool:
        return self.p_value is not None

    def ranks_text(self) -> str:
        """The average ranks, best first: `hgsa 1.33, ga 1.67, sa 3.00`."""
        ordered = sorted(self.average_ranks.items(), key=lambda kv: kv[1])
        return ", ".join(f"{a} {v:.2f}" for a, v in ordered)


def friedman(profiles: Sequence[Profile], budget: int, *, alpha: float = ALPHA) -> Ranking:
    """Rank the algorithms across scenarios at `budget` evaluations (see `Ranking`)."""
    medians = {
        (c["scenario"], c["algorithm"]): c["median"]
        for c in fixed_budget(profiles, (budget,))
        if c["median"] is not None
    }
    reached = {a for _, a in medians}
    algorithms = tuple(a for a in _names(profiles, "algorithm") if a in reached)
    short = [a for a in _names(profiles, "algorithm") if a not in reached]
    scenarios = tuple(
        s for s in _names(profiles, "scenario") if all((s, a) in medians for a in algorithms)
    )
    base = {"budget": int(budget), "scenarios": scenarios, "algorithms": algorithms}
    if short:  # e.g. `default`, one evaluation: it would leave no scenario to rank on
        base["note"] = f"left out at {budget:,} evaluations (no run got that far): " + ", ".join(
            short
        )
    if len(algorithms) < 2 or len(scenarios) < 2:
        return Ranking(
            **{
                **base,
                "note": (
                    f"no test at {budget:,} evaluations: it needs at least 2 algorithms and 2 "
                    f"scenarios where every algorithm has a run that got that far; "
                    f"{len(algorithms)} algorithm(s), {len(scenarios)} such scenario(s)"
                    + (f" ({base['note']})" if short else "")
                ),
            }
        )
    table = np.array([[medians[(s, a)] for a in algorithms] for s in scenarios])
    ranks = dict(zip(algorithms, rankdata(table, axis=1).mean(axis=0).tolist(), strict=True))
    if len(algorithms) < 3:
        return Ranking(
            **base,
            average_ranks=ranks,
            note="no Friedman test: scipy's needs at least 3 algorithms; average ranks only",
        )
    if (rankdata(table, axis=1) == (len(algorithms) + 1) / 2).all():
        return Ranking(
            **base, average_ranks=ranks, note="no test: every scenario ties all the algorithms"
        )
    import pandas as pd
    import scikit_posthocs as sp

    statistic, p_value = friedmanchisquare(*table.T)
    pairwise = sp.posthoc_nemenyi_friedman(pd.DataFrame(table, columns=list(algorithms)))
    k, n = len(algorithms), len(scenarios)
    cd = (
        studentized_range.ppf(1 - alpha, k, np.inf)
        / math.sqrt(2)
        * math.sqrt(k * (k + 1) / (6 * n))
    )
    return Ranking(
        **base,
        average_ranks=ranks,
        statistic=float(statistic),
        p_value=float(p_value),
        pairwise=pairwise,
        critical_difference=float(cd),
    )


def ranking_markdown(rankings: Sequence[Ranking]) -> str:
    lines = [
        "| Budget | Scenarios | Friedman χ² | p | Average rank (1 = best) |",
        "|---:|---:|---:|---:|---|",
    ]
    for r in rankings:
        lines.append(
            f"| {r.budget:,} | {len(r.scenarios)} | {shown(r.statistic, '.3f')} "
            f"| {shown(r.p_value, '.3g')} | {r.ranks_text() or '–'} |"
        )
    notes = [f"- {r.note}" for r in rankings if r.note]
    return "\n".join([*lines, "", *notes, ""] if notes else [*lines, ""])


# --------------------------------------------------------------------------------------------
# Figures


def ecdf_figure(
    profiles: Sequence[Profile],
    targets: Mapping[str, Sequence[float]],
    *,
    deltas: Sequence[float] = DELTAS,
    measure: str = FITNESS,
) -> Figure:
    """The ECDF of (run, target) pairs reached against evaluations (log scale), one line per
    algorithm: pooled over the scenarios in the first panel, then one panel per scenario;
    `measure` names what the profiles' `best` is."""
    grid = evaluation_grid(profiles)
    algorithms = _names(profiles, "algorithm")
    scenarios = [s for s in _names(profiles, "scenario") if s in targets]
    pooled = ecdf(profiles, targets, grid)
    single = ecdf(profiles, targets, grid, per_instance=True)
    panels = [("all scenarios pooled", pooled)] + [
        (plain(s), {a: single[(s, a)] for a in algorithms if (s, a) in single}) for s in scenarios
    ]
    cols = min(len(panels), 3)
    n_rows = math.ceil(len(panels) / cols)
    fig = Figure(figsize=(5.0 * cols, 3.9 * n_rows + 0.9), layout="constrained")
    axes = fig.subplots(n_rows, cols, squeeze=False).ravel()
    for ax in axes[len(panels) :]:
        ax.set_visible(False)
    runs = {
        a: sum(1 for p in profiles if p.algorithm == a and p.scenario in targets)
        for a in algorithms
    }
    for panel, (ax, (title, curves)) in enumerate(zip(axes, panels, strict=False)):
        for k, algorithm in enumerate(algorithms):
            if algorithm in curves:
                ax.plot(
                    grid,
                    curves[algorithm],
                    drawstyle="steps-post",
                    color=series_color(k),
                    linewidth=1.6,
                    label=f"{plain(algorithm)} ({runs[algorithm]} runs)"
                    if panel == 0
                    else plain(algorithm),
                    gid="ecdf",
                )
        ax.set_xscale("log")
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("evaluations (log scale)")
        ax.set_ylabel("fraction of (run, target) pairs reached")
        ax.grid(True, alpha=0.3)
        ax.set_title(title)
        ax.legend(fontsize=8.5, loc="upper left")
    fig.suptitle(
        f"Runs reaching fixed targets: {len(deltas)} targets per scenario, "
        f"f_best + Δ·|f_best| for Δ log-spaced from {min(deltas):g} to {max(deltas):g};\n"
        f"f_best = the least {measure} any stored run found on that scenario; "
        "an improvement counts at the end of its generation"
    )
    return fig


def cd_figure(ranking: Ranking) -> Figure:
    """The critical-difference diagram of a tested `Ranking` (scikit-posthocs): the average
    ranks on an axis from 1 to the number of algorithms, the names beside them."""
    import scikit_posthocs as sp

    k = len(ranking.algorithms)
    fig = Figure(figsize=(9.0, 2.6 + 0.4 * k), layout="constrained")
    ax = fig.add_subplot()
    sp.critical_difference_diagram(  # the names as typed: a plugin's may hold a $
        {plain(a): rank for a, rank in ranking.average_ranks.items()},
        ranking.pairwise.rename(index=plain, columns=plain),
        alpha=ALPHA,
        cd=ranking.critical_difference,
        ax=ax,
        label_fmt_left="{label} ({rank:.2f})",
        label_fmt_right="({rank:.2f}) {label}",
        color_palette={plain(a): series_color(j) for j, a in enumerate(ranking.algorithms)},
    )
    margin = 0.3 * (k + 1)  # room for the names beside the axis
    ax.set_xlim(1 - margin, k + margin)
    ax.set_xticks(range(1, k + 1))
    fig.suptitle(
        f"Average rank after {ranking.budget:,} evaluations over {len(ranking.scenarios)} "
        "scenarios (1 = least median best-so-far fitness)\n"
        f"Friedman χ² = {ranking.statistic:.3f}, p = {ranking.p_value:.3g}. A black bar joins "
        f"algorithms the Nemenyi test does not separate at α = {ALPHA:g};\n"
        "CD: the least difference of average ranks it calls significant",
        fontsize=10,
    )
    return fig


# --------------------------------------------------------------------------------------------
# Exports


TIDY_COLUMNS = ("scenario", "algorithm", "run", "seed", "evaluations", "best")


def tidy_csv(profiles: Sequence[Profile]) -> str:
    """One line per run and record: the best so far after `evaluations` (empty: nothing
    feasible yet)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(TIDY_COLUMNS)
    for p in profiles:
        for e, b in zip(p.evaluations, p.best, strict=True):
            writer.writerow(
                [
                    p.scenario,
                    p.algorithm,
                    p.run,
                    p.seed,
                    int(e),
                    repr(float(b)) if math.isfinite(b) else "",
                ]
            )
    return buf.getvalue()


def replayed(profile: Profile) -> list[float]:
    """The value of each of a run's evaluations as the IOHprofiler export replays them: each
    record's best at its evaluation count, the best so far in between. Evaluations before the
    first finite record get that record's value (the format logs evaluation 1, and navopt
    knows nothing earlier than the first generation's end)."""
    finite = np.isfinite(profile.best)
    first = float(profile.best[finite][0])
    values = np.full(profile.length, first)
    for e, b in zip(profile.evaluations, profile.best, strict=True):
        if math.isfinite(b):
            values[max(int(e), 1) - 1 :] = b
    return values.tolist()


def export_ioh(
    profiles: Sequence[Profile],
    scenarios: Mapping[str, Scenario],
    out_dir: str | os.PathLike,
    *,
    study_name: str = "navopt study",
) -> list[Path]:
    """Write the runs in IOHprofiler's format (the `ioh` package's Analyzer logger) under
    `out_dir`: one folder per algorithm, one function per scenario (named `navopt_<scenario>`,
    dimension 7, instance 1), one run per stored run, replayed evaluation by evaluation
    (`replayed`). The parameters are scaled to [0, 1] in the scenario's bounds (ioh's wrapped
    problems take one bound for every variable); every replayed evaluation is logged at the
    run's final parameters, the only position the store keeps. Runs with no finite record are
    left out. Returns the algorithm folders."""
    import ioh

    out_dir = Path(out_dir)
    replay: list[float] = []
    problems = {}
    for name in _names(profiles, "scenario"):
        problems[name] = ioh.wrap_problem(
            lambda _x: replay.pop(),
            name=f"navopt_{name}",
            dimension=len(scenarios[name].lower),
            lb=0.0,
            ub=1.0,
            optimization_type=ioh.OptimizationType.MIN,
        )
    folders = []
    for algorithm in _names(profiles, "algorithm"):
        logger = ioh.logger.Analyzer(
            root=str(out_dir),
            folder_name=algorithm,
            algorithm_name=algorithm,
            algorithm_info=f"{study_name}: replayed from its stored per-generation history",
        )
        for name, problem in problems.items():
            runs = [
                p
                for p in profiles
                if p.algorithm == algorithm and p.scenario == name and np.isfinite(p.best).any()
            ]
            if not runs:
                continue
            scenario = scenarios[name]
            problem.attach_logger(logger)
            for p in runs:
                x = (
                    (np.asarray(p.params) - scenario.lower) / (scenario.upper - scenario.lower)
                ).tolist()
                replay[:] = replayed(p)[::-1]
                for _ in range(p.length):
                    problem(x)
                problem.reset()
            problem.detach_logger()
        logger.close()
        folders.append(out_dir / algorithm)
    return folders


# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AnytimeReport:
    out_dir: Path
    files: dict[str, Path]  # "ecdf.png", "fixed_budget.md", ... → path
    profiles: list[Profile]
    cells: list[dict[str, Any]]  # the rows of fixed_budget.csv
    rankings: list[Ranking]  # one per budget


def write_anytime(
    store: str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    budgets: Sequence[int] = BUDGETS,
    ioh: bool = False,
    dpi: int = 110,
) -> AnytimeReport:
    """Write ecdf.png, cd.png (when a Friedman test could be made at some budget: the largest
    such budget), fixed_budget.md, fixed_budget.csv, anytime.csv and (with `ioh`) the
    IOHprofiler folder ioh/ for the study in `store` under `out_dir` (created if missing).
    Raises StudyError for a store without a run to analyse."""
    with StudyStore.read(store) as db:
        study = db.study
        scenarios = db.scenarios()
        rows = db.rows(with_result=True)
    try:
        found = runtime_profile(rows)
    except StudyError as exc:
        raise StudyError(f"{store}: {exc}") from None
    if not found:
        raise StudyError(
            f"{store}: no run to analyse (none of its single-objective algorithm runs is stored "
            "ok with a convergence history)"
        )
    profiles = in_study_order(found, [*scenarios, *study["algorithms"]])
    return write_profiles(
        Path(store).name, profiles, rows, scenarios, out_dir, budgets=budgets, ioh=ioh, dpi=dpi
    )


def in_study_order(profiles: Iterable[Profile], names: Sequence[str]) -> list[Profile]:
    """`profiles` in the study's order of scenarios and algorithms (`names`), as reports keep it."""
    order = {name: k for k, name in enumerate(names)}
    return sorted(
        profiles, key=lambda p: (order.get(p.scenario, 0), order.get(p.algorithm, 0), p.run)
    )


def write_profiles(
    title: str,
    profiles: Sequence[Profile],
    rows: Sequence[Mapping[str, Any]],
    scenarios: Mapping[str, Scenario],
    out_dir: str | os.PathLike,
    *,
    budgets: Sequence[int] = BUDGETS,
    ioh: bool = False,
    dpi: int = 110,
    measure: str = FITNESS,
) -> AnytimeReport:
    """`write_anytime`'s files for `profiles` (not empty) of the stored `rows`, whose `best`
    is `measure` (lower is better)."""
    budgets = sorted(set(budgets))
    known = best_known(profiles)
    goals = targets(profiles, f_best=known)
    cells = fixed_budget(profiles, budgets)
    rankings = [friedman(profiles, b) for b in budgets]
    tested = [r for r in rankings if r.tested]
    figures = {"ecdf.png": ecdf_figure(profiles, goals, measure=measure)}
    if tested:
        figures["cd.png"] = cd_figure(tested[-1])

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {}
    if ioh:  # first: when the step most likely to fail fails, no other file is written
        files["ioh"] = out / "ioh"
        with atomic_dir(files["ioh"]) as tmp:
            export_ioh(profiles, scenarios, tmp, study_name=title)
    texts = {
        "fixed_budget.md": anytime_markdown(
            title, profiles, rows, known, goals, cells, rankings, budgets, measure=measure
        ),
        "fixed_budget.csv": fixed_budget_csv(cells),
        "anytime.csv": tidy_csv(profiles),
    }
    for name, text in texts.items():
        files[name] = out / name
        write_text(files[name], text)
    for name, fig in figures.items():
        files[name] = out / name
        save(fig, files[name], dpi=dpi)
    if not tested:  # a cd.png of an earlier analysis would be read as this one's
        (out / "cd.png").unlink(missing_ok=True)
    return AnytimeReport(out, files, profiles, cells, rankings)


def anytime_markdown(
    title: str,
    profiles: Sequence[Profile],
    rows: Sequence[Mapping[str, Any]],
    known: Mapping[str, float],
    goals: Mapping[str, np.ndarray],
    cells: Sequence[Mapping[str, Any]],
    rankings: Sequence[Ranking],
    budgets: Sequence[int],
    measure: str = FITNESS,
) -> str:
    """fixed_budget.md: what was analysed, the fixed-budget table, the across-scenario ranks."""
    tested = [r for r in rankings if r.tested]
    lines = [
        f"# Anytime analysis: {title}",
        "",
        f"Scenarios {', '.join(_names(profiles, 'scenario'))}; algorithms "
        f"{', '.join(_names(profiles, 'algorithm'))}; {len(profiles)} runs with a convergence "
        f"history of {len(rows)} stored (planner runs, failed runs and runs without a history "
        "are left out).",
        "",
    ]
    lines += [
        "## Best so far at fixed budgets",
        "",
        fixed_budget_markdown(cells, budgets),
        f"Each cell: the median [first, third quartile] of the best-so-far {measure} (lower "
        "is better) after that many evaluations, over the runs that got that far (n of "
        "N runs); – where none did. A run that stopped earlier (its stop rule, or `default`'s "
        "one evaluation) keeps its final best at every larger budget; a run is not counted at "
        "a budget before its first generation ended. An improvement counts at the end of the "
        "generation that made it.",
        "",
        "## Across scenarios",
        "",
        ranking_markdown(rankings),
        "Per budget, the algorithms are ranked on each scenario by their median above (1 = "
        "least; ties share the average rank), over the scenarios where every algorithm has a "
        "run that got that far; Friedman: scipy.stats.friedmanchisquare over those scenarios.",
        "",
    ]
    if tested:
        r = tested[-1]
        lines += [
            f"cd.png: the critical-difference diagram at {r.budget:,} evaluations (Nemenyi "
            f"post-hoc test, scikit-posthocs, α = {ALPHA:g}; critical difference "
            f"{r.critical_difference:.3f}).",
            "",
        ]
    else:
        lines += ["No budget allowed a Friedman test, so there is no cd.png.", ""]
    lines += [
        "## Targets of ecdf.png",
        "",
        f"Per scenario f_best + Δ·|f_best| for {len(DELTAS)} values of Δ log-spaced from "
        f"{DELTAS[0]:g} to {DELTAS[-1]:g}; f_best is the least {measure} any stored run found.",
        "",
        "| Scenario | f_best | Targets |",
        "|---|---:|---|",
    ]
    lines += [f"| {s} | {known[s]:.6g} | {t[0]:.6g} … {t[-1]:.6g} |" for s, t in goals.items()]
    return "\n".join(lines) + "\n"
