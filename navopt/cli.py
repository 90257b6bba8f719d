"""The `navopt` command line (Typer). Contracts: docs/cli.md.

Exit status: 0 success; 2 bad input (a scenario or result file, an option, an unknown or broken
algorithm) with one line on stderr naming the file or option; 1 an unexpected internal error.
Progress goes to stderr, summaries and `--json` documents to stdout.
"""

from __future__ import annotations

import json
import math
import os
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from functools import partial
from pathlib import Path
from typing import Annotated, Any

import typer

from navopt import limits
from navopt.algorithms.termination import MAX_GENERATIONS, STALL_GENERATIONS, StopRule
from navopt.files import json_line
from navopt.options import MAX_POPULATION, options_text
from navopt.terminal import printable

app = typer.Typer(
    help="Vector-field robot navigation tuned by GA, SA, HGSA and NSGA-II (Zou & Zhu).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=True,
    rich_markup_mode=None,  # plain help: rich's panels show every flag as taking a <bool>
    context_settings={"max_content_width": 120},  # room for each command's first line
)

# Sizes an option controls, refused above these before any work (docs/cli.md, "Limits").
MAX_RUNS = 10_000  # study: runs per scenario and algorithm
MAX_SEEDS = 1_000  # pareto --seeds
MAX_WORKERS = 256  # study --workers: local processes
MAX_GENERATIONS_LIMIT = 100_000  # --max-generations and --stall: a history entry per generation
MAX_ITERATIONS = 1_000_000  # --budget N: a planner's tree or roadmap grows with its iterations
# --seed: results and tuned fields record it, and navopt reads integers of at most 20 digits
# (navopt.limits.INT_DIGITS), so a seed of 30 digits made a file `navopt plot` refused.
MAX_SEED = 2**64 - 1
FRONT_FILES = ("front.json", "front.png")  # what pareto writes in --out
# What a study's report writes in --out (navopt.report.write_report).
REPORT_FILES = (
    "table.md",
    "table.csv",
    "comparison.csv",
    "boxplot.png",
    "convergence.png",
    "best_paths.png",
    "overlay.png",
)


class UsageProblem(ValueError):
    """Bad input found by the CLI itself (an option value, a result file)."""


def _user_error_types() -> tuple[type[BaseException], ...]:
    """The error types that mean bad input. Never raises: the error handler asks for them, and a
    broken install (a module that fails to import) must still end in one line, not a traceback."""
    try:
        from navopt.importers import MapError
        from navopt.models import ModelError
        from navopt.planners import PlannerError
        from navopt.registry import PluginError
        from navopt.scenario import ScenarioError
        from navopt.solver import ResultError
        from navopt.study import StudyError
    except Exception:
        return (UsageProblem,)
    return (
        ScenarioError,
        PluginError,
        PlannerError,
        ResultError,
        StudyError,
        MapError,
        ModelError,
        UsageProblem,
    )


@contextmanager
def _one_line_warnings() -> Iterator[None]:
    """navopt's own warnings as one line on stderr in its words, at once; others (numpy's,
    a library's) as one line each after the command succeeds, and not at all before an error
    line, which is then the one line that matters."""
    from navopt.registry import ShadowedPluginWarning

    others: dict[str, None] = {}

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, ShadowedPluginWarning):
            typer.echo(f"warning: {printable(message)}", err=True)
        else:
            others[f"warning: {category.__name__}: {printable(message)}"] = None

    with warnings.catch_warnings():
        warnings.showwarning = show
        succeeded = False
        try:
            yield
            succeeded = True
        except typer.Exit as stop:
            succeeded = stop.exit_code == 0
            raise
        finally:
            if succeeded:
                for text in others:
                    typer.echo(text, err=True)


@contextmanager
def _reported() -> Iterator[None]:
    """Turn bad input into one line and exit 2, anything unexpected into one line and exit 1."""
    try:
        with _one_line_warnings():
            yield
    except typer.Exit:
        raise
    except UsageProblem as exc:  # the CLI's own: no need to load every module's error type
        typer.echo(f"error: {_said(exc)}", err=True)
        raise typer.Exit(2) from None
    except _user_error_types() as exc:
        typer.echo(f"error: {_said(exc)}", err=True)
        raise typer.Exit(2) from None
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        raise typer.Exit(130) from None
    except BrokenPipeError:  # the reader went away (`navopt algos | head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        raise typer.Exit(141) from None
    except Exception as exc:
        if os.environ.get("NAVOPT_DEBUG"):
            raise
        typer.echo(
            f"internal error: {type(exc).__name__}: {_said(exc)} "
            "(set NAVOPT_DEBUG=1 for a traceback)",
            err=True,
        )
        raise typer.Exit(1) from None


def _said(exc: BaseException) -> str:
    """An exception's message on one line (control characters escaped: a name or a path from a
    file cannot break the line or recolour the terminal), or a word that it cannot be printed."""
    try:
        return printable(exc)
    except Exception:
        return "(its message cannot be printed)"


def _complete_algorithm(incomplete: str) -> list[str]:
    from navopt.registry import find_plugins

    return [name for name in find_plugins() if name.startswith(incomplete)]


def _complete_planner(incomplete: str) -> list[str]:
    from navopt.registry import PLANNERS, find_plugins

    return [name for name in find_plugins(PLANNERS) if name.startswith(incomplete)]


def _parse_options(pairs: list[str] | None) -> dict[str, Any]:
    """`key=value` pairs; values are read as JSON (numbers, true/false, null) or else strings."""
    options: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, raw = pair.partition("=")
        if not sep or not key.strip():
            raise UsageProblem(f"--option {limits.shown(pair)}: expected key=value")
        if key.strip() in options:  # the last would win without a word
            raise UsageProblem(f"--option {limits.shown(key.strip())}: given twice")
        try:
            options[key.strip()] = json.loads(raw)
        except json.JSONDecodeError:
            options[key.strip()] = raw
        except (ValueError, RecursionError):  # an integer past 4,300 digits, nesting past the stack
            raise UsageProblem(f"--option {key.strip()}: a value navopt cannot read") from None
    return options


def _output_file(path: Path | None, option: str, figure: bool = False) -> None:
    """Refuse an output file before any work is done, rather than fail after it: one that is
    not a regular file, device or FIFO, or lies in a directory that cannot be written."""
    if path is None:
        return
    from navopt.files import OutputError, check_output

    if path.is_dir():
        raise UsageProblem(f"{option} {path}: is a directory")
    try:
        check_output(path)
    except OutputError as exc:
        raise UsageProblem(f"{option} {exc}") from None
    if figure:
        from navopt.plot import figure_format

        try:
            figure_format(path)
        except ValueError as exc:
            raise UsageProblem(f"{option} {exc}") from None


def _output_dir(path: Path, option: str) -> None:
    """Refuse an output directory that cannot be one, or cannot be written in, before any
    work is done."""
    from navopt.files import OutputError, check_output_dir

    if path.exists() and not path.is_dir():
        raise UsageProblem(f"{option} {path}: exists and is not a directory")
    try:
        check_output_dir(path)
    except OutputError as exc:
        raise UsageProblem(f"{option} {exc}") from None


