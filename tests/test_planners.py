"""Planner plugins (navopt.planners): OMPL's paths under navopt's exact check, reproducible
budgets, broken planner plugins, and `navopt plan`.

Paths are checked twice, by navopt (navopt.evaluation.metrics.measure, the kernel the planners'
checks
use) and independently by shapely (distance to the union of the obstacles, containment in the
bounds), so a planner that slipped OMPL's own discretised check back in would fail here.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys

import numpy as np
import pytest
import shapely
from conftest import SCENARIO_DIR
from test_registry import registry  # noqa: F401 - the fake-package fixture
from typer.testing import CliRunner

from navopt.cli import app
from navopt.evaluation.metrics import measure
from navopt.evaluation.navigator import Path
from navopt.limits import COORDINATE
from navopt.planners import Budget, PlannerError, describe_budget, plan
from navopt.planners.ompl import BITSTAR_REWIRE, RRTSTAR_REWIRE, SAMPLES_PER_BATCH
from navopt.planners.ompl import OPTIONS as OMPL_OPTIONS
from navopt.registry import PLANNERS, PluginError, find_plugins, load_plugin, survey
from navopt.scenario import Scenario
from navopt.solver import read_result

PLANNER_NAMES = ("ompl-rrtconnect", "ompl-rrtstar", "ompl-bitstar", "ompl-prmstar")
SCENARIOS = ("env1", "env2", "env3", "trap_u")
SMALL = Budget(iterations=400)
runner = CliRunner()


def _scenario(name: str) -> Scenario:
    return Scenario.load(SCENARIO_DIR / f"{name}.json")


def _shapely_clearance(scenario: Scenario, points: np.ndarray) -> float:
    line = shapely.LineString(points)
    xmin, ymin, xmax, ymax = scenario.bounds
    assert shapely.box(xmin, ymin, xmax, ymax).covers(line)
    return float(line.distance(shapely.union_all(scenario.obstacles)))


@pytest.mark.parametrize("clearance", [0.0, 0.4])
@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("planner", PLANNER_NAMES)
def test_a_planned_path_keeps_the_clearance_under_the_exact_check(planner, name, clearance):
    scenario = _scenario(name)
    result = plan(scenario, planner, seed=2, clearance=clearance, budget=SMALL)
    assert result.reached and not result.collision, result.status
    points = result.path
    assert np.array_equal(points[0], scenario.start)
    ours = measure(scenario, Path(points, reached=True, collision=False, steps=len(points) - 1))
    assert ours["collisions"] == 0
    assert ours["d_min"] >= clearance and result.metrics == ours
    theirs = _shapely_clearance(scenario, points)
    assert theirs > 0 and theirs >= clearance - 1e-9
    assert abs(theirs - ours["d_min"]) < 1e-9
    ratio = result.to_dict()["length_ratio_same_clearance"]
    assert ratio is not None and ratio >= 1 - 1e-9


def test_a_start_closer_than_the_clearance_is_a_failed_plan_not_an_error():
    scenario = _scenario("env2")
    near = shapely.Point(scenario.start).distance(shapely.union_all(scenario.obstacles))
    result = plan(scenario, "ompl-rrtconnect", clearance=near + 0.1, budget=SMALL)
    assert not result.reached and result.status == "Invalid start"
    doc = result.to_dict()
    assert doc["length_ratio"] is None and doc["length_ratio_same_clearance"] is None


@pytest.mark.parametrize("planner", PLANNER_NAMES)
def test_a_goal_closer_than_the_clearance_ends_the_plan_before_any_iteration(planner):
    """RRT-Connect would spend every iteration of every stage of the default budget sampling
    for the goal (5 ms each on the depot), BIT* and RRT* would time out: none plans."""
    scenario = _scenario("env2")
    goal = shapely.Point(scenario.obstacles[0].buffer(0.5).exterior.coords[0])
    assert 0.45 < shapely.union_all(scenario.obstacles).distance(goal) < 0.55
    scenario = scenario.with_query(scenario.start, (goal.x, goal.y))
    result = plan(scenario, planner, clearance=1.0)
    assert result.status == "Invalid goal" and result.iterations == 0 and not result.reached
    caps = {"ompl-rrtconnect": 64_000, "ompl-rrtstar": 32_000, "ompl-bitstar": 256_000}
    expected = {"iterations": 2000, "until_solution": caps.get(planner, 32_000), "used": 2000}
    assert result.to_dict()["budget"] == expected  # the default with the planner's own cap


@pytest.mark.parametrize("planner", PLANNER_NAMES)
def test_the_same_seed_gives_the_same_path_and_another_seed_another(planner):
    scenario = _scenario("env3")
    first = plan(scenario, planner, seed=5, budget=SMALL)
    again = plan(scenario, planner, seed=5, budget=SMALL)
    other = plan(scenario, planner, seed=6, budget=SMALL)
    assert first.reproducible and first.to_dict()["budget"] == {"iterations": 400}
    assert np.array_equal(first.path, again.path)
    assert first.iterations == again.iterations <= 400  # RRT-Connect stops at its first path
    assert first.path.shape != other.path.shape or not np.array_equal(first.path, other.path)


def test_a_prm_roadmap_is_grown_once_and_answers_each_query_from_it(monkeypatch):
    from navopt.planners import ompl

    checks = {"n": 0}
    exact = ompl.SegmentTest.__call__

    def counted(self, *segment):
        checks["n"] += 1
        return exact(self, *segment)

    monkeypatch.setattr(ompl.SegmentTest, "__call__", counted)
    scenario = _scenario("env2")
    roadmap = ompl.Roadmap(scenario, seed=3, budget=Budget(iterations=300))
    built, milestones = checks["n"], roadmap.planner.milestoneCount()
    assert roadmap.stop.iterations == 300 and roadmap.vertices == milestones
    queries = [((5.0, 30.0), (35.0, 5.0)), ((20.0, 2.0), (20.0, 38.0)), ((2.0, 2.0), (3.0, 3.0))]
    answers = []
    for start, goal in queries:
        checks["n"] = 0
        answer = roadmap.query(start, goal)
        assert answer.status == "Exact solution"
        k = math.ceil(roadmap.K_CONSTANT * math.log(milestones + 2))
        assert checks["n"] <= 2 + 2 * k < built / 20  # the ends' motions, not a new roadmap
        assert roadmap.planner.milestoneCount() == roadmap.vertices == milestones
        assert np.array_equal(answer.points[[0, -1]], [start, goal])
        assert _shapely_clearance(scenario, answer.points) > 0
        answers.append(answer.points)
    assert len(answers[2]) == 2  # in sight of each other: the direct motion
    again = ompl.Roadmap(scenario, seed=3, budget=Budget(iterations=300))
    for start, goal in queries[::-1]:  # the same seed; the order of the queries does not matter
        assert np.array_equal(again.query(start, goal).points, answers.pop())
    assert again.query((15.0, 12.0), (35.0, 5.0)).status == "Invalid start"  # in an obstacle


def test_the_simplified_path_is_reproducible_and_checked_again():
    scenario = _scenario("env1")
    raw = plan(scenario, "ompl-rrtconnect", seed=1, clearance=0.3, budget=SMALL)
    short = plan(scenario, "ompl-rrtconnect", seed=1, clearance=0.3, budget=SMALL, simplify=True)
    again = plan(scenario, "ompl-rrtconnect", seed=1, clearance=0.3, budget=SMALL, simplify=True)
    assert np.array_equal(short.path, again.path)
    assert short.metrics["length"] < raw.metrics["length"]
    assert short.reached and not short.collision and short.metrics["d_min"] >= 0.3
    assert _shapely_clearance(scenario, short.path) >= 0.3 - 1e-9


def test_the_same_seed_gives_the_same_path_in_a_fresh_process(tmp_path):
    """OMPL's seed sequence is per process: a fresh interpreter must agree with this one."""
    code = (
        "import json, sys\n"
        "from navopt.planners import Budget, plan\n"
        "paths = [plan(sys.argv[1], p, seed=5, budget=Budget(400)).path.tolist()\n"
        "         for p in ('ompl-bitstar', 'ompl-prmstar')]\n"
        "print(json.dumps(paths))\n"
    )
    env2 = str(SCENARIO_DIR / "env2.json")
    out = subprocess.run(
        [sys.executable, "-c", code, env2], capture_output=True, text=True, check=True
    )
    fresh = json.loads(out.stdout)
    here = [
        plan(env2, p, seed=5, budget=SMALL).path.tolist() for p in ("ompl-bitstar", "ompl-prmstar")
    ]
    assert fresh == here


