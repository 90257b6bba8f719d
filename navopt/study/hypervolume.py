"""Anytime hypervolume of a multi-objective run (issue 20 §2): the hypervolume of the feasible
non-dominated set of every row evaluated so far, against the evaluation count.

The objectives are divided by a fixed reference point per instance and the hypervolume is that of
the unit box [0, 1]^m (navopt.pareto's normalisation: `reference_point` bounds every feasible
solution of a scenario, so the value does not depend on what a run found and is comparable
across runs and algorithms). It is measured on the archive of all rows the problem evaluated,
not on the algorithm's population, so an algorithm that forgets a good row is not rewarded for
it, and the count is the problem's own (rows evaluated), the same for every algorithm.

The record is thinned as navopt.study.anytime thins best-so-far fitness (the loss 1 − HV is what
is minimised), so it stays small and is exact at every kept point.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pymoo.indicators.hv import HV
from pymoo.util.nds.non_dominated_sorting import find_non_dominated

from navopt.models.base import D_MIN_FLOOR
from navopt.study.anytime import anytime


def reference_point(scenario) -> np.ndarray:
    """The fixed hypervolume reference point of `scenario`: the most length (max_steps of the
    largest step), reversals (max_steps) and 1/d_min (1/D_MIN_FLOOR) any path can have, so it
    bounds every feasible path (navopt.pareto's module docstring)."""
    step_hi = scenario.param_bounds["step"][1]
    return np.array([scenario.max_steps * step_hi, float(scenario.max_steps), 1.0 / D_MIN_FLOOR])


def normalised_hypervolume(objectives, reference) -> float:
    """Hypervolume of `objectives` ((n, m), minimised) divided by the box [0, reference]: the
    share of that box they dominate, in [0, 1]. 0 for no rows."""
    ref = np.asarray(reference, dtype=float)
    F = np.asarray(objectives, dtype=float).reshape(-1, len(ref))
    if not len(F):
        return 0.0
    return float(HV(ref_point=np.ones(len(ref)))(np.minimum(F / ref, 1.0)))


class HypervolumeTrace:
    """Watches a pymoo Problem's evaluations (`watch`) and records the normalised hypervolume of
    the feasible rows seen so far after each batch."""

    def __init__(self, reference):
        self.reference = np.asarray(reference, dtype=float)
        self.front = np.empty((0, len(self.reference)))
        self.evaluations = 0
        self.rows: list[dict[str, Any]] = []  # as a SolveResult history: evaluations, best

    def watch(self, problem):
        """`problem`, its evaluations recorded here (pymoo calls `_evaluate` once per batch)."""
        inner = problem._evaluate

        def _evaluate(X, out, *args, **kwargs):
            inner(X, out, *args, **kwargs)
            self.add(out["F"], out.get("G"))

        problem._evaluate = _evaluate
        return problem

    def add(self, F, G=None) -> None:
        """One evaluated batch: objectives (n, m) and constraints (n, k) or None (≤ 0 holds)."""
        F = np.asarray(F, dtype=float).reshape(-1, len(self.reference))
        self.evaluations += len(F)
        feasible = np.ones(len(F), bool) if G is None else (np.asarray(G) <= 0).all(axis=1)
        merged = np.concatenate([self.front, F[feasible & np.isfinite(F).all(axis=1)]])
        if len(merged):
            self.front = merged[find_non_dominated(merged)]
        loss = 1.0 - normalised_hypervolume(self.front, self.reference)
        self.rows.append({"evaluations": self.evaluations, "best": loss})

    def record(self) -> list[list[float]]:
        """[[evaluations, hypervolume], ...], thinned (navopt.study.anytime.anytime)."""
        return [[e, 1.0 - loss] for e, loss in anytime(self.rows)]
