"""pymoo's NSGA-II, stepped on numpy arrays.

pymoo keeps an algorithm's state as `Individual` objects and reads or writes every attribute
with a Python loop over them (`Population.get`/`set`, `split_by_feasibility`, the binary
tournament). At population 50 that bookkeeping costs about 4 ms a generation, more than
navigating and scoring the 50 paths. `ArrayNSGA2` is pymoo's `NSGA2` (same class, constructor,
defaults and operator objects) whose generation step keeps X, F, CV, rank and crowding in arrays
aligned with `self.pop`, and calls pymoo's own pieces on them: the crossover's and mutation's
`_do`, the non-dominated sorting, the crowding function, `randomized_argsort`, `cdist`. Only
pymoo's per-individual wrappers are replaced, draw for draw, so a seed gives pymoo's NSGA2
result to the bit (tests/test_nsga2.py checks it, also on pymoo's own test problems).

Operators whose wrappers are not the ones reproduced here are refused at construction.
"""

from __future__ import annotations

import math

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2, binary_tournament
from pymoo.core.crossover import Crossover
from pymoo.core.duplicate import DefaultDuplicateElimination, NoDuplicateElimination, default_attr
from pymoo.core.individual import Individual
from pymoo.core.mating import Mating
from pymoo.core.mutation import Mutation
from pymoo.core.population import Population
from pymoo.core.repair import NoRepair
from pymoo.core.variable import get
from pymoo.operators.selection.tournament import TournamentSelection
from pymoo.operators.survival.rank_and_crowding import RankAndCrowding
from pymoo.util.misc import cdist, random_permutations
from pymoo.util.randomized_argsort import randomized_argsort


