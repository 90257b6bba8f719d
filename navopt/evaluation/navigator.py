"""Navigation, whatever the model: a scenario and parameter rows in, `Path`s out.

The scenario's field model (navopt.models) supplies the compiled kernel; this module wraps what it
returns. `navigate_batch` runs a whole population of parameter vectors in one compiled, parallel
call: it is the hot loop of every optimiser. `navigate` runs one parameter set without a thread
pool and measures its collision. `field` is the model's field at points, the one the robot
follows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navopt.evaluation.metrics import clearance_inputs, polyline_clearance
from navopt.params import FieldParams


@dataclass(frozen=True)
class Path:
    """A navigated path: `points` holds the start and every point stepped to (steps + 1 rows)."""

    points: np.ndarray
    reached: bool
    collision: bool
    steps: int
    stuck_at: int = -1  # first step at which the robot was detected stuck, -1 if never

    @property
    def stuck(self) -> bool:
        return self.stuck_at >= 0

    @property
    def length(self) -> float:
        return float(np.hypot(*np.diff(self.points, axis=0).T).sum())


@dataclass(frozen=True)
class PathBatch:
    """Paths of a population: path k is `points[k, : steps[k] + 1]`."""

    points: np.ndarray  # (n, max_steps + 1, 2), rows past a path's end are unspecified
    steps: np.ndarray  # (n,) int64
    reached: np.ndarray  # (n,) bool
    stuck_at: np.ndarray  # (n,) int64, -1 where never stuck

    @property
    def last(self) -> np.ndarray:
        """(n, 2): where each path ended."""
        return self.points[np.arange(len(self.steps)), self.steps]

    def path(self, k: int, collision: bool) -> Path:
        """Path k as a `Path` (its collision verdict comes from the metrics)."""
        return Path(
            points=self.points[k, : self.steps[k] + 1].copy(),
            reached=bool(self.reached[k]),
            collision=bool(collision),
            steps=int(self.steps[k]),
            stuck_at=int(self.stuck_at[k]),
        )


def _escape(scenario, escape: bool | None) -> bool:
    return bool(scenario.escape if escape is None else escape)


def navigate_batch(scenario, X, *, escape: bool | None = None) -> PathBatch:
    """Navigate every row of `X` ((n, 7) in PARAM_NAMES order) through `scenario` with its
    model's kernel; `escape` overrides the scenario's escape setting (for models that have one)."""
    X = np.ascontiguousarray(np.atleast_2d(np.asarray(X, dtype=np.float64)))
    if X.ndim != 2 or X.shape[1] != 7:
        raise ValueError(f"X must have shape (n, 7), got {X.shape}")
    points, steps, reached, stuck_at = scenario.field_model.navigate_batch(
        scenario, X, _escape(scenario, escape)
    )
    return PathBatch(points=points, steps=steps, reached=reached, stuck_at=stuck_at)


def navigate_queries(cases, X) -> list[PathBatch]:
    """`navigate_batch` of X on each of `cases`, copies of one map with other starts and goals
    (navopt.tuning), as the model runs them: in one compiled batch of queries × rows where it
    can."""
    X = np.ascontiguousarray(np.atleast_2d(np.asarray(X, dtype=np.float64)))
    if X.ndim != 2 or X.shape[1] != 7:
        raise ValueError(f"X must have shape (n, 7), got {X.shape}")
    if not cases:
        return []
    runs = cases[0].field_model.navigate_queries(list(cases), X, _escape(cases[0], None))
    return [PathBatch(*run) for run in runs]


def navigate(scenario, params: FieldParams, *, escape: bool | None = None) -> Path:
    """Navigate one parameter set (the same kernel as `navigate_batch`, without a thread pool)."""
    points, steps, reached, stuck_at = scenario.field_model.navigate_one(
        scenario, params.to_array(), _escape(scenario, escape)
    )
    collisions, _, _ = polyline_clearance(points, len(points), *clearance_inputs(scenario))
    return Path(
        points=points,
        reached=reached,
        collision=collisions > 0,
        steps=steps,
        stuck_at=stuck_at,
    )


def field(scenario, params: FieldParams, points) -> np.ndarray:
    """The field vector of the scenario's model at each of `points` ((n, 2) or a single (2,)
    point); returns (n, 2)."""
    pts = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=np.float64)))
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must have shape (n, 2), got {np.shape(points)}")
    return scenario.field_model.field(scenario, params, pts)