def test_a_wall_time_budget_is_reported_as_not_reproducible():
    result = plan(_scenario("env2"), "ompl-rrtconnect", budget=Budget.parse("0.05s"))
    doc = result.to_dict()
    assert doc["budget"] == {"seconds": 0.05} and doc["reproducible"] is False


@pytest.mark.parametrize(
    ("text", "budget"),
    [("2000", Budget(iterations=2000)), ("1.5s", Budget(iterations=None, seconds=1.5))],
)
def test_budget_text(text, budget):
    assert Budget.parse(text) == budget


@pytest.mark.parametrize("text", ["", "0", "-3", "1.5", "s", "2 min", "0s"])
def test_a_bad_budget_is_a_planner_error(text):
    with pytest.raises(PlannerError):
        Budget.parse(text)


def test_the_default_budget_has_stages_and_survives_a_study_store():
    """2,000 doubled up to 256,000 (the last stage capped), read back from its stored form as
    the same budget; a cap below the iterations, or with a wall time, is refused."""
    from navopt.study.definition import _budget as stored_budget

    default = Budget.default()
    assert default.stages() == [2000, 4000, 8000, 16000, 32000, 64000, 128000, 256000]
    assert Budget(iterations=3000, until_solution=10_000).stages() == [3000, 6000, 10_000]
    assert Budget(iterations=2000).stages() == [2000] and Budget.parse("1.5s").stages() == [None]
    assert [default.used(n) for n in (0, 2000, 2001, 256_000)] == [2000, 2000, 4000, 256_000]
    assert Budget.from_dict(default.to_dict()) == default
    assert stored_budget(None) == default.to_dict() == stored_budget(default.to_dict())
    assert stored_budget("2000") == {"iterations": 2000}
    assert describe_budget(default.to_dict()).endswith("up to the planner's cap)")  # a study's
    for bad in ({"iterations": 10, "until_solution": 5}, {"seconds": 1.0, "until_solution": 5}):
        with pytest.raises(PlannerError, match="until_solution"):
            Budget.from_dict(bad)