class ArrayNSGA2(NSGA2):
    def __init__(self, pop_size=100, **kwargs):
        super().__init__(pop_size=pop_size, **kwargs)
        _check_supported(self)
        self._cv_eps = Individual.default_config()["cv_eps"]
        self._X = self._F = self._cv = self._rank = self._crowding = None  # rows of self.pop

    # -- pymoo's hooks -----------------------------------------------------------------------

    def _initialize_advance(self, infills=None, **kwargs):
        X, F, cv = _arrays(infills)
        self._survive(infills, X, F, cv, n_survive=len(infills))

    def _infill(self):
        X = self._mate(self.n_offsprings)
        if len(X) == 0:
            self.termination.force_termination = True
            return None
        return Population.new("X", X)

    def _advance(self, infills=None, **kwargs):
        X, F, cv = _arrays(infills)
        self._survive(
            Population.merge(self.pop, infills),
            np.concatenate([self._X, X]),
            np.concatenate([self._F, F]),
            np.concatenate([self._cv, cv]),
            n_survive=self.pop_size,
        )

    def _set_optimum(self, **kwargs):
        if not np.any(self._cv <= self._cv_eps):
            self.opt = self.pop[[np.argmin(self._cv)]]
        else:
            self.opt = self.pop[self._rank == 0]

    # -- survival: Survival.do + RankAndCrowding._do -----------------------------------------

    def _survive(self, pop, X, F, cv, n_survive):
        n_survive = min(n_survive, len(pop))
        rank = np.full(len(pop), -1)
        crowding = np.full(len(pop), np.nan)
        if self.survival.filter_infeasible and self.problem.has_constraints():
            feasible = np.flatnonzero(cv <= self._cv_eps)
            infeasible = np.flatnonzero(~(cv <= self._cv_eps))
            infeasible = infeasible[np.argsort(cv[infeasible])]
            survivors = np.empty(0, dtype=int)
            if len(feasible) > 0:
                n = min(len(feasible), n_survive)
                survivors = self._rank_and_crowd(F, feasible, n, rank, crowding)
            n_remaining = n_survive - len(survivors)
            if n_remaining > 0:
                survivors = np.concatenate([survivors, infeasible[:n_remaining]])
        else:
            survivors = self._rank_and_crowd(F, np.arange(len(pop)), n_survive, rank, crowding)

        self.pop = pop[survivors]
        self._X, self._F, self._cv = X[survivors], F[survivors], cv[survivors]
        self._rank, self._crowding = rank[survivors], crowding[survivors]
        for ind, k, d in zip(self.pop, self._rank, self._crowding, strict=True):
            if k >= 0:  # as pymoo, only the ranked (feasible) individuals carry these
                ind.data["rank"], ind.data["crowding"] = int(k), d

    def _rank_and_crowd(self, F, rows, n_survive, rank, crowding):
        """The survivors among `rows`, in pymoo's order; fills `rank` and `crowding` in place."""
        survival = self.survival
        F = F[rows].astype(float, copy=False)
        survivors = []
        for k, front in enumerate(survival.nds.do(F, n_stop_if_ranked=n_survive)):
            keep = np.arange(len(front))
            if len(survivors) + len(front) > n_survive:
                n_remove = len(survivors) + len(front) - n_survive
                front_crowding = survival.crowding_func.do(F[front, :], n_remove=n_remove)
                keep = randomized_argsort(
                    front_crowding,
                    order="descending",
                    method="numpy",
                    random_state=self.random_state,
                )[:-n_remove]
            else:
                front_crowding = survival.crowding_func.do(F[front, :], n_remove=0)
            rank[rows[front]] = k
            crowding[rows[front]] = front_crowding
            survivors.extend(front[keep])
        return rows[np.asarray(survivors, dtype=int)]

    # -- mating: InfillCriterion.do + Mating._do ---------------------------------------------

    def _mate(self, n_offsprings):
        mating, crossover = self.mating, self.mating.crossover
        off = np.empty((0, self.problem.n_var))
        n_infills = 0
        while len(off) < n_offsprings:
            n_remaining = n_offsprings - len(off)
            n_matings = math.ceil(n_remaining / crossover.n_offsprings)
            parents = self._tournament(n_matings, crossover.n_parents)
            X = self._mutate(self._cross(parents))
            X = self._drop_duplicates(X, self._X, off)
            off = np.concatenate([off, X[:n_remaining]])
            n_infills += 1
            if n_infills >= mating.n_max_iterations:
                break
        return off

    def _tournament(self, n_select, n_parents):
        """TournamentSelection._do with pymoo's binary_tournament, on the arrays."""
        pressure = self.mating.selection.pressure
        n_random = n_select * n_parents * pressure
        n_perms = math.ceil(n_random / len(self._X))
        P = random_permutations(n_perms, len(self._X), random_state=self.random_state)
        P = np.reshape(P[:n_random], (n_select * n_parents, pressure))
        a, b = P[:, 0], P[:, 1]
        cv_a, cv_b = self._cv[a], self._cv[b]
        F_a, F_b = self._F[a], self._F[b]
        cd_a, cd_b = self._crowding[a], self._crowding[b]
        a_better = np.any(F_a < F_b, axis=1)
        b_better = np.any(F_b < F_a, axis=1)
        infeasible = (cv_a > 0.0) | (cv_b > 0.0)
        # The first comparison that decides wins: CV if either is infeasible, else domination,
        # else crowding; -1 marks a tie, broken by a random choice in tournament order.
        feasible_winner = np.where(a_better & ~b_better, a, np.where(b_better & ~a_better, b, -1))
        feasible_winner = np.where(
            feasible_winner >= 0,
            feasible_winner,
            np.where(cd_a > cd_b, a, np.where(cd_b > cd_a, b, -1)),
        )
        infeasible_winner = np.where(cv_a < cv_b, a, np.where(cv_b < cv_a, b, -1))
        winner = np.where(infeasible, infeasible_winner, feasible_winner)
        for i in np.flatnonzero(winner < 0):
            winner[i] = self.random_state.choice([a[i], b[i]])
        return np.reshape(winner, (n_select, n_parents))

    def _cross(self, parents):
        """Crossover.do: each mating crosses with probability `prob`, or copies its parents."""
        crossover = self.mating.crossover
        X = np.swapaxes(self._X[parents], 0, 1)
        n_matings = X.shape[1]
        cross = self.random_state.random(n_matings) < get(crossover.prob, size=n_matings)
        Xp = np.copy(X)
        if np.any(cross):
            Q = crossover._do(self.problem, X, random_state=self.random_state)
            Xp[:, cross] = Q[:, cross]
        return Xp.reshape(-1, X.shape[-1])

    def _mutate(self, X):
        """Mutation.do: each offspring takes its mutated copy with probability `prob`."""
        mutation = self.mating.mutation
        Xp = mutation._do(self.problem, X, random_state=self.random_state)
        mutate = self.random_state.random(size=len(X)) <= get(mutation.prob, size=len(X))
        X[mutate] = Xp[mutate]
        return X

    def _drop_duplicates(self, X, *others):
        """DefaultDuplicateElimination.do(X, *others) on the decision vectors."""
        if isinstance(self.eliminate_duplicates, NoDuplicateElimination) or len(X) == 0:
            return X
        X = X[~_duplicated(X, None, self.eliminate_duplicates.epsilon)]
        for other in others:
            if len(other) > 0:
                if len(X) == 0:
                    break
                X = X[~_duplicated(X, other, self.eliminate_duplicates.epsilon)]
        return X


