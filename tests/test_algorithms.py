"""The optimisers: determinism of every plugin, the paper's algorithms solving the shipped
scenarios, and unit tests of the binary GA/SA engine and the stall termination.

The engine's operators are tested on tiny pymoo problems whose fitness is known in closed form,
so a statistical test can compare observed rates with the configured ones.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import SCENARIO_DIR
from pymoo.core.callback import Callback
from pymoo.core.population import Population
from pymoo.core.problem import Problem
from pymoo.optimize import minimize

import navopt
from navopt.algorithms import annealing
from navopt.algorithms.annealing import BinaryAnnealingGA, BinaryEncoding, roulette_wheel
from navopt.algorithms.termination import StallTermination, StopRule

BUILTIN = ("ga", "sa", "hgsa", "nsga2")
EXTRAS = ("de", "cmaes", "pso")  # from plugins/navopt-extras


def within(observed: float, expected: float, n: int, sigmas: float = 5.0) -> bool:
    """A binomial proportion agrees with its expected rate to `sigmas` standard errors."""
    return abs(observed - expected) <= sigmas * math.sqrt(expected * (1 - expected) / n)


# -- (a) determinism ------------------------------------------------------------------------


def _fingerprint(result: navopt.SolveResult):
    return (
        result.params.to_array(),
        result.fitness,
        result.evaluations,
        result.generations,
        result.stop_reason,
        result.history,
        result.path,
    )


@pytest.mark.parametrize("algo", BUILTIN + EXTRAS)
def test_same_seed_same_result_to_the_bit(env2, algo):
    # The global numpy generator is disturbed differently before each run: an operator that
    # draws from it instead of the seeded generator would show up as a difference.
    np.random.seed(1)  # noqa: NPY002 (on purpose: the legacy global generator)
    first = navopt.solve(env2, algo, seed=7, stop=StopRule(max_evals=1500))
    np.random.seed(2)  # noqa: NPY002 (on purpose: the legacy global generator)
    other = navopt.solve(env2, algo, seed=8, stop=StopRule(max_evals=1500))
    np.random.seed(3)  # noqa: NPY002 (on purpose: the legacy global generator)
    again = navopt.solve(env2, algo, seed=7, stop=StopRule(max_evals=1500))

    a, b = _fingerprint(first), _fingerprint(again)
    np.testing.assert_array_equal(a[0], b[0])  # params, to the bit
    assert a[1:6] == b[1:6]  # fitness, evaluations, generations, reason, whole history
    np.testing.assert_array_equal(a[6], b[6])  # the path
    assert not np.array_equal(first.params.to_array(), other.params.to_array())
    assert first.history != other.history


# -- (b) the paper's algorithms on the shipped scenarios -------------------------------------

# Measured (seeds 0-4, default options): final fitness / best fitness of generation 1 is
#   env1 0.90-1.00 (mean 0.949-0.959), env2 0.85-0.97 (mean 0.911-0.926),
#   env3 0.74-0.93 (mean 0.773-0.845).
# On env1 a random population already holds a good path (seed 3: 76.07 while the best of all
# runs is 73.5), so single runs there may barely improve; the mean over the seeds must.
MEAN_RATIO = {"env1": 0.97, "env2": 0.95, "env3": 0.90}
SEEDS = range(5)


@pytest.mark.parametrize("algo", ["ga", "sa", "hgsa"])
@pytest.mark.parametrize("env", sorted(MEAN_RATIO))
def test_paper_algorithms_solve_the_shipped_scenarios(env, algo):
    scenario = navopt.Scenario.load(SCENARIO_DIR / f"{env}.json")
    ratios = []
    for seed in SEEDS:
        result = navopt.solve(scenario, algo, seed=seed)
        assert result.reached and not result.collision, (env, algo, seed)
        assert result.stop_reason == "stalled"
        initial = result.history[0]["best"]
        assert result.fitness <= initial
        assert result.fitness == pytest.approx(result.history[-1]["best"])
        ratios.append(result.fitness / initial)
    assert np.mean(ratios) <= MEAN_RATIO[env], ratios
    assert min(ratios) <= 0.93, ratios  # at least one run improves by 7 % or more


# -- (c) the engine --------------------------------------------------------------------------


class Linear(Problem):
    """f(x) = Σ c_i·x_i on a box; counts the rows it evaluates."""

    def __init__(self, coefficients, xl, xu):
        self.c = np.asarray(coefficients, dtype=float)
        self.rows = 0
        super().__init__(n_var=len(self.c), n_obj=1, xl=xl, xu=xu, vtype=float)

    def _evaluate(self, X, out, *args, **kwargs):
        self.rows += len(X)
        out["F"] = (X @ self.c)[:, None]


def _ready(algorithm: BinaryAnnealingGA, problem: Problem, seed: int = 0) -> BinaryAnnealingGA:
    """Set an algorithm up on a problem without running it, to call its operators directly."""
    algorithm.setup(problem, seed=seed, termination=StallTermination())
    return algorithm


def test_binary_encoding_round_trip_and_bounds():
    xl, xu = np.array([0.1, -5.0, 2.0]), np.array([10.0, 5.0, 2.5])
    enc = BinaryEncoding(xl, xu, bits=10)
    assert enc.n_bits == 30 and enc.levels == 1023
    rng = np.random.default_rng(0)
    ints = rng.integers(0, 1024, size=(200, 3))
    chromosomes = enc.chromosomes(ints)
    assert chromosomes.shape == (200, 30) and chromosomes.dtype == np.uint8
    assert set(np.unique(chromosomes)) <= {0, 1}
    np.testing.assert_array_equal(enc.integers(chromosomes), ints)
    np.testing.assert_array_equal(enc.decode(np.zeros((1, 30), np.uint8))[0], xl)
    np.testing.assert_array_equal(enc.decode(np.ones((1, 30), np.uint8))[0], xu)
    # plain binary, most significant bit first, linear in the level
    one = np.zeros((1, 30), np.uint8)
    one[0, 9] = 1  # least significant bit of the first sub-string
    np.testing.assert_array_equal(enc.integers(one), [[1, 0, 0]])
    np.testing.assert_allclose(enc.decode(enc.chromosomes(ints)), xl + (xu - xl) * ints / 1023)
    bits = rng.integers(0, 2, size=(50, 30)).astype(np.uint8)
    np.testing.assert_array_equal(enc.chromosomes(enc.integers(bits)), bits)
    for bad in (1, 31):
        with pytest.raises(ValueError, match="bits"):
            BinaryEncoding(xl, xu, bits=bad)


def test_roulette_wheel_is_proportional_to_distance_from_the_worst():
    fitness = np.array([1.0, 2.0, 3.0, 5.0, 4.5])
    expected = (fitness.max() - fitness) / (fitness.max() - fitness).sum()
    n = 200_000
    picks = roulette_wheel(fitness, n, np.random.default_rng(0))
    observed = np.bincount(picks, minlength=len(fitness)) / n
    assert observed[3] == 0  # the worst individual gets no share
    for k in range(len(fitness)):
        assert within(observed[k], expected[k], n), (k, observed, expected)


def test_roulette_wheel_is_uniform_when_all_are_equal():
    n = 100_000
    picks = roulette_wheel(np.full(4, 7.0), n, np.random.default_rng(1))
    observed = np.bincount(picks, minlength=4) / n
    assert all(within(p, 0.25, n) for p in observed), observed


def test_one_point_crossover_at_the_configured_rate(monkeypatch):
    # Parents in fixed pairs (all zeros, all ones) make every crossover and its cut visible.
    monkeypatch.setattr(annealing, "roulette_wheel", lambda f, n, rng: np.arange(n))
    pop = 20_000
    alg = _ready(
        BinaryAnnealingGA(pop_size=pop, crossover_rate=0.8, mutation_rate=0.0),
        Linear(np.ones(7), np.zeros(7), np.ones(7)),
    )
    n_bits = alg.encoding.n_bits
    alg.chromosomes = np.zeros((pop, n_bits), np.uint8)
    alg.chromosomes[1::2] = 1
    alg.fitness = np.zeros(pop)
    children = alg._breed()
    a, b = children[0::2], children[1::2]
    np.testing.assert_array_equal(a ^ b, 1)  # each child pair is complementary
    assert (np.diff(a.astype(int), axis=1) >= 0).all()  # a = zeros then ones: one cut
    crossed = a.any(axis=1)
    assert within(crossed.mean(), 0.8, len(a))
    cuts = np.argmax(a[crossed], axis=1)  # the first bit taken from the other parent
    assert cuts.min() == 1 and cuts.max() == n_bits - 1  # cut points 1..n_bits-1
    counts = np.bincount(cuts, minlength=n_bits)[1:]
    expected = crossed.sum() / (n_bits - 1)
    assert np.abs(counts - expected).max() < 5 * math.sqrt(expected)


def test_bit_flip_mutation_at_the_configured_rate():
    pop = 10_000
    alg = _ready(
        BinaryAnnealingGA(pop_size=pop, crossover_rate=0.0, mutation_rate=0.02),
        Linear(np.ones(7), np.zeros(7), np.ones(7)),
    )
    alg.chromosomes = np.zeros((pop, alg.encoding.n_bits), np.uint8)
    alg.fitness = np.zeros(pop)
    children = alg._breed()
    assert within(children.mean(), 0.02, children.size)


def test_neighbour_moves_one_substring_by_a_rounded_gaussian_step():
    pop = 20_000
    alg = _ready(
        BinaryAnnealingGA(pop_size=pop, genetic=False, sa_moves=1, neighbour_scale=0.1),
        Linear(np.ones(3), np.zeros(3), np.ones(3)),
    )
    start = np.full((pop, 3), 512)
    alg.chromosomes = alg.encoding.chromosomes(start)
    moved = alg.encoding.integers(alg._neighbours()) - start
    assert ((moved != 0).sum(axis=1) == 1).all()  # exactly one sub-string, never a null move
    step = moved.sum(axis=1)
    assert abs(step.mean()) < 5 * 102.3 / math.sqrt(pop)
    assert np.std(step) == pytest.approx(0.1 * 1023, rel=0.03)
    counts = np.bincount(np.argmax(moved != 0, axis=1), minlength=3) / pop
    assert all(within(c, 1 / 3, pop) for c in counts)
    # clipped to the range at the bounds
    alg.chromosomes = alg.encoding.chromosomes(np.zeros((pop, 3), np.int64))
    assert alg.encoding.integers(alg._neighbours()).min() == 0


@pytest.mark.parametrize("temperature", [0.5, 1.0, 3.0])
def test_metropolis_accepts_downhill_always_and_uphill_at_exp_minus_delta_over_t(temperature):
    # f = x on [0, 1023] with 10 bits: levels are integers and neighbour_scale=0 makes every
    # move ±1 level, i.e. Δf = ±1 exactly.
    pop = 40_000
    alg = _ready(
        BinaryAnnealingGA(pop_size=pop, genetic=False, sa_moves=1, neighbour_scale=0.0),
        Linear([1.0], [0.0], [1023.0]),
    )
    alg.chromosomes = alg.encoding.chromosomes(np.full((pop, 1), 500))
    alg.fitness = np.full(pop, 500.0)
    alg.best_f = -np.inf  # the bookkeeping of the best is not under test here
    alg.temperature = temperature
    proposals = []
    neighbours = alg._neighbours

    def spy():
        proposals.append(neighbours())
        return proposals[-1].copy()

    alg._neighbours = spy
    alg._metropolis_round()

    proposed = alg.encoding.integers(proposals[0])[:, 0]
    now = alg.encoding.integers(alg.chromosomes)[:, 0]
    down, up = proposed == 499, proposed == 501
    assert (down | up).all() and within(down.mean(), 0.5, pop)
    assert (now[down] == 499).all()  # downhill: always accepted
    accepted_up = now[up] == 501
    assert ((now[up] == 501) | (now[up] == 500)).all()
    assert within(accepted_up.mean(), math.exp(-1.0 / temperature), up.sum())
    np.testing.assert_array_equal(alg.fitness, now.astype(float))  # fitness follows the moves


class Record(Callback):
    def __init__(self):
        super().__init__()
        self.rows = []

    def notify(self, algorithm):
        self.rows.append(
            (
                algorithm.n_gen,
                algorithm.temperature,
                algorithm.evaluator.n_eval,
                algorithm.fitness.copy(),
            )
        )


def _run(algorithm, problem, generations, seed=0):
    record = Record()
    termination = StopRule(stall_generations=10_000, max_generations=generations).termination()
    res = minimize(problem, algorithm, termination, seed=seed, callback=record)
    return res, record.rows


@pytest.mark.parametrize("t0", [None, 5.0])
def test_temperature_after_k_generations(t0):
    problem = Linear(np.arange(1.0, 8.0), np.zeros(7), np.ones(7))
    _, rows = _run(BinaryAnnealingGA(pop_size=20, sa_moves=1, cooling=0.8, t0=t0), problem, 12)
    n_gen, temperature, _, initial_fitness = rows[0]
    assert n_gen == 1
    best_quarter = np.sort(initial_fitness)[:5]  # White's rule on the best quarter of 20
    expected_t0 = t0 if t0 is not None else float(np.std(best_quarter))
    assert temperature == expected_t0
    for k, (gen, temp, _, _) in enumerate(rows):
        assert gen == k + 1
        assert temp == pytest.approx(expected_t0 * 0.8**k, rel=1e-12)


@pytest.mark.parametrize(
    ("options", "per_generation"),
    [
        (dict(), 30),  # GA: the offspring
        (dict(genetic=False, sa_moves=1), 30),  # SA: pop·S
        (dict(genetic=False, sa_moves=3), 90),
        (dict(sa_moves=1), 60),  # HGSA: pop·(1 + S)
        (dict(sa_moves=2), 90),
    ],
)
def test_evaluations_counted(options, per_generation):
    problem = Linear(np.arange(1.0, 8.0), np.zeros(7), np.ones(7))
    res, rows = _run(BinaryAnnealingGA(pop_size=30, **options), problem, 9)
    assert [r[2] for r in rows] == [30 + per_generation * k for k in range(9)]
    assert res.algorithm.evaluator.n_eval == problem.rows == 30 + 8 * per_generation


def test_the_best_so_far_is_kept_apart_from_the_population():
    problem = Linear(np.arange(1.0, 8.0), np.zeros(7), np.ones(7))
    best = []

    class Best(Callback):
        def notify(self, algorithm):
            best.append(float(algorithm.opt.get("F")[0, 0]))
            assert best[-1] <= algorithm.pop.get("F").min()

    termination = StopRule(stall_generations=10_000, max_generations=30).termination()
    res = minimize(
        problem, BinaryAnnealingGA(pop_size=10, sa_moves=1), termination, seed=0, callback=Best()
    )
    assert best == sorted(best, reverse=True)  # never gets worse
    assert len(res.algorithm.opt) == 1 and res.F[0] == best[-1]
    assert res.algorithm.opt.get("X")[0] @ problem.c == pytest.approx(best[-1], rel=1e-14)


def test_pop_is_the_current_population():
    # `pop` is built lazily from the engine's chromosomes and fitness, once per generation.
    problem = Linear(np.arange(1.0, 8.0), np.zeros(7), np.ones(7))
    seen = []

    class Check(Callback):
        def notify(self, algorithm):
            pop = algorithm.pop
            assert algorithm.pop is pop  # the same object until the next generation
            X, F = pop.get("X", "F")
            np.testing.assert_array_equal(X, algorithm.encoding.decode(algorithm.chromosomes))
            np.testing.assert_array_equal(F[:, 0], algorithm.fitness)
            seen.append(pop)

    termination = StopRule(stall_generations=10_000, max_generations=5).termination()
    res = minimize(
        problem, BinaryAnnealingGA(pop_size=8, sa_moves=1), termination, seed=0, callback=Check()
    )
    assert len({id(p) for p in seen}) == 5 and all(len(p) == 8 for p in seen)
    assert res.pop is res.algorithm.pop


@pytest.mark.parametrize(
    "options",
    [
        dict(pop_size=3),
        dict(pop_size=1, genetic=False, sa_moves=1),
        dict(genetic=False, sa_moves=0),
        dict(crossover_rate=1.5),
        dict(mutation_rate=-0.1),
        dict(cooling=0.0),
        dict(t0=0.0),
        dict(bits=1),
        dict(bits=40),
        dict(sa_moves=-1),
        dict(neighbour_scale=-0.1),
    ],
)
def test_engine_rejects_bad_options(options):
    with pytest.raises(ValueError):
        BinaryAnnealingGA(**options)


# -- StallTermination ------------------------------------------------------------------------


def _fake_algorithm(best_values, evals_per_generation):
    """A stand-in exposing what StallTermination reads: `opt` and `evaluator.n_eval`."""
    state = SimpleNamespace(opt=None, evaluator=SimpleNamespace(n_eval=0))

    def generation(k):
        state.opt = Population.new("X", [[0.0]], "F", [[best_values[k]]])
        state.evaluator.n_eval = evals_per_generation * (k + 1)

    return state, generation


def _run_termination(termination, best_values, evals_per_generation=50, force_at=None):
    state, generation = _fake_algorithm(best_values, evals_per_generation)
    for k in range(len(best_values)):
        generation(k)
        if force_at == k + 1:
            termination.force_termination = True
        termination.update(state)
        if termination.has_terminated():
            return k + 1
    return None


def test_stall_stops_after_exactly_n_non_improving_generations():
    values = [10.0, 9.0, 9.0, 8.0] + [8.0] * 10 + [1.0]
    termination = StopRule(stall_generations=5, max_generations=100).termination()
    assert _run_termination(termination, values) == 4 + 5
    assert termination.generations == 9 and termination.stalled == 5
    assert termination.reason == "stalled"


def test_stall_needs_a_strict_improvement():
    values = [5.0, 5.0, 5.0 - 1e-12, 5.0 - 1e-12, 5.0 - 1e-12]
    termination = StopRule(stall_generations=2, max_generations=100).termination()
    assert _run_termination(termination, values) == 5
    assert termination.reason == "stalled"


def test_stall_tolerance_ignores_crumbs_but_counts_progress_that_adds_up():
    crumbs = [100.0 * (1 - 1e-6) ** k for k in range(200)]  # 1e-6 a generation, forever
    assert (
        _run_termination(StopRule(stall_generations=5, max_generations=1000).termination(), crumbs)
        is None
    )  # the paper's rule
    tolerant = StopRule(
        stall_generations=5, max_generations=1000, stall_tolerance=1e-4
    ).termination()
    assert _run_termination(tolerant, crumbs) == 1 + 5 and tolerant.reason == "stalled"
    # 3e-5 a generation: each step is below the tolerance, but every 4th generation the gain
    # since the last counted improvement passes it, so a stall of 5 never comes.
    steady = [100.0 * (1 - 3e-5) ** k for k in range(200)]
    assert (
        _run_termination(
            StopRule(stall_generations=5, max_generations=1000, stall_tolerance=1e-4).termination(),
            steady,
        )
        is None
    )
    negative = [-100.0 - 1e-5 * k for k in range(50)]  # relative to |best| below zero too
    assert (
        _run_termination(
            StopRule(stall_generations=5, max_generations=1000, stall_tolerance=1e-4).termination(),
            negative,
        )
        == 6
    )


def test_stall_respects_max_generations():
    values = list(np.linspace(100, 0, 40))  # always improving
    termination = StopRule(stall_generations=3, max_generations=25).termination()
    assert _run_termination(termination, values) == 25
    assert termination.reason == "max_generations"
    assert termination.perc == 1.0


def test_stall_respects_max_evals():
    values = list(np.linspace(100, 0, 40))
    termination = StopRule(stall_generations=3, max_generations=25, max_evals=420).termination()
    assert _run_termination(termination, values, evals_per_generation=50) == 9  # 450 >= 420
    assert termination.reason == "max_evals"
    assert _run_termination(StopRule(max_evals=420).termination(), values, 50) == 9


def test_an_algorithm_may_stop_itself():
    values = list(np.linspace(100, 0, 40))
    termination = StopRule(stall_generations=3, max_generations=25).termination()
    assert _run_termination(termination, values, force_at=7) == 7
    assert termination.generations == 7  # the last generation is counted
    assert termination.reason == "algorithm"


def test_stall_termination_rejects_bad_limits():
    for args in [(None, 0, 10), (None, 5, 0), (0, 5, 10), (None, 5, 10, -0.1), (None, 5, 10, 1.5)]:
        with pytest.raises(ValueError):
            StopRule(*args)


def test_solve_stops_after_the_stall(env2):
    result = navopt.solve(env2, "ga", seed=2, stop=StopRule(stall_generations=5))
    best = [row["best"] for row in result.history]
    assert result.stop_reason == "stalled" and len(best) == result.generations > 6
    assert len(set(best[-6:])) == 1 and best[-7] > best[-6]  # 5 generations without a change


@pytest.mark.parametrize("algo", BUILTIN)
def test_solve_stops_near_max_evals(env2, algo):
    result = navopt.solve(env2, algo, seed=0, stop=StopRule(max_evals=700, stall_generations=1000))
    assert result.stop_reason == "max_evals"
    per_generation = {"ga": 50, "sa": 50, "hgsa": 100, "nsga2": 50}[algo]
    assert 700 <= result.evaluations < 700 + per_generation
    assert result.history[-1]["evaluations"] == result.evaluations


# -- (d) NSGA-II -----------------------------------------------------------------------------


def test_nsga2_returns_a_feasible_path(env2):
    result = navopt.solve(env2, "nsga2", seed=0, stop=StopRule(max_evals=3000))
    assert result.reached and not result.collision
    assert set(result.objectives) == {"length", "smoothness", "safety"}
    assert all(np.isfinite(v) for v in result.objectives.values())
    assert np.isfinite(result.fitness)
    assert result.path[0] == pytest.approx(env2.start)
    assert np.hypot(*(result.path[-1] - np.asarray(env2.goal))) < env2.tolerance
