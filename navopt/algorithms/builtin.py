"""The built-in algorithm plugins, registered in navopt's pyproject.toml like any third party's.

Defaults are the paper's (section 5): population 50, p_c 0.8, p_m 0.02, η 0.9. The options'
types and ranges are checked where they enter the engine (`BinaryAnnealingGA`, `navopt.options`).
"""

from __future__ import annotations

from navopt.algorithms.annealing import BinaryAnnealingGA
from navopt.algorithms.baselines import DefaultRow, RandomSearch
from navopt.algorithms.nsga2 import ArrayNSGA2
from navopt.options import MAX_POPULATION, integer
from navopt.registry import plugin


@plugin(description="Binary GA of the paper: roulette wheel, one-point crossover, bit flips")
def ga(*, pop_size=50, bits=10, crossover_rate=0.8, mutation_rate=0.02):
    return BinaryAnnealingGA(
        pop_size=pop_size, bits=bits, crossover_rate=crossover_rate, mutation_rate=mutation_rate
    )


@plugin(description="Simulated annealing: pop_size independent Metropolis chains, T ← η·T")
def sa(*, pop_size=50, bits=10, sa_moves=1, cooling=0.9, t0=None, neighbour_scale=0.1):
    return BinaryAnnealingGA(
        pop_size=pop_size,
        bits=bits,
        genetic=False,
        sa_moves=sa_moves,
        cooling=cooling,
        t0=t0,
        neighbour_scale=neighbour_scale,
    )


@plugin(description="HGSA (Procedure 1): a GA generation, then S Metropolis moves per individual")
def hgsa(
    *,
    pop_size=50,
    bits=10,
    crossover_rate=0.8,
    mutation_rate=0.02,
    sa_moves=1,
    cooling=0.9,
    t0=None,
    neighbour_scale=0.1,
):
    return BinaryAnnealingGA(
        pop_size=pop_size,
        bits=bits,
        crossover_rate=crossover_rate,
        mutation_rate=mutation_rate,
        sa_moves=sa_moves,
        cooling=cooling,
        t0=t0,
        neighbour_scale=neighbour_scale,
    )


@plugin(multi_objective=True, description="pymoo's NSGA-II on length, smoothness and safety")
def nsga2(*, pop_size=50):
    return ArrayNSGA2(pop_size=integer("pop_size", pop_size, least=1, most=MAX_POPULATION))


@plugin(description="Uniform random search: pop_size rows a generation in the bounds, best kept")
def random(*, pop_size=50):
    return RandomSearch(pop_size=integer("pop_size", pop_size, least=1, most=MAX_POPULATION))


@plugin(
    multi_objective=True,
    description="Uniform random search; the result is the non-dominated set of the rows drawn",
)
def random_mo(*, pop_size=50):
    return RandomSearch(pop_size=integer("pop_size", pop_size, least=1, most=MAX_POPULATION))


@plugin(description="No search: the documented default parameters, one evaluation")
def default(*, pop_size=None):
    """`pop_size` is accepted and unused, so that a study's options for every algorithm
    (`navopt study --option pop_size=N`) can include `default`."""
    integer("pop_size", pop_size, least=1, optional=True)
    return DefaultRow()