@contextmanager
def _writing(option: str) -> Iterator[None]:
    """An output found unwritable only when it is written (a FIFO nobody reads any more) is
    bad input naming its option, like the checks made before the work."""
    from navopt.files import OutputError

    try:
        yield
    except OutputError as exc:
        raise UsageProblem(f"{option} {exc}") from None


def _not_inputs(inputs: list[tuple[str, Path | None]], outputs: list[tuple[str, Path | None]]):
    """Refuse an input that cannot be read (missing, unreadable, not a regular file), and an
    output that is one of the command's inputs or another of its outputs (by resolved path, or
    as the same file through another name): writing it would destroy what the command reads,
    or what it wrote a moment before. Commands call this before they load their modules."""
    given_inputs = [(name, path) for name, path in inputs if path is not None]
    given_outputs = [(name, path) for name, path in outputs if path is not None]
    for _, path in given_inputs:
        limits.readable(path, UsageProblem)
    _not_overwritten(given_inputs, given_outputs)


def _not_overwritten(inputs: list[tuple[str, Path]], outputs: list[tuple[str, Path]]):
    """`_not_inputs`' second half: no output is an input or an earlier output."""
    for index, (option, out) in enumerate(outputs):
        for name, other in inputs + outputs[:index]:
            if _same_file(out, other):
                raise UsageProblem(f"{option} {out}: is {name} {other}; refusing to overwrite it")


def _same_file(a: Path, b: Path) -> bool:
    if Path(a).resolve() == Path(b).resolve():
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one does not exist (yet)
        return False


def _in_dir(folder: Path, names: tuple[str, ...], option: str) -> list[tuple[str, Path]]:
    """The files a command writes in `folder`, as outputs for `_not_inputs`."""
    return [(option, folder / name) for name in names]


def _at_most(value: int | None, limit: int, option: str) -> None:
    """Refuse a size above navopt's limit for it, before it costs time or memory."""
    if value is not None and value > limit:
        raise UsageProblem(f"{option} {value}: at most {limit} (navopt's limit, docs/cli.md)")


def _budget(text: str | None):
    """A planner's `--budget` (default: 2,000 iterations doubled until a path, up to the
    planner's cap), within navopt's limit."""
    from navopt.planners import Budget, PlannerError

    try:
        chosen = Budget.default() if text is None else Budget.parse(text)
    except PlannerError as exc:
        raise UsageProblem(f"--budget {exc}") from None
    _at_most(chosen.iterations, MAX_ITERATIONS, "--budget")
    return chosen


def _seed(value: int, option: str = "--seed") -> int:
    """Seeds are non-negative integers (numpy's and the study's) of at most 64 bits."""
    if not 0 <= value <= MAX_SEED:
        raise UsageProblem(
            f"{option} {value}: must be a non-negative integer of at most 64 bits (0 to {MAX_SEED})"
        )
    return value


def _scenario_of_result(result: dict[str, Any], result_path: Path, scenario: Path | None):
    """The scenario a result refers to: the embedded one, or the --scenario file, which must be
    the same scenario (the embedded one, or at least its name) — a path drawn over another
    scenario's obstacles would be a wrong figure."""
    from navopt.scenario import Scenario

    embedded = None
    if isinstance(result.get("scenario_spec"), dict):
        embedded = Scenario.from_dict(
            result["scenario_spec"], source=f"{result_path} (scenario_spec)"
        )
    if scenario is None:
        if embedded is None:
            raise UsageProblem(f"{result_path}: scenario_spec: missing; pass --scenario FILE")
        return embedded
    given = Scenario.load(scenario)
    if embedded is None:
        differing = ["name"] if given.name != result["scenario"] else []
    else:
        mine, theirs = given.to_dict(), embedded.to_dict()
        differing = [k for k in mine if k != "description" and mine[k] != theirs.get(k)]
    if differing:
        raise UsageProblem(
            f"--scenario {scenario}: scenario {limits.shown(given.name)} is not the one "
            f"{result_path} was solved on ({limits.shown(result['scenario'])}): "
            f"{', '.join(differing)} differ"
        )
    return given


# -- commands --------------------------------------------------------------------------------

ScenarioArg = Annotated[Path, typer.Argument(help="Scenario JSON file.", show_default=False)]
# The stop rule and the plugin options, shared by solve and study (pareto takes the options).
MaxEvalsOption = Annotated[int | None, typer.Option(min=1, help="Evaluation budget per run.")]
StallOption = Annotated[
    int, typer.Option(min=1, help="Stop after this many generations without improvement.")
]
MaxGenerationsOption = Annotated[int, typer.Option(min=1, help="Cap on generations per run.")]
StallToleranceOption = Annotated[
    float,
    typer.Option(
        "--stall-tol",
        min=0.0,
        max=1.0,
        help="A generation improves only if the best gains more than this fraction (0: any gain).",
    ),
]
AlgorithmOptions = Annotated[
    list[str] | None,
    typer.Option("--option", "-o", help="Algorithm option key=value (repeatable)."),
]
# Where the runs of a study or a bench go, shared by both.
AlgorithmsOption = Annotated[
    list[str] | None,
    typer.Option(help="Algorithm (repeatable).", autocompletion=_complete_algorithm),
]
WorkersOption = Annotated[int | None, typer.Option(min=1, help="Local processes.")]
SchedulerOption = Annotated[
    str | None, typer.Option(help="Dask scheduler address, e.g. tcp://host:8786.")
]
ResultArg = Annotated[Path, typer.Argument(help="A result JSON from `navopt solve --out`.")]
ResultScenarioOption = Annotated[
    Path | None, typer.Option(help="Scenario file, if the result does not embed it.")
]
FigureOption = Annotated[Path, typer.Option(help="Figure file (.png, .svg or .pdf).")]
# The outputs of a single run, shared by solve and plan.
SeedOption = Annotated[int, typer.Option(help="Seed of every random choice.")]
OutOption = Annotated[Path | None, typer.Option(help="Write the result JSON here.")]
PlotOption = Annotated[
    Path | None, typer.Option(help="Draw the path figure here (.png, .svg or .pdf).")
]
JsonOption = Annotated[bool, typer.Option("--json", help="Print the result JSON.")]


def _complete_model(incomplete: str) -> list[str]:
    from navopt import models

    return [name for name in models.names() if name.startswith(incomplete)]


ModelOption = Annotated[
    str | None,
    typer.Option(
        help="The field model to follow (a name of navopt.models), overriding the scenario's.",
        autocompletion=_complete_model,
    ),
]