def test_bad_options_and_clearance_are_errors():
    with pytest.raises(PluginError, match="rejected its options"):
        plan(_scenario("env2"), "ompl-rrtstar", options={"goal_bias": 2})
    with pytest.raises(PluginError, match="rejected its options"):
        plan(_scenario("env2"), "ompl-prmstar", options={"range": 1})
    with pytest.raises(PlannerError, match="clearance"):
        plan(_scenario("env2"), "ompl-bitstar", clearance=-1)


@pytest.mark.parametrize(
    ("planner", "name", "most"),
    [
        (f"ompl-{kind.lower()}", name, most)
        for kind, options in OMPL_OPTIONS.items()
        for name, (_, most) in options.items()
    ],
)
def test_each_option_is_refused_outside_its_range(planner, name, most):
    """Every numeric option of every OMPL planner takes values above 0 up to its bound, an
    integer where OMPL's setter takes one; the refusal names the option."""
    factory = load_plugin(planner, PLANNERS)
    integer = isinstance(most, int)
    for good in (most, 1 if integer else 1e-9):
        factory.build({name: good})
    bad_values = [0, -1, most * 2, math.inf, math.nan, True, "1"]
    if integer:
        bad_values += [0.5, float(most)]
    for bad in bad_values:
        with pytest.raises(PluginError, match=f"{name} must be"):
            factory.build({name: bad})


