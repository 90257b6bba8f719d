"""Figures in the spirit of the paper's: the workspace with its obstacles, start S and goal G, a
navigated path drawn with small hollow diamonds and its point nearest to an obstacle marked ◆
(Fig. 5), a path with poor parameters beside an optimised one (Figs. 3 and 5), the vector field
with its D1/D2 bands, convergence curves and the Pareto front of length / smoothness / safety.

Every figure function takes plain inputs (a `Scenario`, arrays, dicts) and returns a
`matplotlib.figure.Figure` built without pyplot, so nothing global is touched and figures are freed
with their last reference; `save(fig, path)` writes one atomically (png, svg or pdf, from the
suffix). Two axes-level helpers, `draw_workspace` and `draw_path`, compose the rest and serve
anyone who wants a figure of their own layout.

    fig = path_figure(scenario, result.path, fitness=result.fitness, params=result.params)
    save(fig, "path.png")
"""

from __future__ import annotations

import math
import sys
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from itertools import cycle
from pathlib import Path as FilePath
from typing import Any

import numpy as np
import shapely
import shapely.ops
from matplotlib.axes import Axes
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.patches import Circle, PathPatch, Rectangle
from matplotlib.path import Path as MplPath
from matplotlib.textpath import TextToPath
from matplotlib.ticker import FormatStrFormatter

from navopt.evaluation.judge import judge
from navopt.evaluation.metrics import weighted_fitness
from navopt.evaluation.navigator import Path, PathBatch, navigate
from navopt.evaluation.navigator import field as field_vectors
from navopt.files import atomic_path
from navopt.params import FieldParams
from navopt.scenario import Scenario
from navopt.study.rows import best_run, fitness_of, kind_of, ok_runs, succeeded

FORMATS = ("png", "svg", "pdf")

# One colour scheme for every figure.
OBSTACLE_FACE = "#9e9e9e"
OBSTACLE_EDGE = "#3a3a3a"
PATH_COLOR = "#1f4e9c"
POOR_COLOR = "#b2182b"
NEAREST_COLOR = "#e31a1c"
OPTIMAL_COLOR = "#222222"
START_COLOR = "#1a9850"
GOAL_COLOR = "#f4a300"
D1_COLOR = "#d6604d"
D2_COLOR = "#f4a582"
EXTREME_COLORS = {"shortest": "#1b9e77", "smoothest": "#d95f02", "safest": "#7570b3"}

WORKSPACE_SIZE = (7.0, 7.6)  # a single workspace panel with its legend below
_PARAM_SYMBOLS = {
    "q_goal": "$Q_G$",
    "k1": "$k_1$",
    "q_obstacle": "$Q_o$",
    "k2": "$k_2$",
    "d1": "$D_1$",
    "d2": "$D_2$",
    "step": "$S_w$",
}
_OBJECTIVE_LABELS = (
    "length  $f_1$ = steps·$S_w$",
    "smoothness  $f_2$ = rd_back",
    "safety  $f_3$ = 1 / $d_{min}$",
)


# --------------------------------------------------------------------------------------------
# What a path did: recomputed from its points, so any polyline can be drawn and described.


@dataclass(frozen=True)
class PathSummary:
    """A polyline through a scenario: its metrics (navopt.evaluation.metrics), whether it reached
    the goal,
    the point of the path nearest to an obstacle and that obstacle's nearest point, and where the
    path first touches an obstacle or leaves the bounds."""

    points: np.ndarray
    steps: int
    reached: bool
    collision: bool
    metrics: dict[str, float]
    nearest: tuple[np.ndarray, np.ndarray, float] | None  # (path point, obstacle point, distance)
    first_hit: np.ndarray | None