def _duplicated(X, other, epsilon):
    """Rows of X within epsilon of a row of `other`, or of an earlier row of X if it is None."""
    if other is None:
        return np.any((cdist(X, X) <= epsilon) & np.tri(len(X), k=-1, dtype=bool), axis=1)
    return np.any(cdist(X, other) <= epsilon, axis=1)


def _arrays(pop):
    """X, F and CV of freshly evaluated individuals.

    CV is pymoo's `Individual.CV` (`calc_cv` under the default config) computed for all rows at
    once and stored on the individuals, which would otherwise compute it one by one on first use.
    """
    X = np.array([ind.X for ind in pop])
    F = np.array([ind.F for ind in pop])
    config = Individual.default_config()
    cv = _violation(np.array([ind.G for ind in pop]), **config["cv_ieq"]) + _violation(
        np.abs(np.array([ind.H for ind in pop])), **config["cv_eq"]
    )
    for ind, violation in zip(pop, cv, strict=True):
        ind.CV = np.array([violation])
    return X, F, cv


def _violation(C, eps, scale, pow, func):
    """pymoo's constr_to_cv, row by row."""
    if C.shape[1] == 0:
        return np.zeros(len(C))
    c = np.maximum(0.0, C - eps)
    if scale is not None:
        c = c / scale
    if pow is not None:
        c = c**pow
    return func(c, axis=1)


def _check_supported(algorithm):
    """Refuse operators whose pymoo wrappers `ArrayNSGA2` does not reproduce."""
    mating = algorithm.mating
    selection, crossover, mutation = mating.selection, mating.crossover, mating.mutation
    checks = {
        "mating": type(mating) is Mating,
        "selection": type(selection) is TournamentSelection
        and selection.func_comp is binary_tournament
        and selection.pressure == 2,
        "crossover": isinstance(crossover, Crossover)
        and type(crossover).do is Crossover.do
        and crossover.n_offsprings == crossover.n_parents,
        "mutation": isinstance(mutation, Mutation) and type(mutation).do is Mutation.do,
        "survival": isinstance(algorithm.survival, RankAndCrowding)
        and type(algorithm.survival).do is RankAndCrowding.do
        and type(algorithm.survival)._do is RankAndCrowding._do,
        "eliminate_duplicates": isinstance(algorithm.eliminate_duplicates, NoDuplicateElimination)
        or (
            type(algorithm.eliminate_duplicates) is DefaultDuplicateElimination
            and algorithm.eliminate_duplicates.func is default_attr
        ),
        "repair": isinstance(algorithm.repair, NoRepair),
        "tournament_type": algorithm.tournament_type == "comp_by_dom_and_crowding",
        "operator vtype or repair": all(
            operator.vtype is None and operator.repair is None
            for operator in (selection, crossover, mutation)
        ),
    }
    unsupported = [name for name, ok in checks.items() if not ok]
    if unsupported:
        raise ValueError(
            f"ArrayNSGA2 does not reproduce pymoo's NSGA2 with this {', '.join(unsupported)}; "
            "use pymoo.algorithms.moo.nsga2.NSGA2"
        )
