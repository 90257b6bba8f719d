"""The paper's optimisers as one pymoo `Algorithm` over binary chromosomes (sections 4.1 and 5).

A chromosome is seven sub-strings of `bits` bits, one per field parameter, plain binary,
decoded linearly onto the problem's bounds. One generation is:

1. GA step (if `genetic`): roulette-wheel selection, one-point crossover with probability p_c,
   bit-flip mutation with probability p_m per bit; the offspring are evaluated.
2. SA step (if `sa_moves` = S > 0): every individual makes S Metropolis moves at the current
   temperature T — a neighbour is accepted with probability min{1, exp(−Δf/T)}.
3. T ← η·T.

GA is (1) alone, SA is (2) alone with the population as independent chains, HGSA is (1)+(2)
(Procedure 1). The best solution found so far is kept apart from the population and is what
`algorithm.opt` reports. Choices the paper leaves open are documented in docs/algorithms.md.
"""

from __future__ import annotations

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.population import Population

from navopt.options import MAX_MOVES, MAX_POPULATION, integer, number


class BinaryEncoding:
    """Plain binary sub-strings decoded linearly: value = xl + (xu − xl)·k / (2^bits − 1)."""

    def __init__(self, xl, xu, bits: int):
        if not 2 <= bits <= 30:
            raise ValueError(f"bits must be between 2 and 30, got {bits}")
        self.xl = np.asarray(xl, dtype=float)
        self.xu = np.asarray(xu, dtype=float)
        self.bits = bits
        self.levels = (1 << bits) - 1
        self.weights = 1 << np.arange(bits - 1, -1, -1, dtype=np.int64)  # most significant first

    @property
    def n_bits(self) -> int:
        return len(self.xl) * self.bits

    def integers(self, chromosomes: np.ndarray) -> np.ndarray:
        genes = chromosomes.reshape(len(chromosomes), len(self.xl), self.bits)
        return genes.astype(np.int64) @ self.weights

    def chromosomes(self, integers: np.ndarray) -> np.ndarray:
        bits = (integers[:, :, None] >> np.arange(self.bits - 1, -1, -1)) & 1
        return bits.reshape(len(integers), self.n_bits).astype(np.uint8)

    def decode(self, chromosomes: np.ndarray) -> np.ndarray:
        return self.xl + (self.xu - self.xl) * self.integers(chromosomes) / self.levels