def _as_points(path) -> np.ndarray:
    """A `Path`, an (n, 2) array or a list of [x, y] pairs, as an (n, 2) float array."""
    pts = np.asarray(getattr(path, "points", path), dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
        raise ValueError(f"a path must be an (n, 2) array of points, got shape {pts.shape}")
    return pts


def _as_path(points: np.ndarray) -> Path:
    """Points as a `Path`, for navopt.evaluation.metrics and `Path.length`, which read only the
    points."""
    return Path(points, reached=False, collision=False, steps=len(points) - 1)


def summarise(scenario: Scenario, path) -> PathSummary:
    """Describe a path (a `Path` or an (n, 2) array) in `scenario`."""
    pts = _as_points(path)
    verdict = judge(scenario, pts, reference=False)
    blocked = shapely.union_all(scenario.obstacles)
    # What d_min counts: the obstacles, and the walls where the model's repel (the guided one).
    counted = blocked
    if scenario.field_model.walls_count:
        counted = shapely.union(blocked, shapely.box(*scenario.bounds).boundary)
    nearest = None
    if not counted.is_empty:  # where d_min is attained: the metrics give only its value
        line = shapely.LineString(pts) if len(pts) > 1 else shapely.Point(pts[0])
        on_path, on_obstacle = shapely.ops.nearest_points(line, counted)
        d_min = verdict.metrics["d_min"]
        nearest = (np.array(on_path.coords[0]), np.array(on_obstacle.coords[0]), d_min)
    hit = verdict.collision and len(pts) > 1
    return PathSummary(
        points=pts,
        steps=len(pts) - 1,
        reached=verdict.reached,
        collision=verdict.collision,
        metrics=verdict.metrics,
        nearest=nearest,
        first_hit=_first_hit(scenario, pts, blocked) if hit else None,
    )


def _first_hit(scenario: Scenario, pts: np.ndarray, blocked) -> np.ndarray | None:
    """The first point along the path where it touches an obstacle or leaves the bounds."""
    box = shapely.box(*scenario.bounds)
    segments = shapely.linestrings(np.stack([pts[:-1], pts[1:]], axis=1))
    bad = shapely.intersects(segments, blocked) | ~shapely.covered_by(segments, box)
    if not bad.any():
        return None
    k = int(np.argmax(bad))
    walls = box.boundary if blocked.is_empty else shapely.union(blocked.boundary, box.boundary)
    crossing = segments[k].intersection(walls)
    if crossing.is_empty:
        return pts[k + 1].copy()
    return np.array(shapely.ops.nearest_points(shapely.Point(pts[k]), crossing)[1].coords[0])


def _fitness(scenario: Scenario, s: PathSummary, params: FieldParams) -> float:
    """Eq. 12 for a path and the parameters that produced it, by the scenario's model's terms."""
    one = PathBatch(
        points=s.points[None],
        steps=np.array([s.steps]),
        reached=np.array([s.reached]),
        stuck_at=np.array([-1]),
    )
    metrics = {name: np.array([value]) for name, value in s.metrics.items()}
    terms = scenario.field_model.fitness_terms(scenario, params.to_array()[None], one, metrics)
    return float(weighted_fitness(terms, scenario.weights)[0])


def outcome(s: PathSummary, max_steps: int | None = None) -> str:
    """What happened, in words: 'reached the goal in 126 steps, collision-free', ..."""
    steps = f"{s.steps} step{'s' if s.steps != 1 else ''}"
    if s.reached and not s.collision:
        return f"reached the goal in {steps}, collision-free"
    if s.reached:
        return f"reached the goal in {steps} but collided"
    cap = f" (cap {max_steps})" if max_steps is not None and s.steps >= max_steps else ""
    if s.collision:
        return f"collided; goal not reached after {steps}{cap}"
    return f"goal not reached after {steps}{cap}"


def _metrics_line(s: PathSummary, fitness: float | None) -> str:
    m = s.metrics
    parts = [] if fitness is None else [f"fitness {fitness:.2f}"]
    parts += [
        f"length {m['length']:.2f}",
        f"rd_back {int(m['rd_back'])}",
        f"$d_{{min}}$ {m['d_min']:.3f}",
    ]
    return "   ".join(parts)


def _params_line(params: FieldParams) -> str:
    return "   ".join(f"{_PARAM_SYMBOLS[k]} {v:.3g}" for k, v in params.to_dict().items())


def _as_params(params) -> FieldParams | None:
    if params is None or isinstance(params, FieldParams):
        return params
    return FieldParams.from_dict(params)


# --------------------------------------------------------------------------------------------
# Axes-level drawing.


def _mark(ax: Axes, xy, *, marker: str, size: float, color: str, gid: str, **style) -> None:
    """One black-edged marker: start, goal, the nearest point ◆ or the first collision ✗."""
    ax.plot(
        *xy,
        marker=marker,
        markersize=size,
        markerfacecolor=color,
        markeredgecolor="black",
        linestyle="none",
        gid=gid,
        **style,
    )


def _outline(poly) -> MplPath:
    """An obstacle's shell and holes as one path, the holes wound the other way so they stay
    empty under either fill rule."""
    poly = shapely.geometry.polygon.orient(poly, 1.0)
    rings = [poly.exterior, *poly.interiors]
    return MplPath.make_compound_path(
        *(MplPath(np.asarray(ring.coords), closed=True) for ring in rings)
    )


def draw_workspace(ax: Axes, scenario: Scenario, *, extent=None) -> None:
    """Obstacles (filled), the bounds frame, start S, goal G with its tolerance circle; equal
    aspect and axis labels in workspace units. `extent` ((n, 2) points, optional) widens the view
    to show them, e.g. a path that leaves the bounds (by at most a quarter of the workspace)."""
    xmin, ymin, xmax, ymax = scenario.bounds
    for i, poly in enumerate(scenario.obstacles):
        ax.add_patch(
            PathPatch(
                _outline(poly),
                facecolor=OBSTACLE_FACE,
                edgecolor=OBSTACLE_EDGE,
                linewidth=1.0,
                zorder=2,
                label="obstacle" if i == 0 else "_nolegend_",
                gid="obstacle",
            )
        )
    ax.add_patch(
        Rectangle(
            (xmin, ymin),
            xmax - xmin,
            ymax - ymin,
            fill=False,
            edgecolor="black",
            linewidth=1.5,
            zorder=2,
            label="_nolegend_",
            gid="bounds",
        )
    )
    ax.add_patch(
        Circle(
            scenario.goal,
            scenario.tolerance,
            fill=False,
            edgecolor=GOAL_COLOR,
            linestyle=":",
            linewidth=1.2,
            zorder=5,
            label=f"goal tolerance (Tol = {scenario.tolerance:g})",
            gid="goal-tolerance",
        )
    )
    start, goal = np.asarray(scenario.start, float), np.asarray(scenario.goal, float)
    for name, xy, other, marker, size, color, gid in (
        ("S", start, goal, "o", 8, START_COLOR, "start"),
        ("G", goal, start, "*", 11, GOAL_COLOR, "goal"),
    ):
        _mark(ax, xy, marker=marker, size=size, color=color, gid=gid, zorder=6, label="_nolegend_")
        away = xy - other  # the letter sits on the side away from the other end
        away = away / (np.linalg.norm(away) or 1.0) * 11.0
        ax.annotate(
            name,
            xy,
            xytext=tuple(away),
            textcoords="offset points",
            ha="center",
            va="center",
            fontsize=13,
            fontweight="bold",
            zorder=6,
            gid=f"label-{name}",
        )
    lo = np.array([xmin, ymin], float)
    hi = np.array([xmax, ymax], float)
    if extent is not None and len(extent):
        pts = np.asarray(extent, float)
        pts = pts[np.isfinite(pts).all(axis=1)]
        if len(pts):
            slack = 0.25 * (hi - lo)
            lo = np.maximum(np.minimum(lo, pts.min(axis=0)), lo - slack)
            hi = np.minimum(np.maximum(hi, pts.max(axis=0)), hi + slack)
    pad = 0.03 * (hi - lo)
    ax.set_xlim(lo[0] - pad[0], hi[0] + pad[0])
    ax.set_ylim(lo[1] - pad[1], hi[1] + pad[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (workspace units)")
    ax.set_ylabel("y (workspace units)")


def draw_path(
    ax: Axes,
    scenario: Scenario,
    path,
    *,
    label: str = "path",
    color: str = PATH_COLOR,
    markers: bool = True,
    mark_nearest: bool = True,
    summary: PathSummary | None = None,
) -> PathSummary:
    """A path as a line through small hollow diamonds (one per step, as in the paper), its point
    nearest to an obstacle as a filled ◆ with a thin line to the obstacle, and the first collision
    as a ✗. Returns the path's summary."""
    s = summary if summary is not None else summarise(scenario, path)
    pts = s.points
    ax.plot(
        pts[:, 0],
        pts[:, 1],
        color=color,
        linewidth=1.0,
        marker="d" if markers else None,
        markersize=3.5,
        markerfacecolor="white",
        markeredgewidth=0.7,
        zorder=4,
        label=label,
        gid="path",
    )
    if mark_nearest and s.nearest is not None and s.nearest[2] > 0:
        on_path, on_obstacle, dist = s.nearest
        ax.plot(
            [on_path[0], on_obstacle[0]],
            [on_path[1], on_obstacle[1]],
            color=NEAREST_COLOR,
            linewidth=0.9,
            zorder=5,
            label="_nolegend_",
            gid="nearest-link",
        )
        what = "the obstacles and walls" if scenario.field_model.walls_count else "the obstacles"
        label = f"nearest point to {what} ($d_{{min}}$ = {dist:.3f})"
        _mark(
            ax,
            on_path,
            marker="D",
            size=7,
            color=NEAREST_COLOR,
            gid="nearest",
            zorder=7,
            label=label,
        )
    if s.first_hit is not None:
        _mark(
            ax,
            s.first_hit,
            marker="X",
            size=12,
            color=NEAREST_COLOR,
            gid="collision",
            zorder=7,
            label="first collision",
        )
    return s


LEGEND_FONT_SIZE = 8.5
# A legend column's width beyond its widest label (handle, pad to the text, spacing), in font
# sizes: matplotlib's defaults 2.0 + 0.8 + 2.0, rounded up.
_LEGEND_COLUMN_EXTRA = 5.0


def _legend_below(ax: Axes, *, ncol: int = 2, title: str | None = None) -> None:
    """The legend of `ax` under it, outside the axes so it never covers the workspace, in at
    most `ncol` columns: fewer when long labels (a planner's path and what happened) would
    reach past the sides of the figure. It belongs to the axes' (sub)figure, so give each
    workspace panel a subfigure of its own."""
    handles, labels = ax.get_legend_handles_labels()
    width = ax.figure.bbox.width * 72 / ax.figure.dpi  # points
    ax.figure.legend(
        handles,
        labels,
        loc="outside lower center",
        ncol=_columns_that_fit(labels, ncol, width),
        fontsize=LEGEND_FONT_SIZE,
        title=title,
        title_fontsize=8.5,
        frameon=False,
    )


def _columns_that_fit(labels: Sequence[str], ncol: int, width: float) -> int:
    """The most columns, up to `ncol`, in which `labels` (filled column by column, as
    matplotlib does) fit side by side within `width` points."""
    font = FontProperties(size=LEGEND_FONT_SIZE)
    sizes = [
        TextToPath().get_text_width_height_descent(t, font, ismath="$" in t)[0] for t in labels
    ]
    for n in range(ncol, 1, -1):
        rows = math.ceil(len(sizes) / n)
        columns = [max(sizes[k * rows : (k + 1) * rows], default=0.0) for k in range(n)]
        if sum(columns) + n * _LEGEND_COLUMN_EXTRA * LEGEND_FONT_SIZE <= width:
            return n
    return 1


def _path_panel(
    ax: Axes,
    scenario: Scenario,
    path,
    *,
    heading: str,
    params=None,
    fitness: float | None = None,
    metrics: Mapping[str, float] | None = None,
    optimal=None,
    optimal_label: str = "shortest collision-free path",
    label: str = "path",
    color: str = PATH_COLOR,
    outcome_in_title: bool = False,
) -> None:
    """A workspace panel of one path: titled with `heading` and the path's fitness and metrics,
    what happened in the path's legend entry (or in the title), the parameters as the legend's
    title, and `optimal` dashed."""
    params = _as_params(params)
    s = summarise(scenario, path)
    if metrics:
        s = replace(s, metrics={**s.metrics, **metrics})
    if fitness is None and params is not None:
        fitness = _fitness(scenario, s, params)
    happened = outcome(s, scenario.max_steps)
    if outcome_in_title:
        heading = f"{heading}: {happened}"
    else:
        label = f"{label}: {happened}"
    opt = None if optimal is None else _as_points(optimal)
    draw_workspace(ax, scenario, extent=s.points if opt is None else np.vstack([s.points, opt]))
    draw_path(ax, scenario, s.points, label=label, color=color, summary=s)
    if opt is not None:
        ax.plot(
            opt[:, 0],
            opt[:, 1],
            color=OPTIMAL_COLOR,
            linestyle="--",
            linewidth=1.3,
            zorder=3,
            label=f"{optimal_label} (length {_as_path(opt).length:.2f})",
            gid="optimal",
        )
    ax.set_title(f"{heading}\n{_metrics_line(s, fitness)}", fontsize=11)
    _legend_below(ax, title=None if params is None else f"parameters:  {_params_line(params)}")


# --------------------------------------------------------------------------------------------
# Figures.


def _new_figure(size: tuple[float, float]) -> Figure:
    """A pyplot-free figure under constrained layout. The pads are wider than the default: with
    an equal-aspect panel that is short of height the layout otherwise lets its title poke
    a few points out of the top of the figure."""
    fig = Figure(figsize=size, layout="constrained")
    fig.get_layout_engine().set(h_pad=0.1, w_pad=0.06)
    return fig


def path_figure(
    scenario: Scenario,
    path_points,
    *,
    title: str | None = None,
    metrics: Mapping[str, float] | None = None,
    fitness: float | None = None,
    params: FieldParams | Mapping[str, float] | None = None,
    optimal: np.ndarray | None = None,
    label: str = "path",
) -> Figure:
    """The paper's Fig. 5 for one path: workspace, the path with its nearest point ◆, and a title
    carrying fitness, length, rd_back and d_min. Metrics are recomputed from the points (entries
    of `metrics` override them); with `params` and no `fitness` the fitness is eq. 12 of the
    path. `optimal` (a polyline) is drawn dashed for reference."""
    fig = _new_figure(WORKSPACE_SIZE)
    _path_panel(
        fig.add_subplot(),
        scenario,
        path_points,
        heading=title if title is not None else f"{plain(scenario.name)}: navigated path",
        params=params,
        fitness=fitness,
        metrics=metrics,
        optimal=optimal,
        label=label,
    )
    return fig


def comparison_figure(
    scenario: Scenario,
    poor_points,
    good_points,
    *,
    labels: tuple[str, str] = ("poor parameters", "optimised parameters"),
    params: tuple[Any, Any] = (None, None),
    title: str | None = None,
) -> Figure:
    """The paper's Fig. 3 (a path with poor parameters) beside its Fig. 5 (an optimised path),
    each panel titled with what happened. `params` (poor, good) adds each path's fitness."""
    fig = _new_figure((13.0, 7.6))
    panels = zip(
        fig.subfigures(1, 2), (poor_points, good_points), labels, params, "ab", strict=True
    )
    for sub, pts, name, p, tag in panels:
        _path_panel(
            sub.add_subplot(),
            scenario,
            pts,
            heading=f"({tag}) {name.capitalize()}",
            params=p,
            label=name,
            color=POOR_COLOR if tag == "a" else PATH_COLOR,
            outcome_in_title=True,
        )
    fig.suptitle(
        title or f"{plain(scenario.name)}: poor versus optimised field parameters", fontsize=13
    )
    return fig


def field_figure(
    scenario: Scenario,
    params: FieldParams | Mapping[str, float],
    *,
    path_points=None,
    grid: int = 120,
    title: str | None = None,
) -> Figure:
    """The vector field's direction as streamlines coloured by log10 |E|, the obstacles, their
    D1 (singular distance) and D2 (range of repulsion) bands, and the path these parameters
    produce (or `path_points`). `grid` is the number of sample points per axis."""
    params = _as_params(params)
    xmin, ymin, xmax, ymax = scenario.bounds
    xs = np.linspace(xmin, xmax, int(grid))
    ys = np.linspace(ymin, ymax, int(grid))
    gx, gy = np.meshgrid(xs, ys)
    e = field_vectors(scenario, params, np.column_stack([gx.ravel(), gy.ravel()]))
    mag = np.hypot(e[:, 0], e[:, 1]).reshape(gx.shape)
    bad = ~np.isfinite(mag) | (mag == 0)
    if scenario.obstacles:
        bad |= shapely.intersects_xy(shapely.union_all(scenario.obstacles), gx, gy)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.ma.masked_where(bad, e[:, 0].reshape(gx.shape) / mag)
        v = np.ma.masked_where(bad, e[:, 1].reshape(gx.shape) / mag)
        logmag = np.log10(np.where(bad, 1.0, mag))
    good = logmag[~bad]
    lo, hi = (float(good.min()), float(good.max())) if good.size else (0.0, 1.0)
    if hi - lo < 0.5:  # a near-uniform magnitude should look uniform, not like a full range
        mid = 0.5 * (lo + hi)
        lo, hi = mid - 0.25, mid + 0.25

    fig = _new_figure((8.2, 7.8))
    ax = fig.add_subplot()
    stream = ax.streamplot(
        xs,
        ys,
        u,
        v,
        color=np.where(bad, lo, logmag),
        cmap="Greys",
        norm=Normalize(lo - 0.35 * (hi - lo), hi),  # keep the weakest lines visible
        density=1.6,
        linewidth=0.7,
        arrowsize=0.7,
        zorder=1,
    )
    stream.lines.set_gid("streamlines")
    bar = fig.colorbar(stream.lines, ax=ax, shrink=0.75, pad=0.02)
    bar.set_label("log$_{10}$ |E|  (streamlines show the direction only)")
    frame = Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, transform=ax.transData)
    for band, symbol, dist, color, style, meaning in (
        ("D1", "$D_1$", params.d1, D1_COLOR, "--", "singular distance of the repulsion"),
        ("D2", "$D_2$", params.d2, D2_COLOR, (0, (5, 3)), "range of the repulsion"),
    ):
        for i, poly in enumerate(scenario.obstacles):
            for part in shapely.get_parts(poly.buffer(dist).boundary):
                c = np.asarray(part.coords)
                (line,) = ax.plot(
                    c[:, 0],
                    c[:, 1],
                    color=color,
                    linestyle=style,
                    linewidth=1.2,
                    zorder=3,
                    gid=f"band-{band}",
                    label=f"{symbol} = {dist:.3g}: {meaning}" if i == 0 else "_nolegend_",
                )
                line.set_clip_path(frame)  # a band outside the bounds is moot
    _path_panel(
        ax,
        scenario,
        navigate(scenario, params) if path_points is None else path_points,
        heading=title or f"{plain(scenario.name)}: vector field and the path it produces",
        params=params,
    )
    return fig


SERIES_COLORS = ("#1f4e9c", "#d95f02", "#1b9e77", "#7570b3", "#e7298a", "#66a61e", "#a6761d")


def _runs(value, x: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """One run (a list of history rows) or several runs, as (x, best) arrays per non-empty run;
    a best that is not finite (no feasible solution yet) becomes NaN, a gap in the line."""
    value = list(value)
    runs = [value] if value and isinstance(value[0], Mapping) else [list(run) for run in value]
    series = []
    for run in filter(None, runs):
        xs = np.array([float(row[x]) for row in run])
        ys = np.array([float(row["best"]) for row in run])
        ys[~np.isfinite(ys)] = np.nan
        series.append((xs, ys))
    return series


def draw_convergence(
    ax: Axes,
    histories: Mapping[str, Any],
    *,
    x: str = "evaluations",
    ylabel: str = "best fitness so far (eq. 12)",
) -> None:
    """Draw `convergence_figure`'s content on `ax` (the study report reuses it per panel)."""
    handles: list = []
    labels: list[str] = []
    for (name, value), color in zip(histories.items(), cycle(SERIES_COLORS)):
        series = _runs(value, x)
        if len(series) == 1:
            (line,) = ax.plot(
                *series[0],
                color=color,
                drawstyle="steps-post",
                marker=".",
                markersize=4,
                gid="convergence",
            )
            handles.append(line)
            labels.append(plain(name))
        elif series:  # each run's best so far at every x any run reached, then mean and quartiles
            grid = np.unique(np.concatenate([xs for xs, _ in series]))
            table = np.full((len(series), len(grid)), np.nan)
            for r, (xs, ys) in enumerate(series):
                at = np.searchsorted(xs, grid, side="right") - 1
                table[r] = np.where(at >= 0, ys[np.clip(at, 0, None)], np.nan)
            with warnings.catch_warnings():  # a grid point before every run's first row is NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                mean = np.nanmean(table, axis=0)
                low, high = np.nanpercentile(table, [25, 75], axis=0)
            band = ax.fill_between(
                grid,
                low,
                high,
                step="post",
                color=color,
                alpha=0.2,
                linewidth=0,
                gid="convergence-band",
            )
            (line,) = ax.plot(
                grid, mean, color=color, drawstyle="steps-post", linewidth=1.6, gid="convergence"
            )
            handles.append((band, line))
            labels.append(f"{plain(name)}: mean of {len(series)} runs, band 25–75 %")
    ax.set_xlabel(x)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if handles:
        ax.legend(handles, labels, fontsize=8.5, loc="upper right")


def convergence_figure(
    histories: Mapping[str, Any],
    *,
    x: str = "evaluations",
    title: str | None = None,
    ylabel: str = "best fitness so far (eq. 12)",
) -> Figure:
    """Best fitness so far against evaluations (`x="evaluations"`) or generations
    (`x="generation"`). `histories` maps an algorithm name to one run's history (a list of
    SolveResult.history rows) or to a list of runs; several runs are shown as their mean with a
    band from the first to the third quartile (a finished run keeps its final best)."""
    if x not in ("evaluations", "generation"):
        raise ValueError(f"x must be 'evaluations' or 'generation', got {x!r}")
    fig = _new_figure((7.5, 4.8))
    ax = fig.add_subplot()
    draw_convergence(ax, histories, x=x, ylabel=ylabel)
    ax.set_title(title or "Convergence: best fitness found so far", fontsize=12)
    return fig


def _extremes(objectives: np.ndarray) -> dict[str, int]:
    """Row of the shortest, the smoothest and the safest solution (ties broken by length)."""
    f = objectives
    return {
        "shortest": int(np.lexsort((f[:, 1], f[:, 0]))[0]),
        "smoothest": int(np.lexsort((f[:, 0], f[:, 1]))[0]),
        "safest": int(np.lexsort((f[:, 0], f[:, 2]))[0]),
    }


def front_figure(
    objectives,
    *,
    paths: Sequence | None = None,
    scenario: Scenario | None = None,
    title: str | None = None,
) -> Figure:
    """A Pareto front of (length, smoothness rd_back, safety 1/d_min), one row per solution, as
    the three pairwise scatters; the shortest, smoothest and safest solutions are highlighted,
    and with `paths` (aligned with the rows) and `scenario` a fourth panel draws the front's
    paths on the workspace, those three in colour."""
    f = np.asarray(objectives, dtype=float)
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError(f"objectives must be an (n, 3) array, got shape {f.shape}")
    with_paths = paths is not None and scenario is not None
    if with_paths and len(paths) != len(f):
        raise ValueError(f"{len(paths)} paths for {len(f)} rows of objectives")
    if with_paths:
        fig = _new_figure((13.0, 10.0))
        left, right = fig.subfigures(1, 2, width_ratios=[1.0, 1.5])
        axes = [*left.subplots(3, 1), right.add_subplot()]
    else:
        fig = _new_figure((15.0, 4.8))
        axes = fig.subplots(1, 3)
    extremes = _extremes(f)
    for ax, (i, j) in zip(axes, ((0, 1), (0, 2), (1, 2)), strict=False):
        ax.scatter(
            f[:, i],
            f[:, j],
            s=22,
            color="#8a8a8a",
            edgecolor="black",
            linewidth=0.3,
            zorder=2,
            label=f"front ({len(f)} solutions)",
            gid="front",
        )
        for name, row in extremes.items():
            ax.scatter(
                f[row, i],
                f[row, j],
                s=90,
                marker="o",
                facecolor="none",
                edgecolor=EXTREME_COLORS[name],
                linewidth=2.0,
                zorder=3,
                label=name,
                gid=f"extreme-{name}",
            )
        ax.set_xlabel(_OBJECTIVE_LABELS[i])
        ax.set_ylabel(_OBJECTIVE_LABELS[j])
        ax.grid(True, alpha=0.3)
        ax.set_title(
            f"{_OBJECTIVE_LABELS[i].split()[0]} vs {_OBJECTIVE_LABELS[j].split()[0]}", fontsize=11
        )
    axes[0].legend(fontsize=8.5, loc="best")
    if with_paths:
        ax = axes[3]
        all_pts = [_as_points(p) for p in paths]
        draw_workspace(ax, scenario, extent=np.vstack(all_pts))
        for k, pts in enumerate(all_pts):
            ax.plot(
                pts[:, 0],
                pts[:, 1],
                color="#9a9a9a",
                linewidth=0.6,
                alpha=0.6,
                zorder=3,
                label="other front paths" if k == 0 else "_nolegend_",
                gid="front-path",
            )
        for name, row in extremes.items():
            o = f[row]
            draw_path(
                ax,
                scenario,
                all_pts[row],
                label=f"{name}: length {o[0]:.1f}, rd_back {o[1]:.0f}, 1/$d_{{min}}$ {o[2]:.2f}",
                color=EXTREME_COLORS[name],
                markers=False,
                mark_nearest=name == "safest",
            )
        ax.set_title("Paths of the front: the extremes in colour", fontsize=11)
        _legend_below(ax, ncol=1)
    name = f"{plain(scenario.name)}: " if scenario is not None else ""
    fig.suptitle(
        title or f"{name}Pareto front of length, smoothness and safety (all minimised)", fontsize=13
    )
    return fig


def result_figure(result: Mapping[str, Any], scenario: Scenario | None = None) -> Figure:
    """Redraw a saved result (`SolveResult.to_dict()`, or a planner's `PlanResult.to_dict()`):
    its path as in `path_figure`, titled with scenario, algorithm, seed, fitness and metrics,
    and — when the result has a history — its convergence beside it. The result's reference
    is drawn dashed: the shortest path at the path's own clearance, else (a colliding path has
    none) the shortest collision-free path. Without `scenario`, the embedded `scenario_spec` is
    used."""
    if scenario is None:
        if "scenario_spec" not in result:
            raise ValueError("the result embeds no scenario_spec: pass the scenario")
        scenario = Scenario.from_dict(result["scenario_spec"])
    optimal = result.get("optimal_path")
    optimal_label = "shortest collision-free path"
    if result.get("optimal_path_same_clearance"):
        optimal = result["optimal_path_same_clearance"]
        optimal_label = f"shortest path at clearance {result['reference_clearance']:.2f}"
    history = result.get("history") or []
    algo = str(result.get("algorithm", "?")).upper()
    label = f"{plain(algo)} path"
    if "planner" in result:  # navopt.planners
        what = "path planned by"
    elif result.get("stop_reason") == "tuned field":  # navopt go (navopt.tuning.tuned.answer)
        what, label = "path of the field tuned by", "the tuned field's path"
    else:
        what = "best path of"
    heading = f"{plain(str(result.get('scenario', scenario.name)))}: {what} {plain(algo)}"
    if "seed" in result:
        heading += f" (seed {result['seed']})"
    if history:
        fig = _new_figure((13.5, 7.6))
        left, right = fig.subfigures(1, 2, width_ratios=[1.25, 1.0])
        ax_path, ax_conv = left.add_subplot(), right.add_subplot()
    else:
        fig = _new_figure(WORKSPACE_SIZE)
        ax_path, ax_conv = fig.add_subplot(), None
    _path_panel(
        ax_path,
        scenario,
        result["path"],
        heading=heading,
        params=result.get("params"),
        fitness=result.get("fitness"),
        metrics=result.get("metrics"),
        optimal=optimal,
        optimal_label=optimal_label,
        label=label,
    )
    if ax_conv is not None:
        ylabel = (
            "least length f1 of a feasible path so far"
            if result.get("multi_objective")
            else "best fitness so far (eq. 12)"
        )
        draw_convergence(ax_conv, {algo: history}, x="evaluations", ylabel=ylabel)
        facts = [f"{len(history)} generations"]
        if "evaluations" in result:
            facts.append(f"{result['evaluations']} evaluations")
        if "stop_reason" in result:
            facts.append(f"stop: {result['stop_reason']}")
        if "time_s" in result:
            facts.append(f"{result['time_s']:.2f} s")
        ax_conv.set_title("Convergence\n" + ", ".join(facts), fontsize=11)
        ax_conv.set_box_aspect(0.8)
    return fig


# --------------------------------------------------------------------------------------------
# A study's figures (navopt.report writes them): plain matplotlib Figures, no pyplot


def _panels(n: int, size=(4.6, 4.2)) -> tuple[Figure, list]:
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(size[0] * cols, size[1] * rows + 0.6), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel().tolist()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes[:n]


def boxplot_figure(
    rows: Sequence[Mapping[str, Any]], scenarios: Sequence[str], algorithms: Sequence[str]
) -> Figure:
    """Fitness of the ok runs per algorithm, one panel per scenario, runs as dots."""
    fig, axes = _panels(len(scenarios))
    rng = np.random.default_rng(0)  # jitter of the dots only
    for ax, scenario in zip(axes, scenarios, strict=True):
        data = [fitness_of(ok_runs(rows, scenario, a)) for a in algorithms]
        present = [k for k, d in enumerate(data) if len(d)]
        if present:
            ax.boxplot(
                [data[k] for k in present],
                positions=[k + 1 for k in present],
                widths=0.55,
                showmeans=True,
                medianprops={"color": "black"},
                meanprops={"marker": "^", "markerfacecolor": "white", "markeredgecolor": "black"},
            )
        for k, d in enumerate(data):
            ax.scatter(
                k + 1 + rng.uniform(-0.12, 0.12, len(d)),
                d,
                s=14,
                color=series_color(k),
                alpha=0.75,
                zorder=3,
            )
        ax.set_xticks(range(1, len(algorithms) + 1), [plain(a.upper()) for a in algorithms])
        ax.set_title(f"{plain(scenario)} ({sum(map(len, data))} runs)")
        ax.set_ylabel("fitness (eq. 12, lower is better)")
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle("Fitness of each run per algorithm\n(box: quartiles, line: median, △: mean)")
    return fig


def study_convergence_figure(
    rows: Sequence[Mapping[str, Any]], scenarios: Sequence[str], algorithms: Sequence[str]
) -> Figure:
    """Mean best-so-far fitness against evaluations with a quartile band, per algorithm (as
    `navopt.plot.convergence_figure`); one panel per scenario. `rows` carry their parsed result
    (`with_result=True`)."""
    fig, axes = _panels(len(scenarios), size=(5.2, 4.2))
    for ax, scenario in zip(axes, scenarios, strict=True):
        runs = {
            algo.upper(): [r["result"].get("history") or [] for r in ok_runs(rows, scenario, algo)]
            for algo in algorithms
        }
        draw_convergence(
            ax,
            {name: histories for name, histories in runs.items() if histories},
            ylabel="best fitness so far (log scale)",
        )
        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
        ax.yaxis.set_minor_formatter(FormatStrFormatter("%g"))
        ax.tick_params(axis="y", which="minor", labelsize=7.5)
        ax.set_title(plain(scenario))
    fig.suptitle("Convergence: best fitness found so far")
    return fig


def _path_of(run: Mapping[str, Any]) -> np.ndarray:
    return np.asarray(run["result"]["path"], dtype=float)


def _headline(run: Mapping[str, Any]) -> str:
    """What a best run scored: an algorithm its fitness, a planner its length ratio."""
    if run.get("kind", "algorithm") == "planner":
        return f"length ratio {shown(run['result'].get('length_ratio'), '.3f')}"
    return f"f* = {run['fitness']:.3f}"


def best_paths_figure(
    rows: Sequence[Mapping[str, Any]],
    scenarios: Mapping[str, Scenario],
    algorithms: Sequence[str],
) -> Figure:
    """The path of each algorithm's and planner's best run (columns) in each scenario (rows):
    an algorithm's least-fitness run, a planner's shortest successful one."""
    names = list(scenarios)
    n_rows, n_cols = len(names), len(algorithms)
    fig = Figure(figsize=(4.3 * n_cols, 4.3 * n_rows + 0.5), layout="constrained")
    axes = fig.subplots(n_rows, n_cols, squeeze=False)
    for i, name in enumerate(names):
        scenario = scenarios[name]
        for j, algo in enumerate(algorithms):
            ax = axes[i, j]
            best = best_run(ok_runs(rows, name, algo), kind_of(rows, algo))
            draw_workspace(ax, scenario)
            if best is None:
                ax.set_title(f"{plain(name)} / {plain(algo.upper())}: no run to show")
                continue
            drawn = draw_path(ax, scenario, _path_of(best), color=series_color(j), markers=False)
            steps = scenario.max_steps if best.get("kind", "algorithm") == "algorithm" else None
            ax.set_title(
                f"{plain(name)} / {plain(algo.upper())}: {_headline(best)}\n"
                f"run {best['run']} (seed {best['seed']})\n{outcome(drawn, steps)}",
                fontsize=9.5,
            )
    fig.suptitle("Best path of each algorithm and planner per scenario")
    return fig


def overlay_figure(
    rows: Sequence[Mapping[str, Any]],
    scenarios: Mapping[str, Scenario],
    names: Sequence[str],
) -> Figure:
    """Each scenario's best paths (as in `best_paths_figure`) overlaid in one panel, one colour
    per algorithm or planner, the legend naming each with its length ratio and d_min."""
    fig, axes = _panels(len(scenarios), size=(5.4, 5.6))
    for ax, (scenario_name, scenario) in zip(axes, scenarios.items(), strict=True):
        best = {n: best_run(ok_runs(rows, scenario_name, n), kind_of(rows, n)) for n in names}
        paths = [_path_of(run) for run in best.values() if run is not None]
        draw_workspace(ax, scenario, extent=np.vstack(paths) if paths else None)
        for k, (name, run) in enumerate(best.items()):
            if run is None:
                ax.plot([], [], color=series_color(k), label=f"{plain(name)}: no successful run")
                continue
            result = run["result"]
            label = (
                f"{plain(name)}: ratio {shown(result.get('length_ratio'), '.3f')}, "
                f"$d_{{min}}$ {shown(result['metrics'].get('d_min'), '.3f')}"
            )
            if not succeeded(run):
                label += " (failed)"
            draw_path(
                ax,
                scenario,
                _path_of(run),
                label=label,
                color=series_color(k),
                markers=False,
                mark_nearest=False,
            )
        ax.legend(
            loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=1, fontsize=8, frameon=False
        )
        ax.set_title(plain(scenario_name))
    fig.suptitle(
        "Best path of each algorithm and planner\n(ratio: length over the clearance-0 optimum)"
    )
    return fig


def series_color(k: int) -> str:
    """The k-th series colour, cycling."""
    return SERIES_COLORS[k % len(SERIES_COLORS)]


def plain(text: str) -> str:
    """A user's text (a scenario's or an algorithm's name) as matplotlib shows it verbatim:
    between two `$` it would read mathematics (`$\\x$` ended the figure in an error)."""
    return text.replace("$", r"\$")


def shown(value, spec: str) -> str:
    """`value` in `spec`, or a dash where there is none (None, inf, nan)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return format(value, spec)


def figure_format(path: str | FilePath) -> str:
    """The format `save` writes to `path`, from its suffix; ValueError if it is none of FORMATS."""
    target = FilePath(path)
    fmt = target.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise ValueError(
            f"{target}: unsupported figure format {target.suffix!r} "
            f"(use {', '.join('.' + f for f in FORMATS)})"
        )
    return fmt


def save(fig: Figure, path: str | FilePath, *, dpi: int = 150) -> None:
    """Write `fig` to `path` (png, svg or pdf, from the suffix) atomically — via a temporary file
    beside it, then os.replace, so an existing file is replaced only on success — and close it."""
    target = FilePath(path)
    fmt = figure_format(target)
    try:
        with atomic_path(target) as tmp:
            fig.savefig(tmp, format=fmt, dpi=dpi)
    finally:  # a figure from pyplot stays registered there until pyplot closes it
        if "matplotlib.pyplot" in sys.modules:
            sys.modules["matplotlib.pyplot"].close(fig)
        fig.clear()
