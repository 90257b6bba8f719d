"""The paper's stop criterion (`StopRule`), for any pymoo algorithm (`StallTermination`): the
best solution found so far stays fixed for `stall_generations` consecutive generations; capped
by `max_generations` and, if given, `max_evals` (checked after each generation, so the last
generation may overshoot it).

"Best" is read from `algorithm.opt`, which every pymoo algorithm maintains: the least constraint
violation first, then the ideal point of the objectives (the best F for one objective). It
improves only when it strictly decreases — by more than `stall_tolerance` (relative) if one is
given: then a generation counts as an improvement only if an objective of the ideal point falls
below (1 − tol)·|its value at the last counted improvement| (for a positive value), so that
the real-coded algorithms' endless tiny gains do not keep a run alive, while slow steady
progress, which adds up past the tolerance, still does. The default 0 is the paper's rule.

An algorithm may also stop itself by setting `force_termination` (pymoo's CMA-ES does when the
cma package's own tolerances are met); that generation is still counted and `reason` is
"algorithm" unless one of the criteria above was met in the same generation.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from pymoo.core.termination import Termination

# The paper's stop rule as navopt applies it everywhere (solve, pareto, study, the CLI).
STALL_GENERATIONS = 20
MAX_GENERATIONS = 200


@dataclass(frozen=True)
class StopRule:
    """When a run stops, as one value carried from the CLI (or a caller) to the algorithm: the best
    stays fixed for `stall_generations` generations (gains below `stall_tolerance`, relative, do
    not count), or `max_generations` generations, or `max_evals` evaluations (None: no cap)."""

    max_evals: int | None = None
    stall_generations: int = STALL_GENERATIONS
    max_generations: int = MAX_GENERATIONS
    stall_tolerance: float = 0.0

    def __post_init__(self):
        if self.stall_generations < 1 or self.max_generations < 1:
            raise ValueError("stall_generations and max_generations must be at least 1")
        if self.max_evals is not None and self.max_evals < 1:
            raise ValueError("max_evals must be at least 1")
        if not 0.0 <= self.stall_tolerance <= 1.0:
            raise ValueError(f"stall_tolerance must be in [0, 1], got {self.stall_tolerance}")

    def termination(self) -> StallTermination:
        """A fresh pymoo Termination that applies this rule to one run."""
        return StallTermination(self)

    def to_dict(self) -> dict:
        return asdict(self)


PAPER_STOP = StopRule()  # the paper's rule, the default of every run


class StallTermination(Termination):
    """A `StopRule` applied to one run: counts generations and stalls, and says why it stopped."""

    def __init__(self, rule: StopRule | None = None):
        super().__init__()
        rule = rule or StopRule()
        self.rule = rule
        self.stall_generations = rule.stall_generations
        self.max_generations = rule.max_generations
        self.max_evals = rule.max_evals
        self.stall_tolerance = rule.stall_tolerance
        self.best = None  # (least CV, ideal point)
        self.stalled = 0
        self.generations = 0
        self.reason = ""

    def update(self, algorithm) -> float:
        if self.force_termination and not self.reason:
            self._update(algorithm)  # count the last generation and check the criteria
            self.reason = self.reason or "algorithm"
        return super().update(algorithm)

    def _update(self, algorithm) -> float:
        self.generations += 1
        F, cv = optimum(algorithm)
        current = (float(np.min(cv)), np.min(F[cv <= np.min(cv)], axis=0))
        if self.best is None or _improves(current, self.best, self.stall_tolerance):
            self.best = current
            self.stalled = 0
        else:
            self.stalled += 1
        progress = [
            self.stalled / self.stall_generations,
            self.generations / self.max_generations,
        ]
        if self.max_evals is not None:
            progress.append(algorithm.evaluator.n_eval / self.max_evals)
        reasons = ("stalled", "max_generations", "max_evals")
        if max(progress) >= 1.0:
            self.reason = reasons[int(np.argmax(progress))]
        return min(1.0, max(progress))


def optimum(algorithm) -> tuple[np.ndarray, np.ndarray]:
    """F (n, n_obj) and constraint violation (n,) of `algorithm.opt`, read from the individuals'
    attributes: pymoo's `Population.get` costs a chain of lookups per individual and key, which
    at every generation adds up to a share of the run."""
    opt = algorithm.opt
    return np.array([ind.F for ind in opt]), np.array([ind.CV[0] for ind in opt])


def _improves(current, best, tolerance: float) -> bool:
    if current[0] != best[0]:
        return current[0] < best[0]
    threshold = best[1] - tolerance * np.abs(best[1]) if tolerance else best[1]
    return bool(np.any(current[1] < threshold))