def roulette_wheel(fitness: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of n parents drawn with probability proportional to (f_worst − f): fitness-
    proportional selection for a minimised fitness (the worst individual gets no share; if all
    are equal the draw is uniform)."""
    score = fitness.max() - fitness
    total = score.sum()
    p = score / total if total > 0 else np.full(len(fitness), 1.0 / len(fitness))
    return rng.choice(len(fitness), size=n, p=p)


def initial_temperature(fitness: np.ndarray) -> float:
    """White's rule (T0 = the spread of the cost) applied to the best quarter of the initial
    population: the spread of all of it is dominated by penalised failures (eq. 11) and would
    make the first ~50 generations a random walk. 1.0 if that spread is 0."""
    best = np.sort(fitness)[: max(2, len(fitness) // 4)]
    spread = float(np.std(best))
    return spread if spread > 0 else 1.0


class BinaryAnnealingGA(Algorithm):
    """GA, SA or HGSA on a single-objective problem (see the module docstring)."""

    def __init__(
        self,
        pop_size: int = 50,
        bits: int = 10,
        genetic: bool = True,
        crossover_rate: float = 0.8,
        mutation_rate: float = 0.02,
        sa_moves: int = 0,
        cooling: float = 0.9,
        t0: float | None = None,
        neighbour_scale: float = 0.1,
        **kwargs,
    ):
        super().__init__(**kwargs)
        integer("pop_size", pop_size, most=MAX_POPULATION)
        integer("bits", bits)
        integer("sa_moves", sa_moves, most=MAX_MOVES)
        for name, value in (
            ("crossover_rate", crossover_rate),
            ("mutation_rate", mutation_rate),
            ("cooling", cooling),
            ("neighbour_scale", neighbour_scale),
        ):
            number(name, value)
        number("t0", t0, optional=True)
        if pop_size < 2 or (genetic and pop_size % 2):
            raise ValueError(f"pop_size must be an even number >= 2, got {pop_size}")
        if not genetic and sa_moves < 1:
            raise ValueError("without the GA step, sa_moves must be at least 1")
        for name, value in (("crossover_rate", crossover_rate), ("mutation_rate", mutation_rate)):
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")
        if not 0.0 < cooling <= 1.0:
            raise ValueError(f"cooling must be in (0, 1], got {cooling}")
        if t0 is not None and t0 <= 0:
            raise ValueError(f"t0 must be positive, got {t0}")
        if not 2 <= bits <= 30:  # checked again by BinaryEncoding; here so solve reports it
            raise ValueError(f"bits must be between 2 and 30, got {bits}")
        if sa_moves < 0:
            raise ValueError(f"sa_moves must be at least 0, got {sa_moves}")
        if neighbour_scale < 0:
            raise ValueError(f"neighbour_scale must be non-negative, got {neighbour_scale}")
        self.pop_size = pop_size
        self.bits = bits
        self.genetic = genetic
        self.crossover_rate = crossover_rate
        self.mutation_rate = mutation_rate
        self.sa_moves = sa_moves
        self.cooling = cooling
        self.t0 = t0
        self.neighbour_scale = neighbour_scale

    def _setup(self, problem, **kwargs):
        if problem.n_obj != 1:
            raise ValueError("BinaryAnnealingGA optimises a single objective")
        self.encoding = BinaryEncoding(problem.xl, problem.xu, self.bits)

    # -- pymoo hooks ---------------------------------------------------------------------------

    def _initialize_infill(self):
        rng = self.random_state
        self.chromosomes = rng.integers(0, 2, size=(self.pop_size, self.encoding.n_bits)).astype(
            np.uint8
        )
        self.best_X, self.best_f = None, np.inf
        self.fitness = self._evaluate(self.chromosomes)
        self.temperature = self.t0 if self.t0 is not None else initial_temperature(self.fitness)
        return None

    def _initialize_advance(self, infills=None, **kwargs):
        self._sync_population()

    def _infill(self):
        return None

    def _advance(self, infills=None, **kwargs):
        if self.genetic:
            self.chromosomes = self._breed()
            self.fitness = self._evaluate(self.chromosomes)
        for _ in range(self.sa_moves):
            self._metropolis_round()
        self.temperature *= self.cooling
        self._sync_population()

    def _set_optimum(self):
        self.opt = Population.new("X", self.best_X[None, :], "F", np.array([[self.best_f]]))

    # -- the operators -------------------------------------------------------------------------

    def _evaluate(self, chromosomes: np.ndarray) -> np.ndarray:
        """Fitness of each chromosome, counting evaluations and keeping the best so far."""
        X = self.encoding.decode(chromosomes)
        f = np.asarray(self.problem.evaluate(X, return_values_of=["F"]), dtype=float)[:, 0]
        self.evaluator.n_eval += len(X)
        k = int(np.argmin(f))
        if f[k] < self.best_f:
            self.best_f, self.best_X = float(f[k]), X[k].copy()
        return f

    def _breed(self) -> np.ndarray:
        rng = self.random_state
        parents = self.chromosomes[roulette_wheel(self.fitness, self.pop_size, rng)]
        a, b = parents[0::2].copy(), parents[1::2].copy()
        cross = rng.random(len(a)) < self.crossover_rate
        cut = rng.integers(1, self.encoding.n_bits, size=len(a))
        tail = (np.arange(self.encoding.n_bits)[None, :] >= cut[:, None]) & cross[:, None]
        a[tail], b[tail] = parents[1::2][tail], parents[0::2][tail]
        children = np.empty_like(parents)
        children[0::2], children[1::2] = a, b
        flips = rng.random(children.shape) < self.mutation_rate
        return children ^ flips.astype(np.uint8)

    def _neighbours(self) -> np.ndarray:
        """Move one random sub-string of each chromosome by a rounded Gaussian step of
        `neighbour_scale` of its range (at least one level), clipped to the range."""
        rng = self.random_state
        n = len(self.chromosomes)
        ints = self.encoding.integers(self.chromosomes)
        gene = rng.integers(0, ints.shape[1], size=n)
        delta = np.rint(rng.normal(0.0, self.neighbour_scale * self.encoding.levels, size=n))
        delta = np.where(delta == 0, rng.choice([-1, 1], size=n), delta).astype(np.int64)
        rows = np.arange(n)
        ints[rows, gene] = np.clip(ints[rows, gene] + delta, 0, self.encoding.levels)
        return self.encoding.chromosomes(ints)

    def _metropolis_round(self):
        rng = self.random_state
        candidates = self._neighbours()
        f_new = self._evaluate(candidates)
        delta = f_new - self.fitness
        with np.errstate(over="ignore"):
            accept = (delta <= 0) | (rng.random(len(delta)) < np.exp(-delta / self.temperature))
        self.chromosomes[accept] = candidates[accept]
        self.fitness[accept] = f_new[accept]

    # -- the pymoo population, built only when read ---------------------------------------------
    # The engine works on `chromosomes` and `fitness`; a pymoo Population of Individuals costs
    # about as much as the GA step itself, and nothing reads it during a run unless a callback
    # or the display does. So `pop` is built from the current state on first read after each
    # generation (the same object until the next generation).

    @property
    def pop(self):
        if self._pop_stale:
            X = self.encoding.decode(self.chromosomes)
            self._pop = Population.new("X", X, "F", self.fitness[:, None])
            self._pop_stale = False
        return self._pop

    @pop.setter
    def pop(self, value):
        self._pop, self._pop_stale = value, False

    def _sync_population(self):
        self._pop_stale = True