def test_options_at_their_bounds_reach_ompl():
    """The largest values OMPL is given are ones its setters take (BIT*'s batch is an unsigned
    int) and plan with."""
    bitstar = {"samples_per_batch": SAMPLES_PER_BATCH, "rewire_factor": BITSTAR_REWIRE}
    rrtstar = {"range": COORDINATE, "goal_bias": 1.0, "rewire_factor": RRTSTAR_REWIRE}
    for name, options in (("ompl-bitstar", bitstar), ("ompl-rrtstar", rrtstar)):
        assert plan(_scenario("env2"), name, options=options, budget=SMALL).iterations == 400


def test_without_ompl_a_planner_is_a_planner_error(monkeypatch):
    from navopt.planners import ompl as built_in

    built_in._bindings.cache_clear()
    monkeypatch.setitem(sys.modules, "ompl", None)  # `import ompl` now fails
    try:
        with pytest.raises(PlannerError, match=r"navopt\[ompl\]"):
            plan(_scenario("env2"), "ompl-bitstar")
    finally:
        built_in._bindings.cache_clear()


BROKEN_PLANNERS = {
    "fake-raises": "RuntimeError: no planner today",
    "fake-notcallable": "is not callable",
}


def _install_planners(install):
    install(
        "fake-planners",
        {
            "fake-raises": "navopt_fakeplugin_planraises:factory",
            "fake-notcallable": "navopt_fakeplugin_plangood:NOT_CALLABLE",
            "fake-noplan": "navopt_fakeplugin_plangood:no_plan",
            "fake-straight": "navopt_fakeplugin_plangood:straight",
        },
        {
            "navopt_fakeplugin_planraises": "raise RuntimeError('no planner today')\n",
            "navopt_fakeplugin_plangood": """
                import numpy as np
                from navopt.planners import Planned

                NOT_CALLABLE = 3

                def no_plan():
                    return object()

                class Straight:
                    def plan(self, scenario, *, seed, clearance, budget, simplify):
                        return Planned(np.array([scenario.start, scenario.goal]), 1, "straight")

                def straight():
                    '''The straight line from start to goal, whatever is in the way.'''
                    return Straight()
            """,
        },
        group=PLANNERS,
    )


def test_a_broken_planner_is_listed_with_its_reason_and_breaks_nothing_else(registry):  # noqa: F811
    _install_planners(registry)
    listed = {}
    for entry in survey(PLANNERS):
        if isinstance(entry, tuple):
            listed[entry[0].name] = entry[1]
        else:
            listed[entry.name] = None
    for name, reason in BROKEN_PLANNERS.items():
        assert reason in listed[name] and "planner" in listed[name]
    assert all(listed[name] is None for name in (*PLANNER_NAMES, "fake-straight"))
    assert "hgsa" in find_plugins() and "fake-straight" not in find_plugins()

    rows = {r["name"]: r for r in json.loads(_invoke("algos", "--json").stdout)}
    assert (
        rows["fake-raises"]["broken"] and "no planner today" in rows["fake-raises"]["description"]
    )
    assert rows["fake-straight"]["kind"] == "planner" and not rows["fake-straight"]["broken"]
    assert rows["hgsa"]["kind"] == "single-objective"

    with pytest.raises(PluginError, match="is broken"):
        plan(_scenario("env2"), "fake-raises")
    with pytest.raises(PluginError, match="no plan"):
        plan(_scenario("env2"), "fake-noplan")
    # navopt measures what a plugin returns: the straight line through env2 collides.
    straight = plan(_scenario("env2"), "fake-straight")
    assert straight.reached and straight.collision
    assert straight.to_dict()["length_ratio"] is None
    assert plan(_scenario("env2"), "ompl-bitstar", budget=SMALL).reached


def _invoke(*args: str):
    return runner.invoke(app, list(args), env={"COLUMNS": "200"})


ENV2 = str(SCENARIO_DIR / "env2.json")


