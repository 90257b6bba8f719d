"""Map-level tuning (navopt.tuning): queries, the aggregate, the tuned file, `navopt tune` and
`navopt go`."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
from typer.testing import CliRunner

from navopt import navigate, plot
from navopt.algorithms.termination import StopRule
from navopt.cli import app
from navopt.evaluation.problem import evaluate
from navopt.geometry.optimum import REFERENCE_KEYS, optimal_length, shortest_path
from navopt.params import DEFAULT_PARAMS, FieldParams
from navopt.scenario import Scenario
from navopt.tuning import (
    MapTuningProblem,
    TunedField,
    TuningError,
    draw_queries,
    draw_split,
    fingerprint,
    go,
    read_queries,
    read_tuned,
    tune,
)
from navopt.tuning.queries import default_clearance, default_separation

ROOT = Path(__file__).resolve().parents[1]
ENV1 = ROOT / "scenarios" / "env1.json"
ENV2 = ROOT / "scenarios" / "env2.json"
MAZE = ROOT / "scenarios" / "maze.json"
FAST = StopRule(max_evals=200)
NAVOPT = str(Path(sys.executable).with_name("navopt"))  # the installed entry point
runner = CliRunner()


def invoke(*args) -> object:
    return runner.invoke(app, [str(a) for a in args], env={"COLUMNS": "200"})


@pytest.fixture(scope="module")
def env2() -> Scenario:
    return Scenario.load(ENV2)


def _separately(scenario: Scenario, queries, X):
    """Each query as its own scenario file (no shared caches), evaluated on its own."""
    fits, arrived, terms, optima = [], [], [], []
    for start, goal in queries:
        data = {**scenario.to_dict(), "start": list(start), "goal": list(goal)}
        case = Scenario.from_dict(data)
        ev = evaluate(case, X)
        fits.append(ev.fitness)
        terms.append(ev.terms)
        arrived.append(ev.paths.reached & ~ev.collision)
        optima.append(optimal_length(case, 0.0))
    return np.array(fits), np.array(terms), np.array(arrived), np.array(optima)


@pytest.mark.parametrize("path, n", [(ENV2, 4), (MAZE, 2)])
def test_the_aggregate_combines_the_per_query_fitnesses_as_documented(path, n):
    scenario = Scenario.load(path)
    queries = draw_queries(scenario, n, 5)
    rng = np.random.default_rng(0)
    X = scenario.lower + rng.random((12, 7)) * (scenario.upper - scenario.lower)
    fits, terms, arrived, optima = _separately(scenario, queries, X)
    share = arrived.mean(axis=0)
    normalised = (fits / optima[:, None]).mean(axis=0)

    single = MapTuningProblem(scenario, queries)
    F = single.evaluate(X, return_values_of=["F"])[:, 0]
    np.testing.assert_allclose(F, (1 - share) * single.penalty + normalised, rtol=1e-12)
    # P dominates: a row reaching more queries scores below every row reaching fewer
    for a in range(len(X)):
        for b in range(len(X)):
            if share[a] > share[b]:
                assert F[a] < F[b]
    # P bounds every normalised fitness: no row's mean comes near P / N
    assert normalised.max() < single.penalty / n

    multi = MapTuningProblem(scenario, queries, multi_objective=True)
    Fm, G = multi.evaluate(X, return_values_of=["F", "G"])
    length = (terms[:, :, 0] / optima[:, None]).mean(axis=0)
    np.testing.assert_allclose(Fm[:, 0], length, rtol=1e-12)
    np.testing.assert_allclose(Fm[:, 1:], terms[:, :, 1:3].mean(axis=0), rtol=1e-12)
    np.testing.assert_array_equal(G[:, 0], 1 - share)


def test_a_query_copy_shares_the_geometry_and_its_fingerprint(env2):
    case = env2.with_query((30.0, 2.0), (3.0, 20.0))
    assert case.edges is env2.edges and case.edge_grid is env2.edge_grid
    assert (case.start, case.goal) == ((30.0, 2.0), (3.0, 20.0))
    assert fingerprint(case) == fingerprint(env2)
    moved = env2.to_dict()
    moved["obstacles"][0][0] = [6.5, 5]
    assert fingerprint(Scenario.from_dict(moved)) != fingerprint(env2)
    assert fingerprint(env2.with_model("guided")) != fingerprint(env2)


def test_draws_keep_clearance_separation_and_reachability(env2):
    queries = draw_queries(env2, 40, 11)
    clearance, separation = default_clearance(env2), default_separation(env2)
    assert clearance == pytest.approx(min(2.0, env2.tolerance))
    obstacles = shapely.union_all(env2.obstacles)
    xmin, ymin, xmax, ymax = env2.bounds
    points = queries.reshape(-1, 2)
    assert shapely.distance(obstacles, shapely.points(points)).min() >= clearance
    walls = np.min([points[:, 0] - xmin, xmax - points[:, 0], points[:, 1] - ymin,
                    ymax - points[:, 1]])  # fmt: skip
    assert walls >= clearance
    assert np.hypot(*(queries[:, 1] - queries[:, 0]).T).min() >= separation
    for start, goal in queries[:10]:
        case = env2.with_query(start, goal)
        assert shortest_path(case, 0.99 * clearance).length > 0  # reachable keeping c
    np.testing.assert_array_equal(queries, draw_queries(env2, 40, 11))  # reproducible
    assert not np.array_equal(queries, draw_queries(env2, 40, 12))


def test_a_heldout_query_is_never_a_training_query(env2):
    train, heldout = draw_split(env2, 15, 30, 4)
    assert len(train) == 15 and len(heldout) == 30
    assert not {tuple(q.ravel()) for q in train} & {tuple(q.ravel()) for q in heldout}
    # the held-out stream is independent: the first draws of the two differ
    assert not np.array_equal(train[:5], heldout[:5])
    # and a query that the held-out stream would draw is dropped when it is a training one
    again = draw_queries(env2, 15, 4, exclude=train)
    assert not {tuple(q.ravel()) for q in train} & {tuple(q.ravel()) for q in again}
    first = draw_queries(env2, 15, np.random.SeedSequence(4).spawn(2)[1])
    second = draw_split(env2, 0, 15, 4, train=first)[1]
    assert not {tuple(q.ravel()) for q in first} & {tuple(q.ravel()) for q in second}


def test_a_map_without_room_is_refused_in_bounded_time(env2):
    with pytest.raises(TuningError, match="drew only 0 of 3 queries"):
        draw_queries(env2, 3, 0, min_separation=100.0)


def test_a_free_space_whose_buffer_is_over_its_limit_is_refused(env2, monkeypatch):
    monkeypatch.setenv("NAVOPT_MAX_BUFFER_PAIRS", "1")
    why = r"the free space at clearance 0\.5: the obstacles' buffer: .* over the limit of 1 "
    with pytest.raises(TuningError, match=why + r"\(raise with NAVOPT_MAX_BUFFER_PAIRS=N\)"):
        draw_queries(env2, 3, 0, clearance=0.5)


def test_a_query_file_over_the_limit_is_refused_before_the_rest_is_read(tmp_path, monkeypatch):
    monkeypatch.setattr("navopt.tuning.queries.MAX_QUERIES", 3)
    csv = tmp_path / "q.csv"
    csv.write_text("sx,sy,gx,gy\n" + "2,2,38,38\n" * 4 + "not,a,query,row\n")
    with pytest.raises(TuningError, match="q.csv: 4 or more queries: must be 1 to 3$"):
        read_queries(csv)
    js = tmp_path / "q.json"
    js.write_text(json.dumps([[[2, 2], [38, 38]]] * 3 + ["not a query"]))
    with pytest.raises(TuningError, match="q.json: 4 queries: must be 1 to 3$"):
        read_queries(js)


def test_query_files_csv_and_json(tmp_path):
    csv = tmp_path / "q.csv"
    csv.write_text("sx,sy,gx,gy\n2,2,38,38\n30,2,3,20\n")
    good = read_queries(csv)
    assert good.shape == (2, 2, 2) and good[1].tolist() == [[30, 2], [3, 20]]
    js = tmp_path / "q.json"
    js.write_text(json.dumps([[[2, 2], [38, 38]], {"start": [30, 2], "goal": [3, 20]}]))
    np.testing.assert_array_equal(read_queries(js), good)
    cases = {
        "sx,sy,gx\n1,2,3\n": "line 1: the header must be sx,sy,gx,gy",
        "sx,sy,gx,gy\n1,2,3,4\n1,2,x,4\n": "line 3: gx: 'x' is not a number",
        "sx,sy,gx,gy\n1,2,3\n": "line 2: expected 4 numbers",
        "sx,sy,gx,gy\n": "0 queries",
    }
    for text, message in cases.items():
        csv.write_text(text)
        with pytest.raises(TuningError, match=f"q.csv: {message}"):
            read_queries(csv)
    js.write_text(json.dumps([[[2, 2], [38, 38]], {"start": [30, 2]}]))
    with pytest.raises(TuningError, match=r"q.json: \[1\]: expected keys start and goal"):
        read_queries(js)
    js.write_text(json.dumps([[[2, 2], [38, True]]]))
    with pytest.raises(TuningError, match=r"q.json: \[0\].goal: True is not a number"):
        read_queries(js)


@pytest.mark.parametrize("cell", ["5_0", "５", "nan", "0x10", "1e5e3"])
def test_a_csv_number_is_plain_decimal_notation(tmp_path, cell):
    """float() takes more than CSV numbers: 5_0 read as 50, a full-width ５ as 5."""
    csv = tmp_path / "q.csv"
    csv.write_text(f"sx,sy,gx,gy\n1,2,3,4\n2,{cell},38,38\n", encoding="utf-8")
    with pytest.raises(TuningError, match=f"q.csv: line 3: sy: '{cell}' is not a number$"):
        read_queries(csv)
    csv.write_text("sx,sy,gx,gy\n+2, -2.5 ,.5,3.e1\n")
    assert read_queries(csv).tolist() == [[[2, -2.5], [0.5, 30]]]


def test_a_json_query_file_holds_numbers_not_strings(tmp_path):
    js = tmp_path / "q.json"
    js.write_text(json.dumps([[[2, 2], [38, 38]], [["30", 2], [3, 20]]]))
    with pytest.raises(TuningError, match=r"q.json: \[1\].start: '30' is not a number$"):
        read_queries(js)


def test_a_csv_with_a_byte_order_mark_is_read(tmp_path):
    """Excel saves "CSV UTF-8" with one."""
    csv = tmp_path / "q.csv"
    csv.write_text("sx,sy,gx,gy\n2,2,38,38\n", encoding="utf-8-sig")
    assert read_queries(csv).tolist() == [[[2, 2], [38, 38]]]


@pytest.mark.parametrize(
    "text, message",
    [
        ("sx,sy,gx,gy\n2,2,38,38\n", None),
        ("\n [[[2, 2], [38, 38]]]", None),
        ('{"start": [2, 2]}', "top level must be a JSON list"),
        ("sx;sy;gx;gy\n", "line 1: the header must be sx,sy,gx,gy"),
    ],
)
def test_a_query_file_named_neither_csv_nor_json_is_read_by_its_first_character(
    tmp_path, text, message
):
    """`--pairs /dev/stdin < q.csv` was read as JSON, whatever it held."""
    queries = tmp_path / "queries"
    queries.write_text(text)
    if message is None:
        assert read_queries(queries).tolist() == [[[2, 2], [38, 38]]]
    else:
        with pytest.raises(TuningError, match=f"queries: {message}"):
            read_queries(queries)


def test_navopt_go_reads_csv_pairs_from_stdin(tuned_file, tmp_path):
    """Redirected from a file: a pipe is a FIFO, which navopt.limits refuses."""
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("sx,sy,gx,gy\n30,2,3,20\n")
    with pairs.open() as stdin:
        done = subprocess.run(
            [NAVOPT, "go", tuned_file, "--scenario", ENV2, "--pairs", "/dev/stdin", "--json"],
            stdin=stdin,
            capture_output=True,
            text=True,
            check=False,
        )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["path"][0] == [30, 2]


def test_navopt_go_reads_pairs_piped_to_it_with_a_dash(tuned_file):
    """`--pairs -` is standard input, a pipe included (a FIFO named as a file is refused)."""
    csv_text = "sx,sy,gx,gy\n30,2,3,20\n2,2,38,38\n"
    for text in (csv_text, "[[[30, 2], [3, 20]], [[2, 2], [38, 38]]]"):
        done = subprocess.run(
            [NAVOPT, "go", tuned_file, "--scenario", ENV2, "--pairs", "-", "--json"],
            input=text, capture_output=True, text=True, check=False,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        assert [json.loads(line)["path"][0] for line in done.stdout.splitlines()] == [
            [30, 2],
            [2, 2],
        ]
    done = subprocess.run(
        [NAVOPT, "go", tuned_file, "--scenario", ENV2, "--pairs", "-"],
        input=csv_text.replace("30,2", "3_0,2"), capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert done.returncode == 2 and done.stderr.startswith("error: stdin: line 2: sx: '3_0'")


def test_the_same_seed_gives_the_same_tuned_file(env2, tmp_path):
    train, heldout = draw_split(env2, 3, 3, 2)
    first = tune(env2, train, "hgsa", seed=2, stop=FAST, heldout=heldout).field
    second = tune(env2, train, "hgsa", seed=2, stop=FAST, heldout=heldout).field
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    first.write(a)
    second.write(b)
    assert a.read_bytes() == b.read_bytes()
    assert read_tuned(a).to_dict() == first.to_dict()
    other = tune(env2, train, "hgsa", seed=3, stop=FAST, heldout=heldout).field
    assert other.params != first.params
    figures = first.figures["heldout"]
    assert figures["queries"] == 3 and figures["success"] == np.mean(figures["arrived"])


def test_navopt_tune_twice_writes_the_same_file(tmp_path):
    outs = [tmp_path / "one.json", tmp_path / "two.json"]
    for out in outs:
        done = subprocess.run(
            [NAVOPT, "tune", str(ENV2), "--queries", "3",
             "--heldout", "2", "--max-evals", "150", "--seed", "7", "--out", str(out)],
            capture_output=True, text=True, timeout=120, check=False,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
    assert outs[0].read_bytes() == outs[1].read_bytes()
    data = json.loads(outs[0].read_text())
    assert data["kind"] == "navopt-tuned-field" and data["evaluations"] >= 150
    assert len(data["queries"]["training"]) == 3 and len(data["queries"]["heldout"]) == 2


@pytest.fixture(scope="module")
def tuned_file(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("tune") / "tuned.json"
    res = invoke("tune", ENV2, "--queries", "3", "--heldout", "2", "--max-evals", "150",
                 "--seed", "1", "--out", out, "--json")  # fmt: skip
    assert res.exit_code == 0, res.output
    document = json.loads(res.stdout)
    assert set(document["latency"]) == {"training", "heldout"}
    return out


def test_navopt_go_gives_the_path_navigate_gives(tuned_file, env2, tmp_path):
    out = tmp_path / "r.json"
    res = invoke("go", tuned_file, "--scenario", ENV2, "--start", "30,2", "--goal", "3,20",
                 "--out", out)  # fmt: skip
    assert res.exit_code == 0, res.output
    result = json.loads(out.read_text())
    params = FieldParams.from_dict(result["params"])
    assert params == read_tuned(tuned_file).params
    case = env2.with_query((30, 2), (3, 20))
    path = navigate(case, params)
    np.testing.assert_array_equal(np.array(result["path"]), path.points)
    assert result["reached"] == path.reached and result["collision"] == path.collision
    batch = evaluate(case, params.to_array())  # the optimisers' scoring of the same row
    assert result["fitness"] == pytest.approx(float(batch.fitness[0]), rel=1e-12)
    assert result["objectives"] == pytest.approx(batch.objectives_of(0), rel=1e-12)
    assert result["metrics"] == pytest.approx(batch.metrics_of(0), rel=1e-12)
    for key in ("metrics", "length_ratio", "length_ratio_same_clearance", "time_s", "stuck"):
        assert key in result
    assert 0 < result["time_s"] < 60
    assert result["scenario_spec"]["start"] == [30, 2]


def test_a_batch_hands_over_each_answer_before_the_next_is_computed(tuned_file):
    bound = read_tuned(tuned_file).on(Scenario.load(ENV2))
    seen = []

    def stop_after_one(result):
        seen.append(result["path"][0])
        raise KeyboardInterrupt  # as a user's Ctrl-C while the batch streams

    with pytest.raises(KeyboardInterrupt):
        bound.go_many([[[30, 2], [3, 20]], [[2, 2], [38, 38]]], "pairs", each=stop_after_one)
    assert seen == [[30, 2]]


def test_navopt_go_answers_a_batch(tuned_file, tmp_path):
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("sx,sy,gx,gy\n30,2,3,20\n2,2,38,38\n")
    out = tmp_path / "all.json"
    res = invoke("go", tuned_file, "--scenario", ENV2, "--pairs", pairs, "--json", "--out", out)
    assert res.exit_code == 0, res.output
    lines = [json.loads(line) for line in res.stdout.splitlines()]
    assert [r["path"][0] for r in lines] == [[30, 2], [2, 2]]
    assert json.loads(out.read_text()) == lines


def test_navopt_go_without_the_reference_gives_the_same_answer_and_no_ratio(tuned_file, tmp_path):
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("sx,sy,gx,gy\n30,2,3,20\n2,2,38,38\n")
    answers = {}
    for flag in ("--reference", "--no-reference"):
        res = invoke("go", tuned_file, "--scenario", ENV2, "--pairs", pairs, "--json", flag)
        assert res.exit_code == 0, res.output
        answers[flag] = [json.loads(line) for line in res.stdout.splitlines()]
    for judged, bare in zip(answers["--reference"], answers["--no-reference"], strict=True):
        assert judged["optimal_length"] is not None and judged["reference_skipped"] is None
        assert bare["reference_skipped"] == "not asked for"
        assert all(bare[key] is None for key in REFERENCE_KEYS if key != "reference_skipped")
        for key in ("path", "metrics", "fitness", "reached", "collision", "scenario_spec"):
            assert bare[key] == judged[key], key
    out = tmp_path / "bare.json"
    res = invoke("go", tuned_file, "--scenario", ENV2, "--start", "30,2", "--goal", "3,20",
                 "--no-reference", "--out", out)  # fmt: skip
    assert res.exit_code == 0 and "no ratio: its reference was not computed" in res.stdout
    assert invoke("plot", out, "--out", tmp_path / "bare.png").exit_code == 0


@pytest.mark.parametrize(
    "args, message",
    [
        (["--scenario", ENV1, "--start", "2,2", "--goal", "38,38"], "fingerprint: tuned for "),
        (["--scenario", ENV2, "--start", "7,6", "--goal", "38,38"], "start (7, 6) is not in"),
        (["--scenario", ENV2, "--start", "2,2", "--goal", "41,3"], "goal (41, 3) is not in"),
        (["--scenario", ENV2, "--start", "2,2"], "--start and --goal: both needed"),
        (["--scenario", ENV2, "--start", "30,2", "--goal", "30.2,2.1"], "within the tolerance 0.5"),
        (["--scenario", ENV2, "--start", "2;2", "--goal", "3,3"], "--start '2;2': expected X,Y"),
    ],
)
def test_navopt_go_refuses_bad_input_with_exit_2(tuned_file, args, message, tmp_path):
    out = tmp_path / "never.json"
    res = invoke("go", tuned_file, *args, "--out", out)
    assert res.exit_code == 2, res.output
    assert message in res.stderr and len(res.stderr.splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize(("name", "value"), [("d1", -1), ("q_obstacle", 1e308), ("step", 1e13)])
def test_a_broken_tuned_file_is_exit_2(tuned_file, tmp_path, name, value):
    """Out of range, as no scenario's param_bounds are: Q_o = 1e308 made every step NaN."""
    data = json.loads(tuned_file.read_text())
    data["params"][name] = value
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    res = invoke("go", bad, "--scenario", ENV2, "--start", "2,2", "--goal", "38,38")
    assert res.exit_code == 2 and len(res.stderr.splitlines()) == 1, res.output
    assert f"bad.json: params: {name}: must be a positive number of at most 1e+12" in res.stderr


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (None, "params: missing$"),
        ([], "params: must be an object of exactly q_goal, "),
        (list(DEFAULT_PARAMS.to_dict()), "params: must be an object of exactly q_goal, "),
    ],
)
def test_a_tuned_file_without_its_params_is_exit_2(tuned_file, tmp_path, params, message):
    """Without them it said "'NoneType' object is not iterable"."""
    data = json.loads(tuned_file.read_text())
    del data["params"]
    if params is not None:
        data["params"] = params
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    res = invoke("go", bad, "--scenario", ENV2, "--start", "2,2", "--goal", "38,38")
    assert res.exit_code == 2 and len(res.stderr.splitlines()) == 1, res.output
    assert re.search("bad.json: " + message, res.stderr.strip())