@app.command()
def solve(
    scenario: ScenarioArg,
    algo: Annotated[
        str, typer.Option(help="Algorithm plugin name.", autocompletion=_complete_algorithm)
    ] = "hgsa",
    seed: SeedOption = 0,
    max_evals: MaxEvalsOption = None,
    stall: StallOption = STALL_GENERATIONS,
    max_generations: MaxGenerationsOption = MAX_GENERATIONS,
    stall_tol: StallToleranceOption = 0.0,
    option: AlgorithmOptions = None,
    out: OutOption = None,
    plot: PlotOption = None,
    as_json: JsonOption = False,
    model: ModelOption = None,
):
    """Tune the field's seven parameters for SCENARIO and report the best path."""
    with _reported():
        _seed(seed)  # the cheap checks first: they need no module loaded
        _at_most(max_generations, MAX_GENERATIONS_LIMIT, "--max-generations")
        _at_most(stall, MAX_GENERATIONS_LIMIT, "--stall")
        _not_inputs([("SCENARIO", scenario)], [("--out", out), ("--plot", plot)])
        from navopt.scenario import Scenario
        from navopt.solver import solve as run

        spec = Scenario.load(scenario)
        if model is not None:
            spec = spec.with_model(model)
        options = _parse_options(option)
        _output_file(out, "--out")
        _output_file(plot, "--plot", figure=True)
        with _progress(f"{spec.name} · {algo}") as report:
            result = run(
                spec,
                algo,
                seed=seed,
                options=options,
                stop=StopRule(max_evals, stall, max_generations, stall_tol),
                progress=report,
                comparing=report and partial(report.stage, REFERENCE_STAGE),
            )
        document = {**result.to_dict(), "scenario_spec": spec.to_dict()}
        _write_run(document, spec, out, plot, as_json, summary=lambda: _summary(result))


def _write_run(document, spec, out, plot, as_json: bool, summary) -> None:
    """A run's outputs: the result file and figure where asked, then the JSON or the summary."""
    if out is not None:
        from navopt.files import write_json

        with _writing("--out"):
            write_json(out, document)
    if plot is not None:
        from navopt.plot import result_figure, save

        with _writing("--plot"):
            save(result_figure(document, spec), plot)
    typer.echo(json_line(document) if as_json else summary())


def _state(reached: bool, collision: bool) -> str:
    state = "reached the goal" if reached else "did NOT reach the goal"
    return state + (" with a collision" if collision else " collision-free")


def _summary(result) -> str:
    m = result.metrics
    state = _state(result.reached, result.collision)
    params = ", ".join(f"{k}={v:.4g}" for k, v in result.params.to_dict().items())
    ref = result.reference
    same, zero = ref.get("length_ratio_same_clearance"), ref.get("length_ratio")
    if same is not None:
        ratio = f"{same:.3f}× the optimum"
    elif zero is not None:
        ratio = f"{zero:.3f}× the optimum at clearance 0"
    elif result.reached and not result.collision:
        ratio = "no reference path"
    else:
        ratio = "no ratio: not reached collision-free"
    lines = [
        printable(f"{result.scenario} · {result.algorithm} · seed {result.seed}: {state}"),
        f"  fitness {result.fitness:.4f}   length {m['length']:.2f} ({ratio})   "
        f"rd_back {m['rd_back']}   d_min {m['d_min']:.3f}   "
        f"mean clearance {m['mean_clearance']:.3f}",
    ]
    if zero is not None:
        optima = [f"{ref['optimal_length']:.2f} at clearance 0 (ratio {zero:.3f})"]
        if same is not None:
            optima.insert(
                0,
                f"{ref['optimal_length_same_clearance']:.2f} at equal clearance "
                f"{ref['reference_clearance']:.2f} (ratio {same:.3f})",
            )
        lines.append(
            f"  optimum {', '.join(optima)}; ratios count the {ref['goal_gap']:.2f} left "
            "to the goal"
        )
    lines += [
        *_skipped(ref),
        f"  params  {params}",
        f"  {result.evaluations} evaluations, {result.generations} generations "
        f"({result.stop_reason}), {result.time_s:.2f} s",
    ]
    return "\n".join(lines)


def _skipped(reference: dict[str, Any]) -> list[str]:
    """The line saying which reference was not computed and why (over a limit), if one was not."""
    why = reference.get("reference_skipped")
    return [] if why is None else [printable(f"  not computed: {why}")]


