"""The navigator of section 3.1: fixed steps of size S_w along the field's direction α (eq. 10),
from the start until the goal is within Tol or `max_steps` steps are taken.

`navigate_batch` runs a whole population of parameter vectors in one compiled, parallel call;
it is the hot loop of every optimiser. `navigate` is the same kernel for one parameter set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from navopt.field import field_at
from navopt.params import FieldParams
from navopt.workspace import polyline_clearance

# Parameter columns as the kernel reads them (the order of navopt.params.PARAM_NAMES).
_Q_GOAL, _K1, _Q_OBS, _K2, _D1, _D2, _STEP = range(7)


@dataclass(frozen=True)
class Path:
    """A navigated path: `points` holds the start and every point stepped to (steps + 1 rows)."""

    points: np.ndarray
    reached: bool
    collision: bool
    steps: int

    @property
    def length(self) -> float:
        return float(np.hypot(*np.diff(self.points, axis=0).T).sum())


@dataclass(frozen=True)
class PathBatch:
    """Paths of a population: path k is `points[k, : steps[k] + 1]`."""

    points: np.ndarray  # (n, max_steps + 1, 2), rows past a path's end are unspecified
    steps: np.ndarray  # (n,) int64
    reached: np.ndarray  # (n,) bool


@numba.njit(cache=True)
def _navigate_into(out, start, goal, tol, max_steps, p, seg, offsets, boxes):
    """Fill `out` with the path for parameter row `p`; return (steps, reached)."""
    x, y = start[0], start[1]
    gx, gy = goal[0], goal[1]
    attract = p[_K1] * p[_Q_GOAL]
    repulse = p[_K2] * p[_Q_OBS]
    d1, d2, step = p[_D1], p[_D2], p[_STEP]
    out[0, 0] = x
    out[0, 1] = y
    k = 0
    reached = math.hypot(x - gx, y - gy) < tol
    while not reached and k < max_steps:
        ex, ey = field_at(x, y, gx, gy, attract, repulse, d1, d2, seg, offsets, boxes)
        alpha = math.atan2(ey, ex)
        x += step * math.cos(alpha)
        y += step * math.sin(alpha)
        k += 1
        out[k, 0] = x
        out[k, 1] = y
        reached = math.hypot(x - gx, y - gy) < tol
    return k, reached


@numba.njit(cache=True, parallel=True)
def _navigate_many(X, start, goal, tol, max_steps, seg, offsets, boxes):
    n = X.shape[0]
    points = np.empty((n, max_steps + 1, 2))
    steps = np.empty(n, dtype=np.int64)
    reached = np.empty(n, dtype=np.bool_)
    for k in numba.prange(n):
        steps[k], reached[k] = _navigate_into(
            points[k], start, goal, tol, max_steps, X[k], seg, offsets, boxes
        )
    return points, steps, reached


def navigate_batch(scenario, X) -> PathBatch:
    """Navigate every row of `X` ((n, 7) in PARAM_NAMES order) through `scenario`."""
    X = np.ascontiguousarray(np.atleast_2d(np.asarray(X, dtype=np.float64)))
    if X.ndim != 2 or X.shape[1] != 7:
        raise ValueError(f"X must have shape (n, 7), got {X.shape}")
    e = scenario.edges
    points, steps, reached = _navigate_many(
        X,
        np.asarray(scenario.start, dtype=np.float64),
        np.asarray(scenario.goal, dtype=np.float64),
        float(scenario.tolerance),
        int(scenario.max_steps),
        e.segments,
        e.offsets,
        e.boxes,
    )
    return PathBatch(points=points, steps=steps, reached=reached)


def navigate(scenario, params: FieldParams) -> Path:
    """Navigate one parameter set (the same kernel as `navigate_batch`, without a thread pool)."""
    e = scenario.edges
    out = np.empty((scenario.max_steps + 1, 2))
    steps, reached = _navigate_into(
        out,
        np.asarray(scenario.start, dtype=np.float64),
        np.asarray(scenario.goal, dtype=np.float64),
        float(scenario.tolerance),
        int(scenario.max_steps),
        params.to_array(),
        e.segments,
        e.offsets,
        e.boxes,
    )
    points = out[: steps + 1].copy()
    collisions, _ = polyline_clearance(
        points, len(points), e.segments, e.offsets, e.boxes, np.asarray(scenario.bounds, float)
    )
    return Path(points=points, reached=bool(reached), collision=collisions > 0, steps=int(steps))