def test_a_key_twice_in_a_tuned_file_is_exit_2_naming_it(tuned_file, tmp_path):
    """json.loads kept the last "params" silently."""
    bad = tmp_path / "bad.json"
    bad.write_text('{"params": {}, ' + tuned_file.read_text().lstrip()[1:])
    res = invoke("go", bad, "--scenario", ENV2, "--start", "2,2", "--goal", "38,38")
    assert res.exit_code == 2, res.output
    assert res.stderr.strip() == f"error: {bad}: duplicate key 'params'"


@pytest.mark.parametrize(
    "change, message",
    [
        ({"model": "guided"}, "edited.json: model: tuned for model 'guided', but "),
        ({"model_options": {"cells": 64}}, "edited.json: model_options: model 'paper' takes no"),
    ],
)
def test_a_tuned_file_at_odds_with_its_scenario_is_exit_2_naming_the_file(
    tuned_file, tmp_path, change, message
):
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps({**json.loads(tuned_file.read_text()), **change}))
    res = invoke("go", edited, "--scenario", ENV2, "--start", "2,2", "--goal", "38,38")
    assert res.exit_code == 2, res.output
    assert message in res.stderr and len(res.stderr.splitlines()) == 1


def test_a_walled_off_goal_is_refused(tmp_path):
    data = {"name": "walled", "bounds": [0, 0, 10, 10], "start": [1, 1], "goal": [9, 9],
            "obstacles": [[[4, 0], [5, 0], [5, 10], [4, 10]]]}  # fmt: skip
    walled = Scenario.from_dict(data)
    with pytest.raises(TuningError, match="the goal cannot be reached from the start"):
        tune(walled, [[[1, 1], [9, 9]]], "hgsa", stop=FAST)
    assert all(math.isfinite(v) for v in draw_queries(walled, 4, 0, min_separation=1).ravel())


