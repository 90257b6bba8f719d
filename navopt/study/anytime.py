"""Anytime records: a run's best-so-far fitness against its evaluation count, small enough to
store for every run and exact enough for runtime distributions (ECDFs over targets).

The record is read off the run's history (one row per generation) and keeps only what a
best-so-far curve needs: the first generation with a feasible best, the later generations where
the best improved, at most one per 1/`PER_DECADE` of a decade of evaluations (the last
improvement in it), and the run's last generation. The curve it describes, best(e) = the value
of the last point at or before e, is therefore exact at every kept point and at the end of every
log-spaced bucket, and in between never better than the run was: a target is never reached
earlier than it was, and at most 6 % (10^(1/40)) later. A run of 10^5 evaluations keeps at most
5·40 + 2 points.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

PER_DECADE = 40


def anytime(history: Iterable[Mapping[str, Any]]) -> list[list[float]]:
    """[[evaluations, best], ...] of a `SolveResult.history`, thinned as the module says;
    generations with nothing feasible yet (best null or infinite) are left out."""
    points: list[list[float]] = []
    last = None
    for row in history:
        best = row["best"]
        if best is None or not math.isfinite(best):
            continue
        evaluations = int(row["evaluations"])
        last = [evaluations, float(best)]
        if points and best >= points[-1][1]:
            continue
        if len(points) > 1 and _bucket(points[-1][0]) == _bucket(evaluations):
            points[-1] = last
        else:
            points.append(last)
    if last is not None and last[0] > points[-1][0]:
        points.append(last)
    return points


def _bucket(evaluations: int) -> int:
    return math.floor(PER_DECADE * math.log10(max(evaluations, 1)))


def record(row: Mapping[str, Any]) -> list[list[float]] | None:
    """The anytime record of a stored run (`load_rows(..., with_result=True)`): its `anytime`
    column, or for a run stored before schema version 4 (NULL there) the same record computed
    from its result's history; None for a planner's or a failed run."""
    if row.get("anytime") is not None:
        return row["anytime"]
    result = row.get("result")
    if row.get("kind") != "algorithm" or row.get("status") != "ok" or not result:
        return None
    return anytime(result["history"])