@contextmanager
def _progress(label: str):
    """A live line on stderr (generation, evaluations, best fitness) when stderr is a terminal."""
    if not sys.stderr.isatty():
        yield None
        return
    from rich.console import Console
    from rich.markup import escape
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    label = escape(printable(label))  # a name's "[red]" is text, not rich markup
    columns = (SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn())
    with Progress(*columns, console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task(label)

        def report(p):
            bar.update(
                task,
                description=f"{label} · gen {p.generation} · {p.evaluations} evals · "
                f"best {p.best:.4f}",
            )

        report.stage = lambda text: bar.update(task, description=f"{label} · {text}")
        yield report


# What the spinner says while a path is compared with the reference optimum.
REFERENCE_STAGE = "computing the reference shortest paths"


@app.command()
def plan(
    scenario: ScenarioArg,
    planner: Annotated[
        str,
        typer.Option(help="Planner plugin name (navopt algos).", autocompletion=_complete_planner),
    ],
    seed: SeedOption = 0,
    clearance: Annotated[
        float, typer.Option(min=0.0, help="Least distance the path keeps from every obstacle.")
    ] = 0.0,
    budget: Annotated[
        str | None,
        typer.Option(
            help="Planner iterations (e.g. 2000, the default: reproducible) or wall time "
            "(e.g. 1.5s: not reproducible)."
        ),
    ] = None,
    simplify: Annotated[
        bool, typer.Option("--simplify", help="Run OMPL's path simplifier on the path.")
    ] = False,
    option: Annotated[
        list[str] | None,
        typer.Option("--option", "-o", help="Planner option key=value (repeatable)."),
    ] = None,
    out: OutOption = None,
    plot: PlotOption = None,
    as_json: JsonOption = False,
):
    """Plan a path for SCENARIO with a sampling-based planner (a baseline for the field)."""
    with _reported():
        _seed(seed)
        _not_inputs([("SCENARIO", scenario)], [("--out", out), ("--plot", plot)])
        from navopt.planners import plan as run
        from navopt.scenario import Scenario

        spec = Scenario.load(scenario)
        options = _parse_options(option)
        chosen = _budget(budget)
        _output_file(out, "--out")
        _output_file(plot, "--plot", figure=True)
        with _progress(f"{spec.name} · {planner}") as report:
            if report is not None:
                report.stage("planning")
            result = run(
                spec,
                planner,
                seed=seed,
                options=options,
                clearance=clearance,
                budget=chosen,
                simplify=simplify,
                comparing=report and partial(report.stage, REFERENCE_STAGE),
            )
        document = result.to_dict()
        _write_run(document, spec, out, plot, as_json, summary=lambda: _plan_summary(document))


def _plan_summary(doc: dict[str, Any]) -> str:
    m = doc["metrics"]
    ratio = doc["length_ratio_same_clearance"]
    if ratio is not None:
        versus = f"{ratio:.3f} x the optimum at its clearance {doc['reference_clearance']:.3f}"
    elif doc.get("reference_skipped") is not None:
        versus = "no ratio: its reference was not computed"
    else:
        versus = "no ratio: the path failed"
    from navopt.planners import describe_budget, iterations

    budget = describe_budget(doc["budget"])
    head = printable(
        f"{doc['scenario']} · {doc['planner']} · seed {doc['seed']}: {doc['status']}, "
        f"{_state(doc['reached'], doc['collision'])}"
    )
    # A planner that found nothing returns its start alone: that point has no length or turns,
    # and its "d_min" is the start's clearance, not a path's.
    shape = (
        [
            f"  length {m['length']:.2f} ({versus})   d_min {m['d_min']:.3f}   "
            f"mean clearance {m['mean_clearance']:.3f}",
            f"  angle over length {m['angle_over_length']:.4f} rad per unit   largest turn "
            f"{math.degrees(m['max_turn']):.1f}°   cusps {m['cusps']}",
        ]
        if len(doc["path"]) > 1
        else ["  no path: the planner returned its start alone"]
    )
    lines = [
        head,
        *shape,
        *_skipped(doc),
        # describe_budget says when a budget is not reproducible
        f"  {iterations(doc['iterations'])} of a budget of {budget}"
        f"{' (reproducible)' if doc['reproducible'] else ''}, {doc['time_s']:.3f} s",
    ]
    if (hint := _budget_hint(doc)) is not None:
        lines.append(hint)
    return "\n".join(lines)


def _budget_hint(doc: dict[str, Any]) -> str | None:
    """What to raise when a planner failed because its budget ran out (OMPL says "Timeout"
    then): ten times the iterations it ended with, within navopt's limit, else a wall time."""
    if doc["reached"] and not doc["collision"]:
        return None
    iterations = doc["budget"].get("used", doc["budget"].get("iterations"))
    if iterations is not None and (doc["iterations"] or 0) < iterations:
        return None  # stopped before its budget: no more of it would help
    seconds = doc["budget"].get("seconds")
    if iterations is None:
        more = f"{10 * seconds:g}s"
    elif iterations < MAX_ITERATIONS:
        more = f"{min(10 * iterations, MAX_ITERATIONS)}"
    else:
        more = f"{max(60, math.ceil(10 * doc['time_s']))}s (not reproducible)"
    return f"  the budget ran out before a path was found: give more, e.g. --budget {more}"


def _plugin_rows(group: str, kind_of, notes: list[str]) -> list[dict[str, Any]]:
    """One row per plugin of `group` for `navopt algos`; a broken one is kind "broken", with
    its reason as the description. A shadowed name adds its `shadow_note` to `notes`."""
    from navopt.registry import ShadowedPluginWarning, shadow_note, survey

    with warnings.catch_warnings():  # shown beside the table instead
        warnings.simplefilter("ignore", ShadowedPluginWarning)
        entries = survey(group)
    rows = []
    for entry in entries:
        broken = isinstance(entry, tuple)
        found = entry[0] if broken else entry.found
        if found.shadows:
            notes.append(shadow_note(found))
        rows.append(
            {
                "name": found.name,
                "package": found.package,
                "group": group,
                "kind": "broken" if broken else kind_of(entry),
                "description": entry[1] if broken else entry.description,
                "broken": broken,
                "shadows": list(found.shadows),
            }
        )
    return rows


@app.command()
def algos(as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False):
    """List every registered algorithm and planner plugin, broken ones with their reason."""
    with _reported():
        from navopt.registry import GROUP, PLANNERS

        notes: list[str] = []
        rows = _plugin_rows(
            GROUP, lambda p: "multi-objective" if p.multi_objective else "single-objective", notes
        ) + _plugin_rows(PLANNERS, lambda p: "planner", notes)
        if as_json:
            typer.echo(json_line(rows))
            return
        from rich.console import Console
        from rich.table import Table
        from rich.text import Text

        table = Table("name", "package", "kind", "description")
        for row in rows:  # Text cells: a plugin's reason is shown as it is, never read as markup
            cells = [Text(row[key]) for key in ("name", "package", "kind", "description")]
            table.add_row(*cells, style="red" if row["broken"] else None)
        console = Console()
        with console.capture() as captured:
            console.print(table)
            for note in notes:
                console.print(Text(f"note: {note}"))
        # Written by typer, not rich: rich turns a closed pipe into exit 1, _reported into 141.
        typer.echo(captured.get(), nl=False)


@app.command()
def validate(scenario: ScenarioArg):
    """Check a scenario file; say what is wrong, or describe it."""
    with _reported():
        _not_inputs([("SCENARIO", scenario)], [])
        from navopt.scenario import Scenario

        spec = Scenario.load(scenario)
        xmin, ymin, xmax, ymax = spec.bounds
        total = (xmax - xmin) * (ymax - ymin)
        typer.echo(
            printable(
                f"{scenario}: ok — {spec.name}: {len(spec.obstacles)} obstacles, "
                f"{spec.edges.count} edges, {xmax - xmin:g}×{ymax - ymin:g} workspace, "
                f"free area {spec.free_area:.1f} ({100 * spec.free_area / total:.1f}%), "
                f"start ({_shown_numbers(spec.start)}) → goal ({_shown_numbers(spec.goal)})"
            )
        )


def _shown_numbers(values) -> str:
    """Numbers for a person to read, to 12 significant digits: a computed bound such as 604 px ×
    0.05 m is 30.200000000000003 in binary, shown 30.2. The files keep the exact floats."""
    return ", ".join(f"{float(v):.12g}" for v in values)


def _xy(text: str, option: str) -> tuple[float, float]:
    """A point given as `X,Y` (finite numbers)."""
    values = _finite_numbers(text, 2)
    if values is None:
        raise UsageProblem(f"{option} {limits.shown(text)}: expected X,Y with two finite numbers")
    return values[0], values[1]


def _box(text: str, option: str) -> tuple[float, float, float, float]:
    """A rectangle given as `X0,Y0,X1,Y1` (finite numbers; the importer checks the order)."""
    values = _finite_numbers(text, 4)
    if values is None:
        raise UsageProblem(
            f"{option} {limits.shown(text)}: expected X0,Y0,X1,Y1 with four finite numbers"
        )
    return values


def _finite_numbers(text: str, count: int) -> tuple[float, ...] | None:
    """`count` comma-separated finite numbers in ASCII decimal notation, or None."""
    values = tuple(limits.decimal(part) for part in text.split(","))
    if len(values) == count and None not in values and all(map(math.isfinite, values)):
        return values
    return None


@app.command("import")
def import_map(
    map_file: Annotated[
        Path, typer.Argument(metavar="MAP", help="Map file (.svg, .map, .yaml, .geojson, .wkt).")
    ],
    start: Annotated[str, typer.Option(help="Start X,Y in workspace units.")],
    goal: Annotated[str, typer.Option(help="Goal X,Y in workspace units.")],
    out: Annotated[Path, typer.Option(help="Scenario JSON to write.")],
    name: Annotated[str | None, typer.Option(help="Scenario name (default: the map's).")] = None,
    tolerance: Annotated[
        float | None, typer.Option(help="Goal tolerance, instead of the fitted one.")
    ] = None,
    resolution: Annotated[
        float | None,
        typer.Option(help="Size of one map unit (cell, pixel, SVG unit) in workspace units."),
    ] = None,
    bounds: Annotated[
        str | None,
        typer.Option(help="Extent X0,Y0,X1,Y1 in workspace units, instead of the map's."),
    ] = None,
    margin: Annotated[
        float | None, typer.Option(help="Widen the extent by D on every side.", metavar="D")
    ] = None,
    strokes: Annotated[
        str | None,
        typer.Option(help="SVG: stroked shapes are `walls` (default) or `ignore`d."),
    ] = None,
    crs: Annotated[
        str | None,
        typer.Option(
            help="GeoJSON/WKT coordinates: `planar`, `lonlat` or a CRS such as EPSG:3857 "
            "(default: GeoJSON lon/lat, WKT planar)."
        ),
    ] = None,
    robot_radius: Annotated[
        float,
        typer.Option(
            help="The robot's radius R: paths keep R from obstacles and walls.", metavar="R"
        ),
    ] = 0.0,
):
    """Convert a map into a scenario that `navopt solve` can run as it is (docs/import.md)."""
    with _reported():
        begin, end = _xy(start, "--start"), _xy(goal, "--goal")
        _not_inputs([("MAP", map_file)], [("--out", out)])
        from navopt.files import write_json
        from navopt.importers import import_map as convert
        from navopt.importers import read_besides

        # A ROS map's image, read by the import: found missing by it, with its own message.
        _not_overwritten([("the map's image", p) for p in read_besides(map_file)], [("--out", out)])

        extent = None if bounds is None else _box(bounds, "--bounds")
        _output_file(out, "--out")
        scenario = convert(
            map_file,
            begin,
            end,
            name=name,
            tolerance=tolerance,
            resolution=resolution,
            bounds=extent,
            margin=margin,
            strokes=strokes,
            crs=crs,
            robot_radius=robot_radius,
        )
        with _writing("--out"):
            write_json(out, scenario)
        typer.echo(
            printable(
                f"{out}: {scenario['name']}: {len(scenario['obstacles'])} obstacles, bounds "
                f"[{_shown_numbers(scenario['bounds'])}], tolerance {scenario['tolerance']:.4g}, "
                f"max_steps {scenario['max_steps']}, model {scenario['model']}"
            )
        )
        typer.echo(printable(scenario["description"]))  # the fitted scale, the reader's notes


def _params_from_text(text: str):
    """Seven positive numbers, comma-separated in PARAM_NAMES order or as name=value pairs."""
    from navopt.params import PARAM_NAMES, FieldParams

    def number(part: str) -> float:
        value = limits.decimal(part)
        if value is None:
            raise ValueError(f"{limits.shown(part)} is not a number")
        return value

    parts = [p.strip() for p in text.split(",") if p.strip()]
    try:
        if all("=" in p for p in parts):
            values = {k.strip(): number(v) for k, v in (p.split("=", 1) for p in parts)}
        elif len(parts) != len(PARAM_NAMES):
            raise ValueError(f"give {len(PARAM_NAMES)} numbers ({', '.join(PARAM_NAMES)})")
        else:
            values = dict(zip(PARAM_NAMES, map(number, parts), strict=True))
        return FieldParams.from_dict(values)
    except ValueError as exc:
        why = limits.shown_text(str(exc))  # float()'s message quotes the value
        raise UsageProblem(f"--params {limits.shown(text)}: {why}") from None


def _params_of(result: dict[str, Any], path: Path):
    """A result's field parameters; a planner's result (navopt plan) has none."""
    from navopt.params import FieldParams

    if result.get("params") is None:
        raise UsageProblem(f"{path}: params: missing (a planner's result has no field parameters)")
    return FieldParams.from_dict(result["params"])


def _spec_model(result: dict, scenario) -> str:
    """The model a result was solved with (its scenario_spec's), else the scenario's."""
    from navopt.models import DEFAULT

    spec = result.get("scenario_spec")
    return spec.get("model", DEFAULT) if isinstance(spec, dict) else scenario.model


@app.command("field")
def field_map(
    scenario: ScenarioArg,
    plot: FigureOption,
    params: Annotated[
        str | None, typer.Option(help="7 comma-separated values or name=value pairs.")
    ] = None,
    result: Annotated[Path | None, typer.Option(help="Take the params of a result JSON.")] = None,
):
    """Draw the vector field with the obstacles, the D1/D2 bands and the path it produces."""
    with _reported():
        if (params is None) == (result is None):
            raise UsageProblem("give exactly one of --params and --result")
        _not_inputs([("SCENARIO", scenario), ("--result", result)], [("--plot", plot)])
        from navopt.scenario import Scenario

        spec = Scenario.load(scenario)
        from navopt.solver import read_result

        if params is not None:
            chosen = _params_from_text(params)
        else:
            solved = read_result(result)
            chosen = _params_of(solved, result)
            # The field the result's path followed: a solve's --model may override the file's.
            spec = spec.with_model(_spec_model(solved, spec))
        _output_file(plot, "--plot", figure=True)
        from navopt.plot import field_figure, save

        with _writing("--plot"):
            save(field_figure(spec, chosen), plot)
        typer.echo(printable(f"wrote {plot}"))


@app.command("plot")
def plot_result(
    result: ResultArg,
    out: FigureOption,
    scenario: ResultScenarioOption = None,
):
    """Redraw a saved result."""
    with _reported():
        _not_inputs([("RESULT", result), ("--scenario", scenario)], [("--out", out)])
        from navopt.solver import read_result

        data = read_result(result)
        spec = _scenario_of_result(data, result, scenario)
        _output_file(out, "--out", figure=True)
        from navopt.plot import result_figure, save

        with _writing("--out"):
            save(result_figure(data, spec), out)
        typer.echo(printable(f"wrote {out}"))


@app.command(
    "compare", short_help="The paper's Fig. 3 beside its Fig. 5: poor and optimised parameters."
)
def compare_figure(
    result: ResultArg,
    params: Annotated[str, typer.Option(help="The poor parameters: 7 values or name=value.")],
    out: FigureOption,
    scenario: ResultScenarioOption = None,
):
    """The paper's Fig. 3 beside its Fig. 5: a path with poor parameters and the optimised one."""
    with _reported():
        _not_inputs([("RESULT", result), ("--scenario", scenario)], [("--out", out)])
        from navopt.evaluation.navigator import navigate
        from navopt.solver import read_result

        data = read_result(result)
        spec = _scenario_of_result(data, result, scenario)
        poor = _params_from_text(params)
        _output_file(out, "--out", figure=True)
        from navopt.plot import comparison_figure, save

        good = _params_of(data, result)
        figure = comparison_figure(
            spec, navigate(spec, poor).points, data["path"], params=(poor, good)
        )
        with _writing("--out"):
            save(figure, out)
        typer.echo(printable(f"wrote {out}"))


@app.command()
def pareto(
    scenario: ScenarioArg,
    out: Annotated[Path, typer.Option(help="Directory for front.json and front.png.")],
    seed: Annotated[int, typer.Option(help="Seed (the first one with --seeds).")] = 0,
    seeds: Annotated[int, typer.Option(min=1, help="Run this many seeds and combine.")] = 1,
    max_evals: Annotated[int, typer.Option(min=1, help="Evaluation budget per seed.")] = 10_000,
    pop_size: Annotated[int, typer.Option(min=4, help="NSGA-II population.")] = 100,
    stall: StallOption = STALL_GENERATIONS,
    max_generations: MaxGenerationsOption = MAX_GENERATIONS,
    stall_tol: StallToleranceOption = 0.0,
    option: AlgorithmOptions = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print front.json.")] = False,
):
    """The Pareto front of length, smoothness and safety (NSGA-II), feasible paths only."""
    with _reported():
        _seed(seed)
        _at_most(seeds, MAX_SEEDS, "--seeds")
        _at_most(pop_size, MAX_POPULATION, "--pop-size")
        _at_most(max_generations, MAX_GENERATIONS_LIMIT, "--max-generations")
        _at_most(stall, MAX_GENERATIONS_LIMIT, "--stall")
        _not_inputs([("SCENARIO", scenario)], _in_dir(out, FRONT_FILES, "--out"))
        from navopt.files import write_json
        from navopt.pareto import front_to_json, pareto_study, run_pareto
        from navopt.scenario import Scenario

        spec = Scenario.load(scenario)
        _output_dir(out, "--out")
        settings = dict(
            pop_size=pop_size,
            stop=StopRule(max_evals, stall, max_generations, stall_tol),
            options=_parse_options(option),
        )
        if seeds == 1:
            result = run_pareto(spec, seed, **settings)
        else:
            result = pareto_study(spec, range(seed, seed + seeds), **settings)
        out.mkdir(parents=True, exist_ok=True)
        document = front_to_json(result)
        with _writing("--out"):
            write_json(out / FRONT_FILES[0], document)
        if result.front:
            from navopt.plot import front_figure, save

            paths = [p.path for p in result.front]
            figure = front_figure(result.objectives, paths=paths, scenario=spec)
            with _writing("--out"):
                save(figure, out / FRONT_FILES[1])
        if as_json:
            typer.echo(json_line(document))
        else:
            hv = document["hypervolume"]
            extra = ""
            if "hypervolume_mean" in document:
                extra = (
                    f" (per seed: mean {document['hypervolume_mean']:.4g}, "
                    f"std {document['hypervolume_std']:.4g})"
                )
            typer.echo(
                printable(
                    f"{spec.name}: {len(result.front)} non-dominated feasible paths, "
                    f"hypervolume {hv:.4g}{extra}; wrote {out / FRONT_FILES[0]}"
                )
            )


@app.command()
def study(
    scenarios: Annotated[
        list[Path] | None, typer.Argument(help="Scenario files.", show_default=False)
    ] = None,
    algo: AlgorithmsOption = None,
    runs: Annotated[int, typer.Option(min=1, help="Runs per scenario and algorithm.")] = 15,
    store: Annotated[Path, typer.Option(help="SQLite store; rerun to resume.")] = Path("study.db"),
    out: Annotated[Path, typer.Option(help="Report directory.")] = Path("study"),
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    max_evals: MaxEvalsOption = None,
    stall: StallOption = STALL_GENERATIONS,
    max_generations: MaxGenerationsOption = MAX_GENERATIONS,
    stall_tol: StallToleranceOption = 0.0,
    option: AlgorithmOptions = None,
    planner: Annotated[
        list[str] | None,
        typer.Option(help="Planner, run beside the algorithms (repeatable)."),
    ] = None,
    planner_option: Annotated[
        list[str] | None,
        typer.Option(help="Planner option key=value, for every planner (repeatable)."),
    ] = None,
    budget: Annotated[
        str | None, typer.Option(help="Planners' budget per run, as `navopt plan --budget`.")
    ] = None,
    clearance: Annotated[
        float, typer.Option(min=0.0, help="Clearance the planners' paths keep.")
    ] = 0.0,
    simplify: Annotated[
        bool, typer.Option("--simplify", help="Simplify the planners' paths (OMPL).")
    ] = False,
    paper: Annotated[
        bool, typer.Option("--paper", help="The paper's Table 1: env1-3 x GA/SA/HGSA x 15 runs.")
    ] = False,
):
    """Many runs (scenarios x algorithms and planners x runs), stored as they finish, then a
    report."""
    with _reported():
        _at_most(runs, MAX_RUNS, "--runs")
        _at_most(workers, MAX_WORKERS, "--workers")
        _at_most(max_generations, MAX_GENERATIONS_LIMIT, "--max-generations")
        _at_most(stall, MAX_GENERATIONS_LIMIT, "--stall")
        if paper and (scenarios or algo or option or planner):
            raise UsageProblem(
                "--paper defines the scenarios, algorithms and options itself (no --planner)"
            )
        if not paper and (not scenarios or not (algo or planner)):
            raise UsageProblem(
                "give at least one SCENARIO and one --algo or --planner (or --paper)"
            )
        if (planner_option or budget or simplify or clearance) and not planner:
            raise UsageProblem(
                "--planner-option, --budget, --clearance and --simplify need a --planner"
            )
        _not_inputs(  # the user's scenarios; --paper's are navopt's own
            [("SCENARIO", path) for path in scenarios or []],
            [("--store", store), ("--out", out), *_in_dir(out, REPORT_FILES, "--out")],
        )
        _budget(budget)
        from navopt.report import write_report
        from navopt.study import PAPER_OPTIONS, StudyDefinition, paper_scenarios, run_study

        if paper:
            scenarios, algo = list(paper_scenarios()), list(PAPER_OPTIONS)
            options = PAPER_OPTIONS
        else:
            options = {"*": _parse_options(option)} if option else {}
        _output_file(store, "--store")
        _output_dir(out, "--out")
        definition = StudyDefinition.build(
            scenarios,
            algo or [],
            runs,
            options=options,
            stop=StopRule(max_evals, stall, max_generations, stall_tol),
            planners=planner or [],
            planner_options={"*": _parse_options(planner_option)} if planner_option else {},
            budget=budget,
            clearance=clearance,
            simplify=simplify,
        )
        with _study_progress() as report:
            outcome = run_study(
                definition, store, workers=workers, scheduler=scheduler, progress=report
            )
        out.mkdir(parents=True, exist_ok=True)
        with _writing("--out"):
            write_report(store, out)
        typer.echo(printable(outcome.summary()))
        typer.echo(printable(f"report: {out / REPORT_FILES[0]}"))


MAX_BUDGETS = 20  # columns of the fixed-budget table, each with its own Friedman test


def _budgets(text: str) -> list[int]:
    """`--budgets 100,1000,10000`: positive whole numbers of evaluations."""
    try:
        budgets = [int(part) for part in text.split(",")]
    except ValueError:
        budgets = []
    if not budgets or min(budgets) < 1 or len(budgets) > MAX_BUDGETS:
        raise UsageProblem(
            f"--budgets {limits.shown(text)}: expected 1 to {MAX_BUDGETS} positive whole numbers "
            "separated by commas"
        )
    return budgets


@app.command()
def anytime(
    store: Annotated[Path, typer.Argument(help="Study store (navopt study --store).")],
    out: Annotated[Path, typer.Option(help="Output directory.")],
    budgets: Annotated[
        str, typer.Option(help="Evaluations of the fixed-budget tables, comma-separated.")
    ] = "100,1000,10000",
    ioh: Annotated[
        bool, typer.Option("--ioh", help="Also export the runs for IOHanalyzer (into DIR/ioh).")
    ] = False,
):
    """Anytime analysis of a study's stored runs: ECDFs, fixed-budget tables, ranks across
    scenarios, a tidy CSV and (--ioh) IOHprofiler's format."""
    with _reported():
        import importlib.util

        from navopt.anytime_report import write_anytime

        chosen = _budgets(budgets)
        _output_dir(out, "--out")
        if ioh:
            if importlib.util.find_spec("ioh") is None:
                raise UsageProblem('--ioh: needs the ioh package (pip install "navopt[ioh]")')
            _output_dir(out / "ioh", "--out")
        report = write_anytime(store, out, budgets=chosen, ioh=ioh)
        tested = [r for r in report.rankings if r.tested]
        typer.echo(
            f"{store}: {len(report.profiles)} runs of "
            f"{len({p.algorithm for p in report.profiles})} algorithms on "
            f"{len({p.scenario for p in report.profiles})} scenarios"
        )
        for r in report.rankings:
            if r.tested:
                typer.echo(
                    f"  {r.budget:,} evaluations: Friedman p = {r.p_value:.3g}; "
                    f"average ranks {r.ranks_text()}" + (f"; {r.note}" if r.note else "")
                )
            else:
                typer.echo(f"  {r.note}")
        if not tested:
            typer.echo("  no cd.png: no budget allowed a Friedman test")
        typer.echo(f"written: {', '.join(sorted(report.files))} in {out}")


@app.command()
def bench(
    suite: Annotated[
        str, typer.Argument(help="Suite: a shipped name (paper, traps, maps, ...) or a file.")
    ],
    algo: AlgorithmsOption = None,
    runs: Annotated[int, typer.Option(min=1, help="Runs per instance and algorithm.")] = 5,
    budget: Annotated[int, typer.Option(min=1, help="Evaluations per run.")] = 1000,
    store: Annotated[Path, typer.Option(help="SQLite store; rerun to resume.")] = Path("bench.db"),
    out: Annotated[Path, typer.Option(help="Report directory.")] = Path("bench"),
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    budgets: Annotated[
        str | None,
        typer.Option(help="Evaluations of the fixed-budget tables (default: 100, 1000, ..., B)."),
    ] = None,
):
    """Run a benchmark suite (every instance x algorithm x run, stored as they finish), then
    its anytime report (docs/bench.md)."""
    with _reported():
        from navopt.bench import load_suite, run_bench, write_bench_report
        from navopt.bench.run import MAX_BUDGET, default_budgets

        _at_most(runs, MAX_RUNS, "--runs")
        _at_most(workers, MAX_WORKERS, "--workers")
        _at_most(budget, MAX_BUDGET, "--budget")
        if not algo:
            raise UsageProblem("give at least one --algo")
        chosen = _budgets(budgets) if budgets else default_budgets(budget)
        loaded = load_suite(suite)
        _not_inputs(
            [("SUITE", loaded.source)],
            [("--store", store), ("--out", out), *_in_dir(out, ("bench.md",), "--out")],
        )
        _output_file(store, "--store")
        _output_dir(out, "--out")
        with _study_progress() as report:
            outcome = run_bench(
                loaded, algo, runs, budget, store, workers=workers, scheduler=scheduler,
                progress=report,
            )  # fmt: skip
        with _writing("--out"):
            reports = write_bench_report(store, out, budgets=chosen, suite=loaded)
        typer.echo(printable(outcome.summary()))
        for part, report in reports.items():
            for r in report.rankings:
                said = f"Friedman p = {r.p_value:.3g}; " if r.tested else ""
                ranks = f"average ranks {r.ranks_text()}" if r.average_ranks else r.note
                typer.echo(printable(f"  {part}, {r.budget:,} evaluations: {said}{ranks}"))
        typer.echo(printable(f"report: {out / 'bench.md'}"))


TunedArg = Annotated[Path, typer.Argument(help="A tuned field from `navopt tune --out`.")]
PairsOption = Annotated[
    Path | None,
    typer.Option(
        help="Queries from a file (- for standard input): CSV (sx,sy,gx,gy) or JSON "
        "([[sx,sy],[gx,gy]], ...)."
    ),
]


def _pairs_file(pairs: Path | None) -> Path | None:
    """--pairs as an input file to check, None for standard input (-), read to its end."""
    return None if pairs is None or str(pairs) == "-" else pairs


@app.command("tune")
def tune_map(
    scenario: ScenarioArg,
    out: Annotated[Path, typer.Option(help="Write the tuned field JSON here.")],
    queries: Annotated[
        int, typer.Option(min=1, max=10_000, help="Training queries drawn from the seed.")
    ] = 20,
    heldout: Annotated[
        int,
        typer.Option(min=0, max=10_000, help="Held-out queries, drawn apart from the training."),
    ] = 50,
    pairs: PairsOption = None,
    algo: Annotated[
        str, typer.Option(help="Algorithm plugin name.", autocompletion=_complete_algorithm)
    ] = "hgsa",
    seed: SeedOption = 0,
    max_evals: MaxEvalsOption = None,
    stall: StallOption = STALL_GENERATIONS,
    max_generations: MaxGenerationsOption = MAX_GENERATIONS,
    stall_tol: StallToleranceOption = 0.0,
    option: AlgorithmOptions = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the tuned field JSON.")] = False,
    model: ModelOption = None,
    model_option: Annotated[
        list[str] | None,
        typer.Option(
            help="A field model setting as KEY=VALUE, repeatable (the guided model's cells: "
            "the guide's grid; a tuning starts from 128 and doubles it while a training query "
            "is missed, unless set)."
        ),
    ] = None,
):
    """Tune one field for every start and goal on SCENARIO's map (training queries drawn from the
    seed, or --pairs), judge it on held-out queries, and write it to --out."""
    with _reported():
        _seed(seed)
        _at_most(max_generations, MAX_GENERATIONS_LIMIT, "--max-generations")
        _at_most(stall, MAX_GENERATIONS_LIMIT, "--stall")
        _not_inputs([("SCENARIO", scenario), ("--pairs", _pairs_file(pairs))], [("--out", out)])
        from navopt.scenario import Scenario
        from navopt.tuning import draw_split, read_queries, tune

        spec = Scenario.load(scenario)
        if model is not None:
            spec = spec.with_model(model)
        options = _parse_options(option)
        spec = spec.with_model_options({**spec.model_options, **_parse_options(model_option)})
        _output_file(out, "--out")
        given = read_queries(pairs) if pairs is not None else None
        train, held = draw_split(spec, queries, heldout, seed, train=given)
        with _progress(f"{spec.name} · {algo} · {len(train)} queries") as report:
            outcome = tune(
                spec,
                train,
                algo,
                seed=seed,
                options=options,
                stop=StopRule(max_evals, stall, max_generations, stall_tol),
                heldout=held,
                progress=report,
            )
        with _writing("--out"):
            outcome.field.write(out)
        document = {**outcome.field.to_dict(), "time_s": outcome.time_s, "latency": outcome.latency}
        typer.echo(json_line(document) if as_json else _tune_summary(outcome, out))


def _tune_summary(outcome, out: Path) -> str:
    tuned = outcome.field
    lines = [
        printable(
            f"{tuned.scenario} · {tuned.algorithm} · seed {tuned.seed}: {tuned.evaluations} "
            f"evaluations ({tuned.stop_reason}), {outcome.time_s:.2f} s"
        )
    ]
    if len(tuned.attempts) > 1:
        tried = ", ".join(
            f"{options_text(a['model_options'])}: {a['training_success']:.0%} of training"
            for a in tuned.attempts
        )
        lines.append(f"  tried {tried}; kept {options_text(tuned.model_options)}")
    for name, figures in tuned.figures.items():
        ratio = figures["length_ratio_same_clearance"]
        shown = (
            f"ratio at equal clearance {ratio['median']:.3f} median, {ratio['worst']:.3f} worst"
            if ratio["median"] is not None
            else "no ratio"
        )
        lines.append(
            f"  {name}: {figures['success']:.0%} of {figures['queries']} queries reached "
            f"collision-free, {shown}, "
            f"{1000 * outcome.latency[name]['median_s']:.1f} ms per query (median)"
        )
    lines.append(printable(f"  tuned field: {out}"))
    return "\n".join(lines)


@app.command("go")
def go_query(
    tuned: TunedArg,
    scenario: Annotated[Path, typer.Option(help="The scenario file of the tuned map.")],
    start: Annotated[str | None, typer.Option(help="Start as X,Y.")] = None,
    goal: Annotated[str | None, typer.Option(help="Goal as X,Y.")] = None,
    pairs: PairsOption = None,
    out: Annotated[
        Path | None, typer.Option(help="Write the result JSON here (a JSON list with --pairs).")
    ] = None,
    plot: PlotOption = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the result JSON (one line per query).")
    ] = False,
    reference: Annotated[
        bool,
        typer.Option(
            "--reference/--no-reference",
            help="Compare each path with the optimum (length ratios): on a large map it costs "
            "several times the answer.",
        ),
    ] = True,
):
    """Answer a query (--start, --goal) or a batch (--pairs) with a tuned field: no
    optimisation, a result like `navopt solve --out`'s."""
    with _reported():
        if pairs is None and (start is None or goal is None):
            raise UsageProblem("--start and --goal: both needed (or --pairs FILE)")
        if pairs is not None and (start is not None or goal is not None):
            raise UsageProblem("--pairs: give either --pairs or --start and --goal, not both")
        if pairs is not None and plot is not None:
            raise UsageProblem("--plot: draws one query; not with --pairs")
        query = None if pairs is not None else (_xy(start, "--start"), _xy(goal, "--goal"))
        inputs = [("TUNED", tuned), ("--scenario", scenario), ("--pairs", _pairs_file(pairs))]
        _not_inputs(inputs, [("--out", out), ("--plot", plot)])
        from navopt.scenario import Scenario
        from navopt.tuning import read_queries, read_tuned

        field = read_tuned(tuned)
        bound = field.on(Scenario.load(scenario))
        _output_file(out, "--out")
        _output_file(plot, "--plot", figure=True)
        if query is not None:
            result = bound.go(*query, source="--start/--goal", reference=reference)
            _write_run(result, bound.scenario.with_query(*query), out, plot, as_json,
                       summary=lambda: _go_summary(result))  # fmt: skip
        else:
            shown = partial(_echo_answer, as_json)  # each line as its query is answered
            results = bound.go_many(
                read_queries(pairs), str(pairs), each=shown, reference=reference
            )
            if out is not None:
                from navopt.files import write_json

                with _writing("--out"):
                    write_json(out, results)
        # After the answers, as a refused query must end in its one error line.
        typer.echo(
            printable(
                f"{bound.scenario.name}: tuned field bound to the map in {bound.setup_s:.2f} s "
                "(its free space and precomputation, the kernels' first load; not in time_s)"
            ),
            err=True,
        )


