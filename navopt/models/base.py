"""What a field model is, and the compiled pieces every model shares.

A field model decides the direction the robot steps in. navopt asks it, through `FieldModel`, for
everything that depends on that choice: whether the workspace walls repel and count for clearance,
what it precomputes per scenario, its field at points (figures, `navopt.field`), its batch
navigation (the optimisers' hot loop), and its fitness terms f1..f4 (eq. 12's sub-functions,
which a model may read its own way). numba cannot dispatch on Python objects, so the protocol is
the boundary: each model compiles its own kernel, and the kernel takes one named tuple of inputs
that the model builds in one place.

Shared here: the closed-form edge integral of eqs. 3-7 (docs/model.md), the constant attraction
of eq. 1, and the stuck test of the navigator; and eq. 11's step index with the paper's f1..f4.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any

import numba
import numpy as np

from navopt.geometry.workspace import AX, AY, LEN, UX, UY

# Parameter columns as the kernels read them (the order of navopt.params.PARAM_NAMES).
Q_GOAL, K1, Q_OBS, K2, D1, D2, STEP = range(7)

STUCK_WINDOW = 20  # steps
STUCK_PROGRESS = 0.2  # net displacement / (STUCK_WINDOW * S_w) below which the robot is stuck
D_MIN_FLOOR = 0.01  # f3 = 1/max(d_min, D_MIN_FLOOR): finite (at most 100) on a collision
# A batch of fewer rows runs on the calling thread: waking numba's thread pool costs more than it
# gains there, and far more when another process holds a core (one row: 0.23 ms on one thread,
# 16 ms on two beside a busy process; benchmarks/README.md).
PARALLEL_ROWS = 8
QUERY_BATCH_BYTES = 256 * 2**20  # the most path points one batch of queries × rows holds

# error_model="numpy": a float division by zero would give inf/nan instead of raising, which
# spares a test and a branch per division (~14% of a navigation). None can happen in range: there
# c = d² − D1² > 0 when the foot of the perpendicular is on the edge, and √q(a), √q(b) > 0.


@numba.njit(cache=True, inline="always", error_model="numpy")
def edge_integral(x, y, seg, j, d1sq):
    """∫ over edge j of (r − s)/(|r − s|² − D1²)^{3/2} ds at r = (x, y); valid where the distance
    from r to the edge exceeds D1.

    With w = r − A, t = w·u, p = w − t·u, c = |p|² − D1², a = −t, b = L − t, q(x) = x² + c:

        ∫ = p·I0 + u·I1,   I1 = 1/√q(b) − 1/√q(a),
        I0 = b/(c√q(b)) − a/(c√q(a))                      (foot of the perpendicular on the edge)
           = L·(a + b) / ((b√q(a) + a√q(b))·√q(a)·√q(b))  (foot off the edge, a·b > 0)

    The second form of I0 is algebraically equal and stays exact where |p| ≈ D1 makes the first
    0/0."""
    ux = seg[j, UX]
    uy = seg[j, UY]
    length = seg[j, LEN]
    wx = x - seg[j, AX]
    wy = y - seg[j, AY]
    t = wx * ux + wy * uy
    px = wx - t * ux
    py = wy - t * uy
    c = px * px + py * py - d1sq
    a = -t
    b = length - t
    sa = math.sqrt(a * a + c)
    sb = math.sqrt(b * b + c)
    i1 = 1.0 / sb - 1.0 / sa
    if a * b > 0.0:
        i0 = length * (a + b) / ((b * sa + a * sb) * sa * sb)
    else:
        i0 = (b / sb - a / sa) / c
    return px * i0 + ux * i1, py * i0 + uy * i1


@numba.njit(cache=True, error_model="numpy")
def attraction(dgx, dgy, dg, attract):
    """Eq. 1: constant magnitude `attract` = k1·Q_G along (dgx, dgy), the offset to the goal, of
    length dg (zero at the goal). The navigator knows dg already: it tests it against Tol."""
    if dg > 0.0:
        return attract * dgx / dg, attract * dgy / dg
    return 0.0, 0.0


@numba.njit(cache=True, inline="always")
def goal_offset(x, y, gx, gy):
    """(dgx, dgy, |(dgx, dgy)|) from (x, y) to the goal (gx, gy)."""
    dgx = gx - x
    dgy = gy - y
    return dgx, dgy, math.sqrt(dgx * dgx + dgy * dgy)


@numba.njit(cache=True, inline="always")
def stalled(out, k, step):
    """Whether the robot at step k (out[k]) has moved less than STUCK_PROGRESS of the distance its
    last STUCK_WINDOW steps of `step` could cover: it is oscillating or circling. k ≥ the window."""
    moved = math.hypot(out[k, 0] - out[k - STUCK_WINDOW, 0], out[k, 1] - out[k - STUCK_WINDOW, 1])
    return moved < STUCK_PROGRESS * STUCK_WINDOW * step


def step_index(steps, reached, collision, max_steps):
    """Eq. 11: s_steps if reached collision-free; max_steps + s_steps if reached with a collision;
    2.5·max_steps (the paper's 500 for 200) if the goal was not reached."""
    steps = np.asarray(steps, dtype=float)
    return np.where(reached, np.where(collision, max_steps + steps, steps), 2.5 * max_steps)


def paper_terms(steps, reached, collision, rd_back, d_min, step, d1, max_steps) -> np.ndarray:
    """The paper's four sub-functions of section 4.2 as an (n, 4) array: f1 = steps·S_w (eq. 11),
    f2 = rd_back, f3 = 1/max(d_min, D_MIN_FLOOR), f4 = 1/D1."""
    f1 = step_index(steps, reached, collision, max_steps) * np.asarray(step, dtype=float)
    f2 = np.asarray(rd_back, dtype=float)
    f3 = 1.0 / np.maximum(np.asarray(d_min, dtype=float), D_MIN_FLOOR)
    f4 = 1.0 / np.asarray(d1, dtype=float)
    return np.column_stack(np.broadcast_arrays(f1, f2, f3, f4))


def row_by_row(kernel, scenario, X, *inputs) -> tuple:
    """The rows of X through a model's serial kernel on this thread, as `navigate_batch` returns
    them: for batches of fewer than PARALLEL_ROWS rows."""
    n = len(X)
    points = np.empty((n, scenario.max_steps + 1, 2))
    steps = np.empty(n, dtype=np.int64)
    reached = np.empty(n, dtype=np.bool_)
    stuck_at = np.empty(n, dtype=np.int64)
    for k in range(n):
        steps[k], reached[k], stuck_at[k] = kernel(points[k], X[k], *inputs)
    return points, steps, reached, stuck_at


def query_chunks(cases, X) -> list[slice]:
    """Slices of `cases` whose paths (rows of X × max_steps + 1 points each) fit in
    QUERY_BATCH_BYTES, for a compiled batch of queries × rows."""
    per_query = len(X) * (cases[0].max_steps + 1) * 16 if cases else 1
    size = max(1, QUERY_BATCH_BYTES // per_query)
    return [slice(k, k + size) for k in range(0, len(cases), size)]


def split_queries(points, steps, reached, stuck_at) -> list[tuple]:
    """A compiled batch's (queries, rows, ...) arrays as one `navigate_batch` tuple per query."""
    return [(points[q], steps[q], reached[q], stuck_at[q]) for q in range(len(steps))]


def serial(kernel, scenario, row, *inputs) -> tuple:
    """One row through a model's serial kernel `kernel(out, row, *inputs) -> (steps, reached,
    stuck_at)`, as `FieldModel.navigate_one` returns it."""
    out = np.empty((scenario.max_steps + 1, 2))
    steps, reached, stuck_at = kernel(out, row, *inputs)
    return out[: steps + 1].copy(), int(steps), bool(reached), int(stuck_at)


class FieldModel(ABC):
    """A field model, as navopt's evaluation sees it. Subclass it and register an instance
    (`navopt.models.register`, or the entry-point group `navopt.models`); docs/api.md has a worked
    example. Only `name`, `field` and `navigate_batch` are required."""

    name: str
    walls_count: bool = False  # the bounds' walls repel, and count for clearance and d_min

    # Options a map-level tuning starts from unless the scenario sets them (navopt.tuning.tuned).
    query_options: dict[str, Any] = {}

    def finer(self, options: dict[str, Any]) -> dict[str, Any] | None:
        """The next finer of a tuning's options, tried when a field tuned on `options` leaves a
        training query unreached (navopt.tuning.tuned.tune); None where there is none finer."""
        return None

    def check_options(self, options: dict[str, Any]) -> dict[str, Any]:
        """The model's settings from a scenario's `model_options`, checked (with defaults left
        out); raises ValueError naming a bad one. This model takes none."""
        if options:
            raise ValueError(f"model {self.name!r} takes no options (got {sorted(options)[0]!r})")
        return {}

    def prepare(self, scenario) -> Any:
        """What the model computes once per scenario (held as `scenario.precomputed`); None here."""
        return None

    @abstractmethod
    def field(self, scenario, params, points: np.ndarray) -> np.ndarray:
        """The field vector the robot follows at each of `points` ((n, 2) float64) for one
        `FieldParams`; (n, 2)."""

    @abstractmethod
    def navigate_batch(self, scenario, X: np.ndarray, escape: bool) -> tuple:
        """Navigate every row of X ((n, 7) float64, PARAM_NAMES order): (points (n, max_steps + 1,
        2), steps (n,) int64, reached (n,) bool, stuck_at (n,) int64, -1 where never stuck).
        `escape` is the scenario's local-minimum escape setting, after any override."""

    def navigate_one(self, scenario, row: np.ndarray, escape: bool) -> tuple:
        """One row ((7,) float64): (points (steps + 1, 2), steps, reached, stuck_at). By default
        a batch of one; a model with a serial kernel spares the thread pool."""
        points, steps, reached, stuck_at = self.navigate_batch(scenario, row[None, :], escape)
        return points[0, : steps[0] + 1], int(steps[0]), bool(reached[0]), int(stuck_at[0])

    def navigate_queries(self, cases, X: np.ndarray, escape: bool) -> list[tuple]:
        """`navigate_batch` of X on each of `cases` (copies of one map with other starts and
        goals: navopt.tuning), in order. By default a batch per case; a model with a compiled
        kernel runs them in batches of queries × rows (`query_chunks`)."""
        return [self.navigate_batch(case, X, escape) for case in cases]

    def fitness_terms(self, scenario, X: np.ndarray, paths, metrics: dict) -> np.ndarray:
        """f1..f4 of eq. 12 for the paths of the rows of X ((n, 4)): the paper's, by default.
        `paths` is a navopt.evaluation.navigator.PathBatch, `metrics` its measured metrics."""
        return paper_terms(
            paths.steps,
            paths.reached,
            metrics["collisions"] > 0,
            metrics["rd_back"],
            metrics["d_min"],
            X[:, STEP],
            X[:, D1],
            scenario.max_steps,
        )
