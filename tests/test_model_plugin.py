"""A third field model from outside navopt: an attraction-only toy, found through the entry-point
group `navopt.models` of a distribution that lives in a temporary folder, solves a scenario end to
end through `navopt solve`, `navopt field` and a study with worker processes, touching no file of
navopt. Also: the registry's refusals, and `navopt field` drawing the scenario's own model."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from conftest import SCENARIO_DIR

matplotlib.use("Agg")

from navopt import FieldParams, Scenario, ScenarioError, models  # noqa: E402
from navopt.evaluation.navigator import field, navigate  # noqa: E402
from navopt.plot import field_figure  # noqa: E402

NAVOPT = str(Path(sys.executable).with_name("navopt"))

TOY = '''
"""Attraction only: the robot steps straight at the goal (eq. 1 with no repulsion)."""
import numpy as np
from navopt.models import FieldModel


class AttractionOnly(FieldModel):
    name = "toy-attract"

    def field(self, scenario, params, points):
        offset = np.asarray(scenario.goal) - points
        size = np.hypot(offset[:, 0], offset[:, 1])[:, None]
        return params.k1 * params.q_goal * offset / np.where(size > 0, size, 1.0)

    def navigate_batch(self, scenario, X, escape):
        n, goal = len(X), np.asarray(scenario.goal)
        points = np.empty((n, scenario.max_steps + 1, 2))
        steps = np.zeros(n, dtype=np.int64)
        reached = np.zeros(n, dtype=bool)
        for k, row in enumerate(X):
            here = np.asarray(scenario.start, dtype=float)
            points[k, 0] = here
            while np.hypot(*(goal - here)) >= scenario.tolerance and steps[k] < scenario.max_steps:
                here = here + row[6] * (goal - here) / np.hypot(*(goal - here))
                steps[k] += 1
                points[k, steps[k]] = here
            reached[k] = np.hypot(*(goal - here)) < scenario.tolerance
        return points, steps, reached, np.full(n, -1, dtype=np.int64)


MODEL = AttractionOnly()
'''


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory):
    """A folder holding the toy model's module and its distribution's metadata, and the
    environment that puts it on the path of navopt's processes (and of their workers)."""
    root = tmp_path_factory.mktemp("toy")
    (root / "toy_navopt_model.py").write_text(textwrap.dedent(TOY), encoding="utf-8")
    info = root / "toy_navopt_model-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: toy-navopt-model\nVersion: 0.1\n", encoding="utf-8"
    )
    (info / "entry_points.txt").write_text(
        "[navopt.models]\ntoy-attract = toy_navopt_model:MODEL\n", encoding="utf-8"
    )
    scenario = json.loads((SCENARIO_DIR / "env1.json").read_text(encoding="utf-8"))
    (root / "toy.json").write_text(json.dumps({**scenario, "model": "toy-attract"}))
    path = os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")]))
    return root, {**os.environ, "PYTHONPATH": path, "COLUMNS": "200", "MPLBACKEND": "Agg"}


def navopt_cli(env, *args):
    return subprocess.run(
        [NAVOPT, *args], env=env, capture_output=True, text=True, timeout=600, check=False
    )


def test_a_model_from_an_entry_point_solves_draws_and_runs_a_study(plugin_env):
    root, env = plugin_env
    toy = str(root / "toy.json")
    solved = navopt_cli(env, "solve", toy, "--algo", "sa", "--max-evals", "100", "--out",
                        str(root / "r.json"))  # fmt: skip
    assert solved.returncode == 0, solved.stderr
    result = json.loads((root / "r.json").read_text(encoding="utf-8"))
    assert result["scenario_spec"]["model"] == "toy-attract"
    path = np.asarray(result["path"])
    # Straight at the goal: every point lies on the segment from the start to the goal.
    start, goal = (
        np.asarray(result["scenario_spec"]["start"]),
        np.asarray(result["scenario_spec"]["goal"]),
    )
    along = (goal - start) / np.hypot(*(goal - start))
    off_line = (path - start) @ np.array([-along[1], along[0]])
    np.testing.assert_allclose(off_line, 0.0, atol=1e-9)

    drawn = navopt_cli(env, "field", toy, "--result", str(root / "r.json"), "--plot",
                       str(root / "field.png"))  # fmt: skip
    assert drawn.returncode == 0, drawn.stderr
    assert (root / "field.png").stat().st_size > 0

    study = navopt_cli(env, "study", toy, "--algo", "sa", "--runs", "2", "--workers", "2",
                       "--max-evals", "100", "--store", str(root / "s.db"), "--out",
                       str(root / "study"))  # fmt: skip
    assert study.returncode == 0, study.stderr
    assert (root / "study").is_dir()

    listed = navopt_cli(env, "validate", toy)
    assert listed.returncode == 0, listed.stderr