def _echo_answer(as_json: bool, result: dict[str, Any]) -> None:
    typer.echo(json_line(result) if as_json else _go_summary(result))


def _go_summary(result: dict[str, Any]) -> str:
    (sx, sy), (gx, gy) = result["path"][0], result["scenario_spec"]["goal"]
    same, zero = result.get("length_ratio_same_clearance"), result.get("length_ratio")
    if same is not None:
        ratio = f"{same:.3f}× the optimum"
    elif zero is not None:
        ratio = f"{zero:.3f}× the optimum at clearance 0"
    elif result.get("reference_skipped") is not None:
        ratio = "no ratio: its reference was not computed"
    else:
        ratio = "no ratio"
    return printable(
        f"{result['scenario']} · ({_shown_numbers((sx, sy))}) → ({_shown_numbers((gx, gy))}): "
        f"{_state(result['reached'], result['collision'])}, length "
        f"{result['metrics']['length']:.2f} ({ratio}), d_min {result['metrics']['d_min']:.3f}, "
        f"{1000 * result['time_s']:.1f} ms"
    )


@contextmanager
def _study_progress():
    """A progress bar over runs on stderr when it is a terminal, else one line per run."""
    from navopt.study import print_progress

    if not sys.stderr.isatty():
        yield print_progress
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    columns = (BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, console=Console(stderr=True)) as bar:
        task = bar.add_task("runs", total=None)

        def report(done, total, row):
            bar.update(task, completed=done, total=total)

        yield report


def _version(value: bool):
    if value:
        from navopt.version import __version__

        typer.echo(f"navopt {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool | None,
        typer.Option("--version", callback=_version, is_eager=True, help="Show the version."),
    ] = None,
):
    """navopt: vector-field robot navigation tuned by evolutionary optimisation."""


def main() -> None:
    """The console script: the app, with a usage error (an unknown option, a value outside an
    option's range) said in one line, as every other bad input is, not click's four."""
    try:
        code = app(standalone_mode=False)
    except Exception as exc:
        # Typer's vendored click: its exceptions carry their message and exit status.
        code = getattr(exc, "exit_code", None)
        if not (hasattr(exc, "format_message") and isinstance(code, int)):
            raise
        if type(exc).__name__ == "NoArgsIsHelpError":  # `navopt` alone: its help, as it was
            typer.echo(exc.format_message(), err=True)
        else:
            context = getattr(exc, "ctx", None)
            hint = f" (see {context.command_path} --help)" if context is not None else ""
            typer.echo(f"error: {printable(exc.format_message())}{hint}", err=True)
    sys.exit(code if isinstance(code, int) else 0)
