"""Extra navopt algorithms: pymoo's DE, CMA-ES and PSO on the single-objective problem.

Each plugin is a factory: called with keyword options it returns a pymoo `Algorithm`. navopt
passes the termination (stall / max_generations / max_evals) and the seed to `minimize`, so the
factories pass neither. Options are checked here with navopt's shared checks (`navopt.options`),
so that a bad value fails before the run (navopt turns the ValueError into a PluginError).
"""

from __future__ import annotations

from pymoo.algorithms.soo.nonconvex.cmaes import CMAES
from pymoo.algorithms.soo.nonconvex.de import DE
from pymoo.algorithms.soo.nonconvex.pso import PSO

from navopt.options import MAX_MOVES, MAX_POPULATION, integer, number, text
from navopt.registry import plugin


@plugin(description="pymoo's differential evolution (DE/rand/1/bin by default)")
def de(*, pop_size=50, variant="DE/rand/1/bin", CR=0.9, F=0.8):  # noqa: N803 (pymoo's names)
    integer("pop_size", pop_size, least=4, most=MAX_POPULATION)
    number("CR", CR)
    number("F", F)
    if text("variant", variant).count("/") != 3:
        raise ValueError(f"variant must look like DE/rand/1/bin, got {variant!r}")
    return DE(pop_size=pop_size, variant=variant, CR=CR, F=F)


class SeededCMAES(CMAES):
    """pymoo's CMAES hands its seed to the cma package, which reads 0 as "seed from the clock":
    derive a non-zero cma seed from pymoo's seeded generator instead."""

    def _setup(self, problem, **kwargs):
        super()._setup(problem, **kwargs)
        self.options["seed"] = int(self.random_state.integers(1, 2**31))


@plugin(description="pymoo's CMA-ES (cma package) on bounds normalised to [0, 1]")
def cmaes(*, pop_size=None, sigma=0.25, restarts=0):
    integer("pop_size", pop_size, least=2, most=MAX_POPULATION, optional=True)
    integer("restarts", restarts, least=0, most=MAX_MOVES)
    if not 0 < number("sigma", sigma) <= 1:
        raise ValueError(f"sigma must be in (0, 1], got {sigma!r}")
    return SeededCMAES(pop_size=pop_size, sigma=sigma, restarts=restarts)


def pso(*, pop_size=50, w=0.9, c1=2.0, c2=2.0):
    """pymoo's particle swarm optimisation (adaptive inertia and acceleration)"""
    integer("pop_size", pop_size, least=2, most=MAX_POPULATION)
    for name, value in (("w", w), ("c1", c1), ("c2", c2)):
        number(name, value)
    return PSO(pop_size=pop_size, w=w, c1=c1, c2=c2)