def test_plan_writes_a_result_that_plot_reads(tmp_path):
    out, fig, again = tmp_path / "r.json", tmp_path / "r.png", tmp_path / "again.png"
    res = _invoke(
        "plan", ENV2, "--planner", "ompl-bitstar", "--budget", "400", "--clearance", "0.5",
        "--out", str(out), "--plot", str(fig),
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "reached the goal collision-free" in res.stdout and "400 iterations" in res.stdout
    data = read_result(out)
    assert data["planner"] == data["algorithm"] == "ompl-bitstar" and "params" not in data
    assert data["metrics"]["d_min"] >= 0.5 and data["clearance"] == 0.5
    assert fig.stat().st_size > 0
    res = _invoke("plot", str(out), "--out", str(again))
    assert res.exit_code == 0 and again.stat().st_size > 0
    res = _invoke("field", ENV2, "--result", str(out), "--plot", str(again))
    assert res.exit_code == 2 and "params: missing" in res.stderr


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--planner", "nope"], "unknown planner 'nope'"),
        (["--planner", "ompl-rrtstar", "--budget", "soon"], "--budget 'soon'"),
        (["--planner", "ompl-rrtstar", "--budget", "0"], "--budget '0': iterations must be"),
        (["--planner", "ompl-rrtstar", "--budget", "0s"], "--budget '0s': seconds must be"),
        (["--planner", "ompl-rrtstar", "--budget", "9" * 5000], "more digits than any budget"),
        (["--planner", "ompl-rrtstar", "-o", "range=-1"], "range must be a number above 0"),
        (
            ["--planner", "ompl-bitstar", "-o", "samples_per_batch=99999999999"],
            "samples_per_batch must be an integer above 0 and at most 10,000, got 99999999999",
        ),
        # --budget 1: a value that slipped through would plan at once, not for minutes
        (["--planner", "ompl-bitstar", "--budget", "1", "-o", "rewire_factor=1e20"], "1e+20"),
        (["--planner", "ompl-rrtstar", "--budget", "1", "-o", "rewire_factor=1e308"], "1e+308"),
        (["--planner", "hgsa"], "unknown planner 'hgsa'"),
    ],
)
def test_plan_bad_input_exits_2_with_one_line(tmp_path, args, needle):
    out = tmp_path / "r.json"
    res = _invoke("plan", ENV2, *args, "--out", str(out))
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], lines
    assert not out.exists()


def test_a_long_bad_budget_is_cut_short():
    res = _invoke("plan", ENV2, "--planner", "ompl-rrtstar", "--budget", "x" * 5000)
    assert res.exit_code == 2 and "give iterations" in res.stderr
    assert len(res.stderr) < 200, len(res.stderr)


@pytest.mark.parametrize(
    ("budget", "said"), [("0.2s", "(not reproducible)"), ("300", "(reproducible)")]
)
def test_the_summary_says_once_whether_its_budget_is_reproducible(budget, said):
    res = _invoke("plan", ENV2, "--planner", "ompl-rrtconnect", "--budget", budget)
    assert res.exit_code == 0, res.output
    assert res.stdout.lower().count("reproducible") == 1 and said in res.stdout, res.stdout


def test_plan_negative_clearance_and_missing_scenario_exit_2(tmp_path):
    assert _invoke("plan", ENV2, "--planner", "ompl-bitstar", "--clearance", "-1").exit_code == 2
    res = _invoke("plan", str(tmp_path / "none.json"), "--planner", "ompl-bitstar")
    assert res.exit_code == 2 and "none.json" in res.stderr


