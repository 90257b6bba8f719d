"""The third-party plugin package plugins/navopt-extras, installed like any other
(`pip install -e ./plugins/navopt-extras`): found by metadata, loaded on use, solving env2."""

from __future__ import annotations

import pytest
from conftest import SCENARIO_DIR

import navopt
from navopt.algorithms.termination import StopRule
from navopt.registry import PluginError, find_plugins, load_plugin

EXTRAS = ("de", "cmaes", "pso")


@pytest.fixture(autouse=True)
def fresh_discovery():
    find_plugins.cache_clear()
    yield
    find_plugins.cache_clear()


def test_extras_are_discovered_with_their_package():
    found = find_plugins()
    missing = [name for name in EXTRAS if name not in found]
    assert not missing, "install it: python3 -m pip install -e ./plugins/navopt-extras"
    for name in EXTRAS:
        assert found[name].package == "navopt-extras"
        assert found[name].target == f"navopt_extras:{name}"
        assert found[name].version == "0.1.0"
        assert found[name].shadows == ()


def test_extras_load_with_descriptions():
    descriptions = {name: load_plugin(name).description for name in EXTRAS}
    assert "differential evolution" in descriptions["de"]  # from the decorator
    assert "CMA-ES" in descriptions["cmaes"]
    assert "particle swarm" in descriptions["pso"]  # from the docstring's first line
    assert not any(load_plugin(name).multi_objective for name in EXTRAS)


@pytest.mark.parametrize("algo", EXTRAS)
def test_extras_solve_env2(algo):
    result = navopt.solve(SCENARIO_DIR / "env2.json", algo, seed=0, stop=StopRule(max_evals=2000))
    assert result.reached and not result.collision
    assert result.algorithm == algo and result.scenario == "env2"
    assert result.evaluations <= 2000 + 50  # one generation of overshoot at most
    assert result.fitness <= result.history[0]["best"]


@pytest.mark.parametrize("algo", EXTRAS)
def test_extras_honour_max_evals(env2, algo):
    result = navopt.solve(env2, algo, seed=1, stop=StopRule(max_evals=400, stall_generations=1000))
    assert result.stop_reason == "max_evals"
    assert 400 <= result.evaluations < 400 + 50
    assert result.history[-1]["evaluations"] == result.evaluations


@pytest.mark.parametrize("algo", EXTRAS)
def test_extras_honour_the_stall_criterion(env2, algo):
    result = navopt.solve(
        env2, algo, seed=0, stop=StopRule(stall_generations=5, max_generations=300)
    )
    assert result.stop_reason == "stalled"
    best = [row["best"] for row in result.history]
    assert len(set(best[-6:])) == 1 and (len(best) == 6 or best[-7] > best[-6])


@pytest.mark.parametrize("algo", EXTRAS)
def test_extras_honour_max_generations(env2, algo):
    result = navopt.solve(
        env2, algo, seed=0, stop=StopRule(max_generations=7, stall_generations=1000)
    )
    assert result.generations == 7 and len(result.history) == 7
    assert result.stop_reason == "max_generations"


@pytest.mark.parametrize(
    ("algo", "options"),
    [
        ("de", {"pop_size": 3}),
        ("de", {"variant": "rand"}),
        ("de", {"unknown": 1}),
        ("cmaes", {"sigma": 0.0}),
        ("cmaes", {"pop_size": 1}),
        ("pso", {"pop_size": 0}),
        ("de", {"pop_size": 50.0}),
        ("de", {"variant": 3}),
        ("cmaes", {"sigma": "wide"}),
        ("cmaes", {"restarts": 1.5}),
        ("pso", {"w": "fast"}),
    ],
)
def test_extras_reject_bad_options(env2, algo, options):
    with pytest.raises(PluginError, match="rejected its options"):
        navopt.solve(env2, algo, options=options)


def test_options_reach_the_algorithm(env2):
    result = navopt.solve(
        env2,
        "cmaes",
        seed=0,
        options={"pop_size": 12},
        stop=StopRule(max_evals=200, stall_generations=1000),
    )
    first, second = result.history[0]["evaluations"], result.history[1]["evaluations"]
    assert second - first == 12  # one CMA-ES generation of pop_size samples


def test_cma_es_stopping_itself_is_reported(env2):
    # CMA-ES stops itself when the cma package's tolerances are met (made huge here): navopt's
    # termination then counts that generation and gives the reason "algorithm".
    from navopt_extras import SeededCMAES
    from pymoo.optimize import minimize

    termination = StopRule(stall_generations=1000, max_generations=1000).termination()
    res = minimize(
        navopt.NavigationProblem(env2),
        SeededCMAES(tolfun=1e9, tolfunhist=1e9),
        termination,
        seed=0,
        copy_algorithm=False,
    )
    stopped = res.algorithm.termination
    assert stopped.reason == "algorithm"
    assert 1 < stopped.generations < 10
