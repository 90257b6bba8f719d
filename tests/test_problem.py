"""The navigation task as a pymoo Problem: stock pymoo algorithms run on it, F is the paper's
fitness, and the multi-objective form's constraints mean "reached and collision-free"."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import step_lengths
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.algorithms.soo.nonconvex.ga import GA
from pymoo.optimize import minimize

import navopt
from navopt import PARAM_NAMES, NavigationProblem, evaluate
from navopt.evaluation.metrics import weighted_fitness
from navopt.models.base import paper_terms


def sample(scenario, n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(scenario.lower, scenario.upper, size=(n, len(PARAM_NAMES)))


def test_problem_shape_and_bounds(env2):
    prob = NavigationProblem(env2)
    assert (prob.n_var, prob.n_obj, prob.n_ieq_constr) == (7, 1, 0)
    np.testing.assert_array_equal(prob.xl, [env2.param_bounds[n][0] for n in PARAM_NAMES])
    np.testing.assert_array_equal(prob.xu, [env2.param_bounds[n][1] for n in PARAM_NAMES])
    mo = NavigationProblem(env2, multi_objective=True)
    assert (mo.n_var, mo.n_obj, mo.n_ieq_constr) == (7, 3, 2)
    custom = NavigationProblem(env2, xl=np.full(7, 0.3), xu=np.full(7, 0.9))
    np.testing.assert_array_equal(custom.xl, 0.3)
    np.testing.assert_array_equal(custom.xu, 0.9)


def test_F_is_the_weighted_fitness(env2):
    X = sample(env2, 30, seed=1)
    F = NavigationProblem(env2).evaluate(X, return_values_of=["F"])
    assert F.shape == (30, 1)
    ev = evaluate(env2, X)
    np.testing.assert_array_equal(F[:, 0], ev.fitness)


def test_evaluate_agrees_with_navigate_and_measure(env2):
    # Recompute the fitness of each row from the single-path API and the fitness functions.
    X = sample(env2, 12, seed=2)
    ev = evaluate(env2, X)
    for k, row in enumerate(X):
        p = navopt.FieldParams.from_array(row)
        path = navopt.navigate(env2, p)
        m = navopt.measure(env2, path)
        terms = paper_terms(
            path.steps,
            path.reached,
            path.collision,
            m["rd_back"],
            m["d_min"],
            p.step,
            p.d1,
            env2.max_steps,
        )
        np.testing.assert_allclose(ev.terms[k], terms[0], rtol=1e-12)
        assert ev.fitness[k] == pytest.approx(weighted_fitness(terms, env2.weights)[0], rel=1e-12)
        assert bool(ev.collision[k]) == path.collision
        assert bool(ev.paths.reached[k]) == path.reached


def test_columns_follow_param_names(env2):
    assert PARAM_NAMES == ("q_goal", "k1", "q_obstacle", "k2", "d1", "d2", "step")
    row = np.array([1.0, 1.0, 1.0, 1.0, 0.5, 3.0, 0.3])
    X = np.vstack([row, row])
    X[1, PARAM_NAMES.index("step")] = 0.45
    ev = evaluate(env2, X)
    for k, want in enumerate([0.3, 0.45]):
        n = ev.paths.steps[k] + 1
        np.testing.assert_allclose(step_lengths(ev.paths.points[k, :n]), want, atol=1e-12)
    # f4 = 1/D1 reads the d1 column, f1 the step column
    np.testing.assert_allclose(ev.terms[:, 3], 1 / 0.5)
    steps = np.where(ev.paths.reached, ev.paths.steps, 2.5 * env2.max_steps)
    np.testing.assert_allclose(ev.terms[~ev.collision, 0], (steps * [0.3, 0.45])[~ev.collision])


def test_stock_ga_minimises_it(env2):
    prob = NavigationProblem(env2)
    res = minimize(prob, GA(pop_size=20), ("n_gen", 5), seed=1)
    assert res.X.shape == (7,)
    assert np.all(prob.xl <= res.X) and np.all(prob.xu >= res.X)
    assert np.isfinite(res.F[0])
    assert res.F[0] == evaluate(env2, res.X).fitness[0]
    assert res.F[0] <= res.pop.get("F").min()
    assert res.algorithm.n_gen - 1 == 5
    again = minimize(NavigationProblem(env2), GA(pop_size=20), ("n_gen", 5), seed=1)
    np.testing.assert_array_equal(again.X, res.X)


def test_stock_nsga2_on_the_multi_objective_form(env2):
    prob = NavigationProblem(env2, multi_objective=True)
    res = minimize(prob, NSGA2(pop_size=20), ("n_gen", 5), seed=1)
    pop = res.pop
    X, F, G = pop.get("X"), pop.get("F"), pop.get("G")
    assert F.shape == (20, 3) and G.shape == (20, 2)
    ev = evaluate(env2, X)
    np.testing.assert_array_equal(F, ev.objectives)
    feasible = np.all(G <= 0.0, axis=1)
    ok = ev.paths.reached & ~ev.collision
    np.testing.assert_array_equal(feasible, ok)
    assert feasible.any()
    assert res.X is not None
    ev_opt = evaluate(env2, np.atleast_2d(res.X))
    assert np.all(ev_opt.paths.reached) and not np.any(ev_opt.collision)


def test_multi_objective_constraints_hand_checked(env2):
    X = sample(env2, 40, seed=5)
    X[0] = [1.0, 1.0, 1.0, 0.0, 0.5, 3.0, 0.5]  # no repulsion: reaches through an obstacle
    X[1] = [1.0, 1.0, 1.0, 1.0, 0.8, 3.0, 0.4]
    out = NavigationProblem(env2, multi_objective=True).evaluate(X, return_values_of=["F", "G"])
    F, G = out
    ev = evaluate(env2, X)
    last = ev.paths.points[np.arange(len(X)), ev.paths.steps]
    left = np.hypot(*(last - np.asarray(env2.goal)).T)
    assert np.all((G[:, 0] <= 0) == ev.paths.reached)
    assert np.all((G[:, 0] <= 0) == (left < env2.tolerance))
    np.testing.assert_array_equal(G[:, 1] > 0, ev.collision)
    assert G[0, 0] <= 0 and G[0, 1] > 0
    np.testing.assert_array_equal(F, ev.terms[:, :3])