def test_plan_json_is_the_whole_stdout_of_the_executable():
    """The bindings report leaked instances at exit: on stderr, never inside --json."""
    assert shutil.which("navopt"), "the navopt console script is not installed"
    res = subprocess.run(
        ["navopt", "plan", ENV2, "--planner", "ompl-prmstar", "--budget", "300", "--json"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["planner"] == "ompl-prmstar" and doc["reached"] and doc["iterations"] == 300


def _algos_planner_rows(hide_ompl: bool) -> dict[str, dict]:
    code = (
        ("import sys; sys.modules['ompl'] = None\n" if hide_ompl else "import sys\n")
        + "from navopt.cli import main\n"
        + "sys.argv = ['navopt', 'algos', '--json']\n"
        + "main()\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return {r["name"]: r for r in json.loads(done.stdout) if r["group"] == PLANNERS}


def test_algos_says_when_the_ompl_extra_is_missing():
    """Listed as planners (navopt works without the extra), marked as not installed."""
    hidden = _algos_planner_rows(hide_ompl=True)
    shown = _algos_planner_rows(hide_ompl=False)
    for name in PLANNER_NAMES:
        assert hidden[name]["kind"] == shown[name]["kind"] == "planner"
        assert "NOT INSTALLED: pip install 'navopt[ompl]'" in hidden[name]["description"]
        assert "NOT INSTALLED" not in shown[name]["description"]


def _aisles_map(path) -> None:
    """A MovingAI warehouse of 10 × 2 racks between one-cell aisles (the layout of MovingAI's
    warehouse-20-40-10-2-1, smaller), where BIT*'s default 2,000 iterations fail for seed 0."""
    rack_row = "@" + "....." + ".".join(["@" * 10] * 6) + "." * 11 + "@"
    rows = ["@" * 83] + ["@" + "." * 81 + "@" if r % 3 == 0 else rack_row for r in range(31)]
    rows.append("@" * 83)
    path.write_text("type octile\nheight 33\nwidth 83\nmap\n" + "\n".join(rows) + "\n")


def _aisles(tmp_path) -> str:
    _aisles_map(tmp_path / "aisles.map")
    spec = tmp_path / "aisles.json"
    res = _invoke(
        "import", str(tmp_path / "aisles.map"), "--start", "1.5,-1.5", "--goal", "81.5,-31.5",
        "--out", str(spec),
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    return str(spec)


def test_a_plan_whose_budget_ran_out_says_which_option_to_raise(tmp_path):
    spec = _aisles(tmp_path)
    res = _invoke("plan", spec, "--planner", "ompl-bitstar", "--budget", "2000")
    assert res.exit_code == 0 and "Timeout, did NOT reach the goal" in res.stdout, res.output
    assert (
        "the budget ran out before a path was found: give more, e.g. --budget 20000" in res.stdout
    )
    res = _invoke("plan", spec, "--planner", "ompl-bitstar", "--budget", "20000")
    assert "reached the goal collision-free" in res.stdout and "budget ran out" not in res.stdout
    res = _invoke("plan", spec, "--planner", "ompl-bitstar", "--budget", "0.001s")
    assert "e.g. --budget 0.01s" in res.stdout


def test_the_default_budget_grows_until_a_path_where_2000_iterations_fail(tmp_path):
    """On the aisles, where BIT*'s 2,000 iterations time out (above), the default doubles
    them until BIT* has a path and says which budget it ended with; the same seed gives the
    same path under it; an explicit budget stays exactly the one given."""
    spec = _aisles(tmp_path)
    default = plan(spec, "ompl-bitstar", seed=0)
    assert default.reached and not default.collision and default.status == "Exact solution"
    used = default.to_dict()["budget"]
    assert used == {"iterations": 2000, "until_solution": 256_000, "used": used["used"]}
    assert used["used"] in (4000, 8000, 16000, 32000, 64000, 128000, 256_000)
    assert used["used"] // 2 < default.iterations <= used["used"]
    again = plan(spec, "ompl-bitstar", seed=0)
    np.testing.assert_array_equal(again.path, default.path)
    exact = plan(spec, "ompl-bitstar", seed=0, budget=Budget.parse("2000"))
    assert exact.to_dict()["budget"] == {"iterations": 2000} and exact.iterations == 2000
    assert exact.status == "Timeout" and not exact.reached
    res = _invoke("plan", spec, "--planner", "ompl-bitstar")
    assert "reached the goal collision-free" in res.stdout, res.output
    said = f"of a budget of {used['used']} iterations (2000, doubled while there"
    assert f"{said} is no path, up to 256000) (reproducible)" in res.stdout
    assert "budget ran out" not in res.stdout


@pytest.mark.parametrize("planner", ["ompl-rrtstar", "ompl-prmstar"])
def test_a_default_budget_stops_at_the_first_stage_with_a_path(tmp_path, planner):
    """A staged budget that runs out names its last stage; one with a path at once ends in
    its first stage, whatever the cap."""
    spec = _aisles(tmp_path)
    starved = plan(spec, planner, budget=Budget(iterations=1, until_solution=4))
    assert not starved.reached and starved.iterations == 4
    assert starved.to_dict()["budget"]["used"] == 4
    easy = plan(_scenario("env2"), planner, budget=Budget(iterations=300, until_solution=10**5))
    assert easy.reached and easy.iterations == 300
    assert easy.to_dict()["budget"]["used"] == 300


def test_the_budget_hint_stays_within_navopts_limit():
    """A default budget that ran out at its cap is given ten times its last stage; at the
    limit of --budget, a wall time instead."""
    from navopt.cli import MAX_ITERATIONS, _budget_hint

    failed = {"reached": False, "collision": False, "time_s": 12.5}
    staged = {"iterations": 2000, "until_solution": 256_000, "used": 256_000}
    doc = {**failed, "iterations": 256_000, "budget": staged}
    assert _budget_hint(doc).endswith("e.g. --budget 1000000")
    doc = {**failed, "iterations": MAX_ITERATIONS, "budget": {"iterations": MAX_ITERATIONS}}
    assert _budget_hint(doc).endswith("e.g. --budget 125s (not reproducible)")


def test_a_failed_plan_prints_no_path_not_the_metrics_of_its_start():
    res = _invoke("plan", ENV2, "--planner", "ompl-bitstar", "--budget", "1")
    assert res.exit_code == 0 and "did NOT reach the goal" in res.stdout, res.output
    assert "no path: the planner returned its start alone" in res.stdout
    assert "d_min" not in res.stdout and "length" not in res.stdout
    assert "budget ran out" in res.stdout  # the hint still follows


def test_plan_on_a_terminal_labels_the_reference_and_clears_its_spinner(tmp_path):
    """stderr on a pseudo-terminal (the spinner shows only there), stdout on a pipe: the
    spinner names the planning, then the reference (a second on the depot), then clears its
    line; stdout holds the summary alone."""
    import os
    import pty

    depot = SCENARIO_DIR.parent / "benchmarks" / "data" / "depot.yaml"
    spec = tmp_path / "depot.json"
    res = _invoke(
        "import", str(depot), "--start", "19.2,4.1", "--goal", "1.24,0.3", "--out", str(spec)
    )
    assert res.exit_code == 0, res.output
    master, slave = pty.openpty()
    done = subprocess.run(
        ["navopt", "plan", str(spec), "--planner", "ompl-rrtconnect", "--clearance", "0.05"],
        stdout=subprocess.PIPE,
        stderr=slave,
        timeout=300,
    )
    os.close(slave)
    shown = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # the terminal closed: all of it read
            break
        if not chunk:
            break
        shown += chunk
    os.close(master)
    assert done.returncode == 0
    err = shown.decode()
    assert "depot · ompl-rrtconnect · planning" in err
    assert "depot · ompl-rrtconnect · computing the reference shortest paths" in err
    assert err.endswith("\x1b[2K")  # the spinner's line erased at the end
    out = done.stdout.decode()
    assert out.startswith("depot · ompl-rrtconnect · seed 0:") and "\x1b" not in out
    # the goal is nearer a wall than 0.05: no path, and no hint to raise a budget it never used
    assert len(out.splitlines()) == 3 and "Invalid goal" in out and "0 iterations" in out


def test_a_plans_clock_starts_after_numbas_own_start(monkeypatch):
    """numba's first kernel in a process costs 0.3 s whatever it is
    (navopt.kernel_cache.start_numba): a plan's and a solve's time start after it, so that a new
    process's planner is not charged with it."""
    import time

    import navopt
    from navopt import kernel_cache
    from navopt.algorithms.termination import StopRule

    events = []
    monkeypatch.setattr(kernel_cache, "start_numba", lambda: events.append("numba"))
    real = time.perf_counter
    monkeypatch.setattr(time, "perf_counter", lambda: events.append("clock") or real())
    plan(_scenario("env2"), "ompl-rrtconnect", budget=SMALL)
    assert events[:2] == ["numba", "clock"]
    events.clear()
    navopt.solve(_scenario("env2"), "ga", stop=StopRule(max_evals=20))
    assert events[:2] == ["numba", "clock"]