def test_the_figure_of_a_go_result_names_the_tuned_field_not_a_best_path(env2):
    field = TunedField(DEFAULT_PARAMS, env2.model, fingerprint(env2), env2.name, algorithm="ga")
    fig = plot.result_figure(go(field, env2, (30, 2), (3, 20)))
    title = fig.axes[0].get_title()
    legend = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    assert "path of the field tuned by GA" in title and "best path" not in title
    assert any(t.startswith("the tuned field's path: reached the goal") for t in legend)


def test_binding_a_tuned_field_does_the_maps_own_work_before_any_query(tmp_path):
    """The guided model's grid of the map (what every query's guide starts from) is built when
    the field is bound, and `navopt go` says how long binding took, after its answer."""
    from navopt.models import guided

    maze = Scenario.load(MAZE)
    guided._build.cache_clear()  # a guide built before would not ask for the grid again
    guided._map.cache_clear()
    bound = TunedField(DEFAULT_PARAMS, maze.model, fingerprint(maze), maze.name).on(maze)
    room = guided._map(tuple(map(float, maze.bounds)), tuple(shapely.to_wkb(maze.obstacles)))
    assert room.grids and bound.setup_s > 0
    tuned = tmp_path / "maze.tuned.json"
    bound.tuned.write(tuned)
    res = invoke("go", tuned, "--scenario", MAZE, "--start", "5,4", "--goal", "5,36")
    assert res.exit_code == 0, res.output
    assert res.stderr.startswith("maze: tuned field bound to the map in ")
    assert "(5, 4) → (5, 36)" in res.stdout


def test_go_scores_a_guided_query_as_the_optimisers_do():
    maze = Scenario.load(MAZE)
    field = TunedField(DEFAULT_PARAMS, maze.model, fingerprint(maze), maze.name)
    result = go(field, maze, maze.start, maze.goal)
    batch = evaluate(maze, DEFAULT_PARAMS.to_array())
    np.testing.assert_array_equal(np.array(result["path"]), batch.path(0).points)
    assert result["fitness"] == pytest.approx(float(batch.fitness[0]), rel=1e-12)
    assert result["reached"] == bool(batch.paths.reached[0])
