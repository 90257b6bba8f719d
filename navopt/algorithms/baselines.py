"""The floors every optimiser must beat: uniform random search and the default parameters.

Both draw rows without feedback, so one engine, `BatchSearch`, serves them (and any ask/tell
optimiser, which also learns from each batch): each generation evaluates one batch of rows and
keeps the best so far apart from the batches, as
`BinaryAnnealingGA` does. On the single-objective problem that is the row of least fitness; on
the multi-objective one it is the non-dominated set of the feasible rows drawn (or, while none is
feasible, the rows of least constraint violation), which is what `algorithm.opt` reports and
navopt's stop rule watches. Evaluations are counted in the evaluator like every engine's, so
`max_evals`, stall and `max_generations` apply unchanged.
"""

from __future__ import annotations

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.individual import Individual
from pymoo.core.population import Population
from pymoo.util.nds.non_dominated_sorting import find_non_dominated

from navopt.algorithms.nsga2 import _violation
from navopt.options import integer
from navopt.params import DEFAULT_PARAMS


class BatchSearch(Algorithm):
    """Evaluates `_batch()` once per generation, hands the outcome to `_tell` and keeps the best
    rows so far: the engine of any ask/tell optimiser (plugins/navopt-nevergrad uses it)."""

    def _batch(self) -> np.ndarray:
        """The next rows to evaluate, inside the problem's bounds."""
        raise NotImplementedError

    def _tell(self, F: np.ndarray, cv: np.ndarray) -> None:
        """What the batch scored (objectives, constraint violations), for searches that learn."""

    def _initialize_infill(self):
        self.kept_X = np.empty((0, self.problem.n_var))
        self.kept_F = np.empty((0, self.problem.n_obj))
        self.kept_cv = np.empty(0)
        self._search()
        return None

    def _initialize_advance(self, infills=None, **kwargs):
        pass

    def _infill(self):
        return None

    def _advance(self, infills=None, **kwargs):
        self._search()

    def _set_optimum(self):
        self.opt = Population.new("X", self.kept_X, "F", self.kept_F)
        for ind, cv in zip(self.opt, self.kept_cv, strict=True):
            ind.CV = np.array([cv])
        self.pop = self.opt

    def _search(self):
        """Evaluate one batch, count it, and merge it into the kept rows."""
        X = self._batch()
        if self.problem.n_ieq_constr:
            F, G = self.problem.evaluate(X, return_values_of=["F", "G"])
            cv = _violation(np.asarray(G, dtype=float), **Individual.default_config()["cv_ieq"])
        else:
            F, cv = self.problem.evaluate(X, return_values_of=["F"]), np.zeros(len(X))
        self.evaluator.n_eval += len(X)
        F = np.asarray(F, dtype=float)
        self._tell(F, cv)
        X = np.concatenate([self.kept_X, X])
        F = np.concatenate([self.kept_F, F])
        cv = np.concatenate([self.kept_cv, cv])
        keep = self._best(F, cv)
        self.kept_X, self.kept_F, self.kept_cv = X[keep], F[keep], cv[keep]

    def _best(self, F: np.ndarray, cv: np.ndarray) -> np.ndarray:
        """Indices of the rows to keep: the first of least fitness for one objective (so an
        equal later row never replaces it); else the non-dominated feasible rows, or all rows of
        least violation while none is feasible."""
        least = cv <= cv.min()
        if F.shape[1] == 1:
            return np.array([np.flatnonzero(least)[np.argmin(F[least, 0])]])
        candidates = np.flatnonzero(least)
        if cv.min() > 0:
            return candidates
        return candidates[find_non_dominated(F[candidates])]


class RandomSearch(BatchSearch):
    """Uniform random search: `pop_size` rows a generation, uniform in the problem's bounds,
    drawn from the run's seeded generator."""

    def __init__(self, pop_size: int = 50, **kwargs):
        super().__init__(**kwargs)
        self.pop_size = integer("pop_size", pop_size, least=1)

    def _batch(self) -> np.ndarray:
        xl, xu = self.problem.xl, self.problem.xu
        return xl + (xu - xl) * self.random_state.random((self.pop_size, self.problem.n_var))


class DefaultRow(BatchSearch):
    """No search: `navopt.params.DEFAULT_PARAMS`, clipped into the problem's bounds, evaluated
    once; the run then stops itself (stop reason "algorithm")."""

    def _batch(self) -> np.ndarray:
        self.termination.force_termination = True
        row = np.clip(DEFAULT_PARAMS.to_array(), self.problem.xl, self.problem.xu)
        return row[None, :]