def test_an_unknown_model_is_refused_naming_the_known_ones(tmp_path):
    data = json.loads((SCENARIO_DIR / "env1.json").read_text(encoding="utf-8"))
    with pytest.raises(
        ScenarioError, match=r"model: unknown model 'vortex' \(known: paper, guided"
    ):
        Scenario.from_dict({**data, "model": "vortex"}, source="x.json")
    with pytest.raises(ScenarioError, match="unknown model 'vortex'"):
        Scenario.from_dict(data).with_model("vortex")


def test_register_refuses_what_is_not_a_field_model():
    with pytest.raises(models.ModelError, match="is not a navopt.models.FieldModel"):
        models.register(object())


def test_a_model_registered_in_process_is_used_by_navigate_and_field():
    """`models.register` for a script's own model: the navigator and navopt.field dispatch to
    it, with no other change."""

    class Still(models.FieldModel):
        name = "test-still"

        def field(self, scenario, params, points):
            return np.zeros_like(points)

        def navigate_batch(self, scenario, X, escape):
            n = len(X)
            points = np.tile(
                np.asarray(scenario.start, dtype=float), (n, scenario.max_steps + 1, 1)
            )
            steps = np.full(n, scenario.max_steps, dtype=np.int64)
            return points, steps, np.zeros(n, dtype=bool), np.zeros(n, dtype=np.int64)

    models.register(Still())
    scenario = Scenario.load(SCENARIO_DIR / "env1.json").with_model("test-still")
    params = FieldParams(1, 1, 1, 1, 0.5, 3, 0.5)
    path = navigate(scenario, params)
    assert path.steps == scenario.max_steps and not path.reached and path.stuck
    assert (path.points == scenario.start).all()
    np.testing.assert_array_equal(field(scenario, params, [[1.0, 2.0]]), [[0.0, 0.0]])


def _drawn_arrows(fig):
    """(positions, unit directions) of the streamplot's arrows in a field figure."""
    ax = fig.axes[0]
    tails, heads = [], []
    for patch in ax.patches:
        posA_posB = getattr(patch, "_posA_posB", None)
        if posA_posB is not None and posA_posB[0] is not None:
            tails.append(posA_posB[0])
            heads.append(posA_posB[1])
    tails, heads = np.asarray(tails, dtype=float), np.asarray(heads, dtype=float)
    d = heads - tails
    return 0.5 * (tails + heads), d / np.hypot(d[:, 0], d[:, 1])[:, None]


def test_navopt_field_draws_the_scenarios_own_model():
    """On the maze (guided), the arrows drawn follow the guided model's field at their places, and
    many of them disagree with the paper's field there: the figure is the field the robot
    follows."""
    maze = Scenario.load(SCENARIO_DIR / "maze.json")
    assert maze.model == "guided"
    params = FieldParams(5.0, 1.0, 1.0, 1.0, 0.5, 2.0, 0.5)
    at, drawn = _drawn_arrows(field_figure(maze, params, grid=80))
    assert len(at) > 30

    def agreement(scenario):
        e = field(scenario, params, at)
        unit = e / np.hypot(e[:, 0], e[:, 1])[:, None]
        return np.einsum("ij,ij->i", unit, drawn)

    guided = agreement(maze)
    paper = agreement(maze.with_model("paper"))
    # The streamplot interpolates the sampled field, so a few arrows near walls may lean.
    assert np.mean(guided > np.cos(np.radians(20))) > 0.9
    assert np.mean(paper > np.cos(np.radians(20))) < np.mean(guided > np.cos(np.radians(20)))
    assert np.mean(paper < 0.5) > 0.1


def test_navopt_field_follows_the_model_a_result_was_solved_with(tmp_path, monkeypatch):
    """`solve --model paper` on the guided maze, then `field --result`: the field drawn is the
    paper's, the one that result's path followed."""
    from typer.testing import CliRunner

    import navopt.plot
    from navopt.cli import app

    maze = str(SCENARIO_DIR / "maze.json")
    out = tmp_path / "r.json"
    runner = CliRunner()
    solved = runner.invoke(
        app, ["solve", maze, "--algo", "sa", "--max-evals", "60", "--model", "paper", "--out",
              str(out)]
    )  # fmt: skip
    assert solved.exit_code == 0, solved.output
    drawn = []
    real = navopt.plot.field_figure
    monkeypatch.setattr(navopt.plot, "field_figure", lambda s, p: drawn.append(s) or real(s, p))
    for args, model in (
        (["--result", str(out)], "paper"),
        (["--params", "1,1,1,1,0.5,2,0.5"], "guided"),
    ):
        done = runner.invoke(app, ["field", maze, *args, "--plot", str(tmp_path / "f.png")])
        assert done.exit_code == 0, done.output
        assert drawn[-1].model == model


def test_another_model_shares_the_geometry_it_does_not_change():
    maze = Scenario.load(SCENARIO_DIR / "maze.json")
    paper = maze.with_model("paper")
    assert paper.edges is maze.edges and paper.edge_grid is maze.edge_grid
    assert paper.precomputed is None and maze.precomputed is not None
