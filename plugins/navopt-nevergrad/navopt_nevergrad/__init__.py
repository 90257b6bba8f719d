"""nevergrad's optimisers as navopt algorithms: NGOpt (its selector), CMA and TBPSA.

nevergrad is not pymoo: it asks for candidates and is told their losses. `NevergradSearch`
bridges the two on navopt's batch engine (`navopt.algorithms.baselines.BatchSearch`): each pymoo
generation asks `pop_size` candidates (the optimiser is built with `num_workers = pop_size`, so a
batch is what it expects), evaluates them as one batch and tells every loss back. nevergrad
searches the unit cube [0, 1]^n, mapped linearly onto the problem's bounds, which keeps its
default step (1/6 of the range) meaningful on every parameter and avoids its warning about
bounds that are narrow in its own units. Its generator is seeded from the run's
(`algorithm.random_state`), so the same seed gives the same result to the bit.
"""

from __future__ import annotations

import builtins
import math

import nevergrad as ng
import numpy as np
from nevergrad.optimization import metamodel

from navopt.algorithms.baselines import BatchSearch
from navopt.options import integer
from navopt.registry import plugin


def _float(value=0.0) -> float:
    """`float`, also of a one-element array."""
    if isinstance(value, np.ndarray) and value.size == 1:
        value = value.item()
    return builtins.float(value)


# nevergrad 1.0.12's meta-model, which NGOpt picks for small continuous problems, calls float() on
# the one-element array a scikit-learn model predicts (metamodel.learn_on_k_best; nevergrad issue
# 1612). NumPy 2.4 refuses that with a TypeError, raised while a Powell thread waits for the
# value, so the run fails and the process then hangs at exit. That call is the module's only
# use of float: give the module one that takes the element.
metamodel.float = _float


class NevergradSearch(BatchSearch):
    """The nevergrad optimiser registered as `optimizer`, asked and told in batches of
    `pop_size`. Its budget (which NGOpt reads to choose its method) is `budget`, or else what
    navopt's stop rule allows: `max_evals` rounded up to whole batches, or `max_generations`
    batches."""

    def __init__(self, optimizer: str, pop_size: int, budget: int | None = None, **kwargs):
        super().__init__(**kwargs)
        if optimizer not in ng.optimizers.registry:
            raise ValueError(f"nevergrad has no optimizer {optimizer!r}")
        self.optimizer_name = optimizer
        self.pop_size = integer("pop_size", pop_size, least=1)
        self.budget = integer("budget", budget, least=1, optional=True)

    def _setup(self, problem, **kwargs):
        if problem.n_obj != 1:
            raise ValueError("NevergradSearch optimises a single objective")
        space = ng.p.Array(shape=(problem.n_var,), lower=0.0, upper=1.0)
        space.random_state = np.random.RandomState(int(self.random_state.integers(2**32)))
        self.optimizer = ng.optimizers.registry[self.optimizer_name](
            parametrization=space, budget=self._budget(), num_workers=self.pop_size
        )

    def _budget(self) -> int | None:
        if self.budget is not None:
            return self.budget
        max_evals = getattr(self.termination, "max_evals", None)
        if max_evals is not None:
            return math.ceil(max_evals / self.pop_size) * self.pop_size
        max_generations = getattr(self.termination, "max_generations", None)
        return None if max_generations is None else max_generations * self.pop_size

    def _batch(self) -> np.ndarray:
        self.asked = [self.optimizer.ask() for _ in range(self.pop_size)]
        unit = np.clip([candidate.value for candidate in self.asked], 0.0, 1.0)
        xl, xu = self.problem.xl, self.problem.xu
        return np.clip(xl + (xu - xl) * unit, xl, xu)

    def _tell(self, F, cv):
        for candidate, loss in zip(self.asked, F[:, 0], strict=True):
            self.optimizer.tell(candidate, float(loss))


@plugin(description="nevergrad's NGOpt: picks its method from the budget, dimension and batch size")
def ngopt(*, pop_size=50, budget=None):
    return NevergradSearch("NGOpt", pop_size=pop_size, budget=budget)


@plugin(description="nevergrad's CMA-ES (its population = pop_size), on the unit cube")
def cma(*, pop_size=9, budget=None):
    return NevergradSearch("CMA", pop_size=pop_size, budget=budget)


@plugin(description="nevergrad's TBPSA: a population-size-adapting ES for noisy problems")
def tbpsa(*, pop_size=50, budget=None):
    return NevergradSearch("TBPSA", pop_size=pop_size, budget=budget)
