"""Figures (navopt.plot): each one carries the artists a reader relies on, and `save` is atomic.

Geometry the figures mark (the ◆ nearest point, the D1/D2 bands) is checked against Shapely and
navopt's own metrics, not against the plotting code.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import shapely  # noqa: E402
from conftest import SCENARIO_DIR, build  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402
from matplotlib.text import Text  # noqa: E402

import navopt  # noqa: E402
from navopt import FieldParams, plot  # noqa: E402
from navopt.algorithms.termination import StopRule
from navopt.evaluation.problem import evaluate  # noqa: E402

# Parameters near an HGSA optimum for env3 (a clean path) and poor ones (it runs into the L).
GOOD = FieldParams(q_goal=8.23, k1=8.3, q_obstacle=7.3, k2=2.19, d1=0.633, d2=1.354, step=0.4534)
POOR = FieldParams(q_goal=5, k1=5, q_obstacle=0.1, k2=0.1, d1=0.1, d2=0.5, step=1.0)


@pytest.fixture(scope="module")
def env3():
    return navopt.Scenario.load(SCENARIO_DIR / "env3.json")


@pytest.fixture(scope="module")
def good_path(env3):
    path = navopt.navigate(env3, GOOD)
    assert path.reached and not path.collision, "precondition: GOOD gives a clean path in env3"
    return path


@pytest.fixture(scope="module")
def poor_path(env3):
    path = navopt.navigate(env3, POOR)
    assert path.collision, "precondition: POOR collides in env3"
    return path


@pytest.fixture(scope="module")
def result_doc(env3):
    """A result file as `navopt solve --out` writes it (through JSON and back)."""
    result = navopt.solve(env3, "hgsa", seed=0, stop=StopRule(max_evals=150))
    doc = {**result.to_dict(), "scenario_spec": env3.to_dict()}
    return json.loads(json.dumps(doc))


def by_gid(fig: Figure, gid: str) -> list:
    return [a for a in fig.findobj() if a.get_gid() == gid]


def only(fig: Figure, gid: str):
    found = by_gid(fig, gid)
    assert len(found) == 1, f"expected one artist {gid!r}, found {len(found)}"
    return found[0]


def render(fig: Figure):
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


def titles(fig: Figure) -> str:
    parts = [ax.get_title() for ax in fig.axes]
    parts += [f._suptitle.get_text() for f in [fig, *fig.subfigs] if f._suptitle is not None]
    return "\n".join(parts)


def legend_texts(fig: Figure) -> str:
    legends = [*fig.legends, *(s for f in fig.subfigs for s in f.legends)]
    legends += [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return "\n".join(t.get_text() for lg in legends for t in [lg.get_title(), *lg.get_texts()])


def workspace_axes(fig: Figure) -> list:
    return [ax for ax in fig.axes if any(a.get_gid() == "bounds" for a in ax.patches)]


# --------------------------------------------------------------------------------------------


def test_an_obstacle_with_a_hole_is_drawn_with_the_hole_empty():
    shell = [[5, 5], [35, 5], [35, 35], [5, 35]]
    hole = [[10, 10], [30, 10], [30, 30], [10, 30]]
    scenario = navopt.Scenario.from_dict(
        {
            "name": "court",
            "bounds": [0, 0, 40, 40],
            "start": [2, 2],
            "goal": [20, 20],
            "obstacles": [{"shell": shell, "holes": [hole]}],
        }
    )
    fig = Figure(figsize=(2, 2), dpi=50)
    ax = fig.add_axes((0, 0, 1, 1))
    plot.draw_workspace(ax, scenario)
    ax.set_xlim(0, 40)
    ax.set_ylim(0, 40)
    ax.set_axis_off()
    (patch,) = [p for p in ax.patches if p.get_gid() == "obstacle"]
    shell_ring, hole_ring = patch.get_path().to_polygons()
    assert shapely.Polygon(shell_ring, [hole_ring]).equals(scenario.obstacles[0])
    for artist in ax.get_children():  # the obstacle's fill alone: no markers, labels or frame
        if artist is not patch and hasattr(artist, "set_visible"):
            artist.set_visible(False)
    patch.set_visible(True)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    pixels = np.asarray(canvas.buffer_rgba())[..., :3]
    face = np.round(255 * np.asarray(matplotlib.colors.to_rgb(plot.OBSTACLE_FACE)))
    ring, centre = pixels[50, 17], pixels[50, 50]  # x = 6.8 (in the shell), x = 20 (the hole)
    assert np.abs(ring - face).max() <= 2 and centre.min() >= 250


def test_draw_workspace_has_obstacles_frame_start_goal_and_tolerance(env3):
    fig = Figure()
    ax = fig.add_subplot()
    plot.draw_workspace(ax, env3)

    obstacles = [p for p in ax.patches if p.get_gid() == "obstacle"]
    assert len(obstacles) == len(env3.obstacles)
    for patch, poly in zip(obstacles, env3.obstacles, strict=True):
        assert patch.get_fill()
        (ring,) = patch.get_path().to_polygons()
        assert shapely.Polygon(ring).equals(poly)
    (frame,) = [p for p in ax.patches if p.get_gid() == "bounds"]
    assert isinstance(frame, Rectangle)
    xmin, ymin, xmax, ymax = env3.bounds
    assert (frame.get_x(), frame.get_y(), frame.get_width(), frame.get_height()) == (
        xmin,
        ymin,
        xmax - xmin,
        ymax - ymin,
    )
    (circle,) = [p for p in ax.patches if p.get_gid() == "goal-tolerance"]
    assert isinstance(circle, Circle)
    assert circle.get_radius() == env3.tolerance
    assert tuple(circle.center) == tuple(env3.goal)
    start, goal = only(fig, "start"), only(fig, "goal")
    assert tuple(start.get_xydata()[0]) == tuple(env3.start)
    assert tuple(goal.get_xydata()[0]) == tuple(env3.goal)
    assert only(fig, "label-S").get_text() == "S"
    assert only(fig, "label-G").get_text() == "G"
    assert ax.get_aspect() == 1.0
    assert "workspace units" in ax.get_xlabel() and "workspace units" in ax.get_ylabel()
    lo, hi = ax.get_xlim()
    assert lo < xmin and hi > xmax  # the frame is inside the view


def test_path_figure_marks_the_nearest_point_and_titles_fitness(env3, good_path):
    fig = plot.path_figure(env3, good_path.points, fitness=123.456, params=GOOD)

    path_line = only(fig, "path")
    np.testing.assert_array_equal(path_line.get_xydata(), good_path.points)
    assert path_line.get_marker() == "d"  # small diamonds, one per step, as in the paper

    # ◆ at the point of the path nearest to an obstacle, at distance d_min.
    nearest = only(fig, "nearest")
    assert isinstance(nearest, Line2D) and nearest.get_marker() == "D"
    xy = nearest.get_xydata()[0]
    blocked = shapely.union_all(env3.obstacles)
    d_min = navopt.measure(env3, good_path)["d_min"]
    assert shapely.Point(xy).distance(blocked) == pytest.approx(d_min, rel=1e-9)
    assert shapely.LineString(good_path.points).distance(shapely.Point(xy)) < 1e-9
    link = only(fig, "nearest-link").get_xydata()
    np.testing.assert_allclose(link[0], xy)
    assert shapely.Point(link[1]).distance(blocked.boundary) < 1e-9
    assert np.hypot(*(link[1] - link[0])) == pytest.approx(d_min, rel=1e-9)
    assert not by_gid(fig, "collision")

    ax = workspace_axes(fig)[0]
    assert len([p for p in ax.patches if p.get_gid() == "obstacle"]) == len(env3.obstacles)
    title = ax.get_title()
    assert "fitness 123.46" in title
    metrics = navopt.measure(env3, good_path)
    assert f"length {metrics['length']:.2f}" in title
    assert f"rd_back {metrics['rd_back']}" in title
    legend = legend_texts(fig)
    assert "reached the goal in 126 steps, collision-free" in legend
    assert "$S_w$ 0.453" in legend  # the parameters are on the figure
    assert not by_gid(fig, "optimal")


def test_the_nearest_point_is_where_d_min_is_counted_walls_too_in_the_guided_model(env3):
    """The guided model's d_min counts the bounds' walls: the ◆ sat by the nearest obstacle
    while its label gave the distance to a wall."""
    points = np.array([[0.5, 25.0], [5.0, 25.0]])  # 0.5 from the left wall, farther from all else
    to_obstacles = shapely.LineString(points).distance(shapely.union_all(env3.obstacles))
    assert to_obstacles > 0.5
    for model, d_min in (("guided", 0.5), ("paper", to_obstacles)):
        scenario = env3.with_model(model)
        on_path, on_what, said = plot.summarise(scenario, points).nearest
        assert said == pytest.approx(d_min, rel=1e-9)
        assert np.hypot(*(on_what - on_path)) == pytest.approx(d_min, rel=1e-9)
    guided = env3.with_model("guided")
    np.testing.assert_allclose(plot.summarise(guided, points).nearest[:2], [[0.5, 25], [0, 25]])
    assert "obstacles and walls" in legend_texts(plot.path_figure(guided, points))


def test_path_figure_computes_the_fitness_from_params(env3, good_path):
    fig = plot.path_figure(env3, good_path, params=GOOD.to_dict())
    want = float(evaluate(env3, GOOD.to_array()).fitness[0])
    assert f"fitness {want:.2f}" in workspace_axes(fig)[0].get_title()


def test_path_figure_draws_the_optimum_dashed(env3, good_path):
    optimal = np.array([env3.start, (17.0, 10.0), (27.0, 28.0), env3.goal], dtype=float)
    fig = plot.path_figure(env3, good_path, optimal=optimal, label="HGSA path")
    line = only(fig, "optimal")
    assert line.get_linestyle() == "--"
    np.testing.assert_array_equal(line.get_xydata(), optimal)
    assert "HGSA path" in legend_texts(fig)


def test_legend_is_outside_the_workspace(env3, good_path):
    fig = plot.path_figure(env3, good_path, params=GOOD)
    renderer = render(fig)
    ax = workspace_axes(fig)[0]
    (legend,) = fig.legends
    assert not legend.get_window_extent(renderer).overlaps(ax.get_window_extent(renderer))


def test_a_colliding_path_shows_where_it_hit(env3, poor_path):
    fig = plot.path_figure(env3, poor_path, params=POOR)
    hit = only(fig, "collision").get_xydata()[0]
    blocked = shapely.union_all(env3.obstacles)
    assert shapely.Point(hit).distance(blocked) < 1e-9
    # it is the first contact along the path: the path before it stays clear of obstacles
    k = int(np.argmin(np.hypot(*(poor_path.points - hit).T)))
    before = np.vstack([poor_path.points[: max(k - 1, 1)]])
    assert shapely.MultiPoint(before).distance(blocked) > 0
    assert not by_gid(fig, "nearest")  # d_min = 0: nothing to mark
    assert "collided" in legend_texts(fig)


def test_comparison_figure_has_two_titled_panels(env3, poor_path, good_path):
    fig = plot.comparison_figure(env3, poor_path, good_path.points, params=(POOR, GOOD))
    axes = workspace_axes(fig)
    assert len(axes) == 2
    for ax in axes:
        assert len([p for p in ax.patches if p.get_gid() == "obstacle"]) == len(env3.obstacles)
        assert ax.get_aspect() == 1.0
    poor_title, good_title = (ax.get_title() for ax in axes)
    assert poor_title.startswith("(a) Poor parameters") and "collided" in poor_title
    assert good_title.startswith("(b) Optimised parameters")
    assert "reached the goal in 126 steps, collision-free" in good_title
    assert "fitness" in poor_title and "fitness" in good_title
    np.testing.assert_array_equal(by_gid(fig, "path")[0].get_xydata(), poor_path.points)
    np.testing.assert_array_equal(by_gid(fig, "path")[1].get_xydata(), good_path.points)


def test_field_figure_has_streamlines_colourbar_bands_and_path(env3, good_path):
    fig = plot.field_figure(env3, GOOD, grid=15)
    assert isinstance(only(fig, "streamlines"), LineCollection)
    assert any("log$_{10}$ |E|" in ax.get_ylabel() for ax in fig.axes)  # the colourbar
    blocked = shapely.union_all(env3.obstacles)
    for band, dist in (("D1", GOOD.d1), ("D2", GOOD.d2)):
        lines = by_gid(fig, f"band-{band}")
        assert len(lines) >= len(env3.obstacles)
        for line in lines:
            assert line.get_linestyle() != "-"
            dists = shapely.distance(shapely.points(line.get_xydata()), blocked)
            assert dists.max() <= dist + 1e-9
            # every outline vertex lies at the band's distance from its own obstacle
            mine = min(
                env3.obstacles, key=lambda p: p.distance(shapely.Point(line.get_xydata()[0]))
            )
            np.testing.assert_allclose(
                shapely.distance(shapely.points(line.get_xydata()), mine), dist, rtol=1e-6
            )
    assert "$D_1$ = 0.633" in legend_texts(fig) and "$D_2$ = 1.35" in legend_texts(fig)
    np.testing.assert_array_equal(only(fig, "path").get_xydata(), good_path.points)
    ax = workspace_axes(fig)[0]
    assert len([p for p in ax.patches if p.get_gid() == "obstacle"]) == len(env3.obstacles)


def test_field_figure_without_obstacles(empty):
    fig = plot.field_figure(empty, GOOD, grid=12, path_points=np.array([[0.0, 0.0], [1, 1]]))
    assert not by_gid(fig, "band-D1") and not by_gid(fig, "nearest")
    assert only(fig, "path").get_xydata().shape == (2, 2)


HISTORY = [
    {"generation": 1, "evaluations": 50, "best": 10.0},
    {"generation": 2, "evaluations": 100, "best": 8.0},
    {"generation": 3, "evaluations": 150, "best": 7.0},
]


def test_convergence_figure_one_run_per_algorithm():
    other = [dict(row, best=row["best"] + 1) for row in HISTORY]
    fig = plot.convergence_figure({"HGSA": HISTORY, "GA": other}, x="generation")
    lines = by_gid(fig, "convergence")
    assert len(lines) == 2
    np.testing.assert_array_equal(lines[0].get_xydata(), [[1, 10], [2, 8], [3, 7]])
    (ax,) = fig.axes
    assert ax.get_xlabel() == "generation" and "best fitness" in ax.get_ylabel()
    assert ax.get_title()
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["HGSA", "GA"]


def test_convergence_figure_runs_mean_and_band():
    short = [{"generation": 1, "evaluations": 50, "best": 12.0}]  # stopped early: keeps 12
    fig = plot.convergence_figure({"SA": [HISTORY, short]})
    (mean,) = by_gid(fig, "convergence")
    np.testing.assert_allclose(mean.get_xydata(), [[50, 11], [100, 10], [150, 9.5]])
    assert isinstance(only(fig, "convergence-band"), PolyCollection)
    assert "mean of 2 runs" in legend_texts(fig)
    assert fig.axes[0].get_xlabel() == "evaluations"


def test_convergence_figure_tolerates_no_feasible_yet_and_rejects_bad_axis():
    rows = [dict(HISTORY[0], best=float("inf")), *HISTORY[1:]]
    fig = plot.convergence_figure({"NSGA2": rows})
    assert np.isnan(only(fig, "convergence").get_ydata()[0])
    with pytest.raises(ValueError, match="x must be"):
        plot.convergence_figure({"GA": HISTORY}, x="time")


FRONT = np.array(
    [
        [50.0, 9.0, 2.0],  # shortest
        [55.0, 2.0, 1.5],  # smoothest
        [62.0, 5.0, 0.5],  # safest
        [56.0, 2.0, 1.0],  # as smooth as row 1 but longer
    ]
)


def test_front_figure_scatter_panels_and_extremes_without_paths():
    fig = plot.front_figure(FRONT)
    assert len(fig.axes) == 3
    assert [ax.get_xlabel().split()[0] for ax in fig.axes] == ["length", "length", "smoothness"]
    assert [ax.get_ylabel().split()[0] for ax in fig.axes] == ["smoothness", "safety", "safety"]
    first = fig.axes[0]
    for name, row in (("shortest", 0), ("smoothest", 1), ("safest", 2)):
        (marker,) = [c for c in first.collections if c.get_gid() == f"extreme-{name}"]
        np.testing.assert_array_equal(marker.get_offsets()[0], FRONT[row, :2])
    assert "Pareto front" in titles(fig)
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        plot.front_figure(FRONT[:, :2])


def test_front_figure_with_paths(env3, good_path, poor_path):
    paths = [good_path.points, poor_path.points, good_path.points[::2], poor_path.points[:10]]
    fig = plot.front_figure(FRONT, paths=paths, scenario=env3)
    (ax,) = workspace_axes(fig)
    assert len([p for p in ax.patches if p.get_gid() == "obstacle"]) == len(env3.obstacles)
    drawn = [line.get_xydata() for line in by_gid(fig, "path")]
    assert len(drawn) == 3  # shortest, smoothest, safest in colour
    np.testing.assert_array_equal(drawn[0], paths[0])
    np.testing.assert_array_equal(drawn[2], paths[2])
    assert len(by_gid(fig, "front-path")) == len(FRONT)
    assert "env3" in titles(fig)
    with pytest.raises(ValueError, match="paths"):
        plot.front_figure(FRONT, paths=paths[:2], scenario=env3)


def test_result_figure_redraws_a_saved_result(result_doc):
    fig = plot.result_figure(result_doc)  # the scenario comes from scenario_spec
    np.testing.assert_allclose(only(fig, "path").get_xydata(), result_doc["path"])
    ax = workspace_axes(fig)[0]
    assert f"fitness {result_doc['fitness']:.2f}" in ax.get_title()
    assert "HGSA" in ax.get_title() and "seed 0" in ax.get_title()
    conv = only(fig, "convergence")
    np.testing.assert_allclose(
        conv.get_xydata(), [[r["evaluations"], r["best"]] for r in result_doc["history"]]
    )
    assert result_doc["stop_reason"] in titles(fig)
    reference = only(fig, "optimal")  # the optimum at the path's clearance, dashed
    np.testing.assert_allclose(reference.get_xydata(), result_doc["optimal_path_same_clearance"])
    assert reference.get_linestyle() == "--" and "clearance" in reference.get_label()
    collided = {**result_doc, "optimal_path_same_clearance": None}  # a colliding path's result
    reference = only(plot.result_figure(collided), "optimal")
    np.testing.assert_allclose(reference.get_xydata(), result_doc["optimal_path"])
    assert reference.get_label().startswith("shortest collision-free path")


def test_dollars_in_a_name_are_shown_as_typed_not_read_as_mathematics(env3, result_doc):
    """A scenario or algorithm name is the user's text: `$\\x$` ended the figure in a
    mathtext error (exit 1) and `$5 to $10` lost its spaces to italics."""
    odd = "maze $\\x$ $5 to $10"
    spec = {**result_doc["scenario_spec"], "name": odd}
    doc = {**result_doc, "scenario": odd, "algorithm": "$\\frac{a}{b}$", "scenario_spec": spec}
    scenario = navopt.Scenario.from_dict(spec)
    figures = [
        plot.result_figure(doc),
        plot.path_figure(scenario, navopt.navigate(scenario, GOOD), params=GOOD),
        plot.field_figure(scenario, GOOD, grid=8),
    ]
    for fig in figures:
        FigureCanvasAgg(fig).draw()  # renders every text: a mathtext error would raise here
        assert any(odd in text.get_text().replace("\\$", "$") for text in fig.findobj(Text))
    texts = [t.get_text() for t in figures[0].findobj(Text)]
    assert any(t.startswith("\\$\\FRAC{A}{B}\\$ path") for t in texts)  # escaped once


def test_result_figure_without_history_or_spec(env3, result_doc):
    doc = {k: v for k, v in result_doc.items() if k not in ("history", "scenario_spec")}
    fig = plot.result_figure(doc, env3)
    assert len(fig.axes) == 1 and not by_gid(fig, "convergence")
    with pytest.raises(ValueError, match="scenario_spec"):
        plot.result_figure(doc)


def all_figures(env3, good_path, poor_path, result_doc):
    escaping = np.array([[2.0, 2.0], [10, 5], [30, -20], [50, -5]])
    return {
        "path": plot.path_figure(env3, good_path, params=GOOD),
        "escaping": plot.path_figure(env3, escaping, title="leaves the bounds"),
        "comparison": plot.comparison_figure(env3, poor_path, good_path, params=(POOR, GOOD)),
        "field": plot.field_figure(env3, GOOD, grid=12),
        "convergence": plot.convergence_figure({"GA": [HISTORY, HISTORY[:2]]}),
        "front": plot.front_figure(FRONT, paths=[good_path] * 4, scenario=env3),
        "result": plot.result_figure(result_doc),
    }


def test_every_figure_keeps_its_text_on_the_page(env3, good_path, poor_path, result_doc):
    for name, fig in all_figures(env3, good_path, poor_path, result_doc).items():
        box = fig.get_tightbbox(render(fig))
        width, height = fig.get_size_inches()
        assert box.x0 >= 0 and box.y0 >= 0, name
        assert box.x1 <= width and box.y1 <= height, name
        for ax in workspace_axes(fig):
            assert ax.get_aspect() == 1.0, name


def test_a_path_leaving_the_bounds_is_shown_and_marked(env3):
    pts = np.array([[2.0, 2.0], [10, 5], [30, -20]])
    fig = plot.path_figure(env3, pts)
    ax = workspace_axes(fig)[0]
    assert ax.get_ylim()[0] <= -10  # the view follows it (up to a quarter of the workspace)
    hit = only(fig, "collision").get_xydata()[0]
    assert hit[1] == pytest.approx(0.0, abs=1e-9)  # where it crossed y = 0


def test_a_path_leaving_the_bounds_of_an_empty_workspace(empty):
    pts = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, empty.bounds[3] + 5.0]])
    fig = plot.path_figure(empty, pts)
    hit = only(fig, "collision").get_xydata()[0]
    np.testing.assert_allclose(hit, [1.0, empty.bounds[3]])
    assert not by_gid(fig, "nearest")


def test_single_point_path(env3):
    fig = plot.path_figure(env3, [env3.start])
    assert only(fig, "path").get_xydata().shape == (1, 2)
    assert only(fig, "nearest")
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        plot.path_figure(env3, np.zeros((3, 3)))


# --------------------------------------------------------------------------------------------
# save


def small_figure() -> Figure:
    scenario = build(
        [[[1, 1], [2, 1], [2, 2]]], start=(0.5, 0.5), goal=(3.5, 3.5), bounds=[0, 0, 4, 4]
    )
    return plot.path_figure(scenario, [[0.5, 0.5], [2.5, 0.8], [3.4, 3.4]])


def leftovers(directory: Path, keep: set[str]) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name not in keep)


@pytest.mark.parametrize(
    ("suffix", "magic"), [(".png", b"\x89PNG"), (".svg", b"<?xml"), (".pdf", b"%PDF")]
)
def test_save_writes_the_format_of_the_suffix(tmp_path, suffix, magic):
    fig = small_figure()
    target = tmp_path / f"figure{suffix}"
    plot.save(fig, target)
    data = target.read_bytes()
    assert data.startswith(magic) and len(data) > 1000
    assert leftovers(tmp_path, {target.name}) == []
    assert not fig.axes  # the figure was closed
    assert os.stat(target).st_mode & 0o044  # readable by others as a plain file would be


def test_save_replaces_an_existing_file(tmp_path):
    target = tmp_path / "figure.png"
    target.write_bytes(b"old")
    plot.save(small_figure(), target)
    assert target.read_bytes().startswith(b"\x89PNG")
    assert leftovers(tmp_path, {target.name}) == []


def test_save_keeps_the_old_file_when_drawing_fails(tmp_path):
    target = tmp_path / "figure.png"
    target.write_bytes(b"old")
    fig = small_figure()

    def broken(path, **kwargs):
        Path(path).write_bytes(b"partial")
        raise RuntimeError("renderer exploded")

    fig.savefig = broken
    with pytest.raises(RuntimeError, match="exploded"):
        plot.save(fig, target)
    assert target.read_bytes() == b"old"
    assert leftovers(tmp_path, {target.name}) == []


def test_save_rejects_an_unknown_format(tmp_path):
    with pytest.raises(ValueError, match="unsupported figure format"):
        plot.save(small_figure(), tmp_path / "figure.jpeg")
    assert leftovers(tmp_path, set()) == []


def test_a_multi_objective_results_convergence_is_labelled_by_what_it_plots(env2):
    """NSGA-II's history is the least feasible length, not eq. 12's fitness: the panel says so."""
    result = navopt.solve(env2, "nsga2", seed=0, stop=StopRule(max_evals=200)).to_dict()
    assert result["multi_objective"] is True
    labels = [ax.get_ylabel() for ax in plot.result_figure(result, env2).axes]
    assert "least length f1 of a feasible path so far" in labels
    single = navopt.solve(env2, "sa", seed=0, stop=StopRule(max_evals=100)).to_dict()
    labels = [ax.get_ylabel() for ax in plot.result_figure(single, env2).axes]
    assert "best fitness so far (eq. 12)" in labels


def test_a_study_figures_title_fits_its_figure(env2):
    """With one scenario the figure is one panel wide: its title must still fit, not be cut at
    the sides (as the box plot's and the overlay's once were)."""
    run = {"scenario": "env2", "algorithm": "ga", "kind": "algorithm", "status": "ok", "run": 0,
           "seed": 0, "fitness": 80.0, "reached": True, "collision": False, "metric_length": 52.0,
           "result": {"path": [list(env2.start), list(env2.goal)], "metrics": {"d_min": 0.5},
                      "length_ratio": 1.01}}  # fmt: skip
    for fig in (
        plot.boxplot_figure([run], ["env2"], ["ga"]),
        plot.overlay_figure([run], {"env2": env2}, ["ga"]),
    ):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        box = fig._suptitle.get_window_extent(canvas.get_renderer())
        assert box.x0 >= 0 and box.x1 <= fig.bbox.width, (box, fig.bbox.width)


@pytest.mark.parametrize("planner", ["ompl-rrtconnect", "ompl-prmstar"])
def test_a_planned_paths_legend_and_title_fit_the_figure(env2, planner):
    """`navopt plan --plot`: a planner's long path label ("OMPL-RRTCONNECT path: reached the goal
    in 7 steps, collision-free") once put two legend columns past both sides of the figure."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from navopt.planners import Budget, plan

    result = plan(env2, planner, clearance=0.5, budget=Budget(iterations=300)).to_dict()
    fig = plot.result_figure(result, env2)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    (legend,) = fig.legends
    boxes = [legend.get_window_extent(renderer)] + [
        a.title.get_window_extent(renderer) for a in fig.axes
    ]
    for box in boxes:
        assert box.x0 >= 0 and box.x1 <= fig.bbox.width, (box, fig.bbox.width)
        assert box.y0 >= 0 and box.y1 <= fig.bbox.height, (box, fig.bbox.height)
    assert any("path: reached the goal" in t.get_text() for t in legend.get_texts())
