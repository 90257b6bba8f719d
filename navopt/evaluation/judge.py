"""navopt's verdict on a polyline from the start, whoever drew it (the navigator, a planner, a
saved result): its metrics, whether it reached the goal's Tol disc, whether it collided, and, on
request, how its length compares with the reference optimum (navopt.geometry.optimum). The solver,
the planners and the figures all judge a path here, so they cannot disagree."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from navopt.evaluation.metrics import measure
from navopt.evaluation.navigator import Path
from navopt.geometry.optimum import against_optimum


@dataclass(frozen=True)
class Verdict:
    metrics: dict[str, float]  # navopt.evaluation.metrics.METRIC_NAMES
    reached: bool  # the last point lies within Tol of the goal
    collision: bool  # some segment touches an obstacle or leaves the bounds
    reference: dict[str, Any] | None  # navopt.geometry.optimum.against_optimum, if asked for

    @property
    def arrived(self) -> bool:
        """Reached the goal without a collision: only such a path has length ratios."""
        return self.reached and not self.collision


def judge(scenario, points, *, reference: bool = True, metrics=None) -> Verdict:
    """The verdict on `points` ((n, 2)) in `scenario`. `metrics` spares measuring again a path
    the caller has measured; `reference=False` spares the shortest-path searches."""
    points = np.asarray(points, dtype=float)
    if metrics is None:
        path = Path(points, reached=False, collision=False, steps=len(points) - 1)
        metrics = measure(scenario, path)
    collision = bool(metrics["collisions"] > 0)
    reached = bool(math.dist(points[-1], scenario.goal) < scenario.tolerance)
    figures = None
    if reference:
        arrived = reached and not collision
        figures = against_optimum(scenario, points, metrics["d_min"], arrived=arrived)
    return Verdict(metrics=metrics, reached=reached, collision=collision, reference=figures)
