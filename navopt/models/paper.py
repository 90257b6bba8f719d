"""The paper's model (`"model": "paper"`): the analytic vector field of eqs. 1-8 in closed form,
followed by the navigator of section 3.1.

E(r) = k1·Q_G·(r_G − r)/|r_G − r|
     + Σ_i [D1 < d_i(r) ≤ D2] · k2·Q_o · Σ_j ∫_edge_ij (r − s) / (|r − s|² − D1²)^{3/2} ds

Each edge is integrated along its own arc length (navopt.models.base.edge_integral; docs/model.md
has the derivation). An obstacle contributes all of its edges or none, by its least distance d_i.

The robot takes fixed steps of S_w along E's direction α (eq. 10) from the start until the goal is
within Tol or `max_steps` steps are taken. Stuck detection (always on) records the first step at
which the robot oscillates or circles in a local minimum (`stuck_at`, -1 if never); the paper's
model then simply runs out of steps.

Escape (off by default; `escape=True`, or a scenario's `"escape": true`): from a stuck point the
field gains a tangential (vortex) component, the repulsion turned by 90 degrees, so the robot
follows the walls of the trap instead of balancing against them; the sense of rotation is the side
the repulsion already leans to (counter-clockwise when exactly opposed). Plain navigation resumes
once the robot is more than a step closer to the goal than where it got stuck.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from navopt.geometry.workspace import point_edge_dist_sq
from navopt.models.base import (
    D1,
    D2,
    K1,
    K2,
    PARALLEL_ROWS,
    Q_GOAL,
    Q_OBS,
    STEP,
    STUCK_WINDOW,
    FieldModel,
    attraction,
    edge_integral,
    goal_offset,
    query_chunks,
    row_by_row,
    serial,
    split_queries,
    stalled,
)

# An escape ends once the robot is more than a step closer to the goal than where it got stuck.
# Stepping straight at the goal from there lands exactly one step closer, a tie in exact
# arithmetic: without this relative margin its outcome, and the rest of the path, would depend
# on the last bit of the distance.
ESCAPE_MARGIN = 1e-9


class Inputs(NamedTuple):
    """What the paper's kernels read of a scenario (built by `inputs`)."""

    start: np.ndarray  # (2,)
    goal: np.ndarray  # (2,)
    tol: float
    max_steps: int
    seg: np.ndarray  # navopt.geometry.workspace.Edges.segments
    offsets: np.ndarray  # obstacle i's edges are offsets[i]:offsets[i + 1]
    boxes: np.ndarray  # obstacle bounding boxes
    escape: bool


def inputs(scenario, escape: bool) -> Inputs:
    e = scenario.edges
    return Inputs(
        np.asarray(scenario.start, dtype=np.float64),
        np.asarray(scenario.goal, dtype=np.float64),
        float(scenario.tolerance),
        int(scenario.max_steps),
        e.segments,
        e.offsets,
        e.boxes,
        bool(escape),
    )


@numba.njit(cache=True, error_model="numpy")
def repulsion_at(x, y, repulse, d1, d2, seg, offsets, boxes):
    """Eqs. 2–8: the gated sum over obstacles, `repulse` = k2·Q_o."""
    ex = 0.0
    ey = 0.0
    d1sq = d1 * d1
    d2sq = d2 * d2
    for i in range(len(offsets) - 1):
        # Far from the bounding box means far from every edge: skip the obstacle.
        bx = max(boxes[i, 0] - x, 0.0, x - boxes[i, 2])
        by = max(boxes[i, 1] - y, 0.0, y - boxes[i, 3])
        if bx * bx + by * by > d2sq:
            continue
        dmin = math.inf
        for j in range(offsets[i], offsets[i + 1]):
            dmin = min(dmin, point_edge_dist_sq(x, y, seg, j))
        if not (d1sq < dmin <= d2sq):
            continue
        sx = 0.0
        sy = 0.0
        for j in range(offsets[i], offsets[i + 1]):
            fx, fy = edge_integral(x, y, seg, j, d1sq)
            sx += fx
            sy += fy
        ex += repulse * sx
        ey += repulse * sy
    return ex, ey


@numba.njit(cache=True, error_model="numpy")
def field_at(x, y, gx, gy, attract, repulse, d1, d2, seg, offsets, boxes):
    """E at (x, y) = attraction + repulsion."""
    ax, ay = attraction(*goal_offset(x, y, gx, gy), attract)
    rx, ry = repulsion_at(x, y, repulse, d1, d2, seg, offsets, boxes)
    return ax + rx, ay + ry


@numba.njit(cache=True, error_model="numpy")
def _field_points(points, gx, gy, attract, repulse, d1, d2, seg, offsets, boxes):
    out = np.empty_like(points)
    for k in range(points.shape[0]):
        ex, ey = field_at(
            points[k, 0], points[k, 1], gx, gy, attract, repulse, d1, d2, seg, offsets, boxes
        )
        out[k, 0] = ex
        out[k, 1] = ey
    return out


@numba.njit(cache=True, error_model="numpy")  # as edge_integral: no division can be by zero
def navigate_into(out, p, s):
    """Fill `out` with the path for parameter row `p` through the scenario `s` (`Inputs`);
    return (steps, reached, stuck_at)."""
    x, y = s.start[0], s.start[1]
    gx, gy = s.goal[0], s.goal[1]
    attract = p[K1] * p[Q_GOAL]
    repulse = p[K2] * p[Q_OBS]
    d1, d2, step = p[D1], p[D2], p[STEP]
    out[0, 0] = x
    out[0, 1] = y
    k = 0
    stuck_at = -1
    vortex = 0.0  # +1 or -1 while escaping: the sense of the tangential component
    sense = 0.0
    trapped_gap = 0.0  # distance to the goal where the robot got stuck
    calm_since = 0  # the step that last started or ended an escape
    dgx, dgy, gap = goal_offset(x, y, gx, gy)
    reached = gap < s.tol
    while not reached and k < s.max_steps:
        ax, ay = attraction(dgx, dgy, gap, attract)
        rx, ry = repulsion_at(x, y, repulse, d1, d2, s.seg, s.offsets, s.boxes)
        alpha = math.atan2(ay + ry + vortex * rx, ax + rx - vortex * ry)
        x += step * math.cos(alpha)
        y += step * math.sin(alpha)
        k += 1
        out[k, 0] = x
        out[k, 1] = y
        dgx, dgy, gap = goal_offset(x, y, gx, gy)
        reached = gap < s.tol
        if vortex != 0.0:
            if gap < trapped_gap - step - ESCAPE_MARGIN * trapped_gap:
                vortex = 0.0
                calm_since = k
        elif k - calm_since >= STUCK_WINDOW and stalled(out, k, step):
            if stuck_at < 0:
                stuck_at = k
            if s.escape:
                if sense == 0.0:
                    sense = 1.0 if ax * ry - ay * rx >= 0.0 else -1.0
                vortex = sense
                trapped_gap = gap
                calm_since = k
    return k, reached, stuck_at


@numba.njit(cache=True, parallel=True, error_model="numpy")
def navigate_many(X, s):
    n = X.shape[0]
    points = np.empty((n, s.max_steps + 1, 2))
    steps = np.empty(n, dtype=np.int64)
    reached = np.empty(n, dtype=np.bool_)
    stuck_at = np.empty(n, dtype=np.int64)
    for k in numba.prange(n):
        steps[k], reached[k], stuck_at[k] = navigate_into(points[k], X[k], s)
    return points, steps, reached, stuck_at


@numba.njit(cache=True, parallel=True, error_model="numpy")
def navigate_queries_many(X, starts, goals, s):
    """navigate_many of X for each query (starts[q], goals[q]) on the map of `s`, queries × rows
    in one parallel loop."""
    m, n = starts.shape[0], X.shape[0]
    points = np.empty((m, n, s.max_steps + 1, 2))
    steps = np.empty((m, n), dtype=np.int64)
    reached = np.empty((m, n), dtype=np.bool_)
    stuck_at = np.empty((m, n), dtype=np.int64)
    for k in numba.prange(m * n):
        q, r = k // n, k % n
        at = Inputs(starts[q], goals[q], s.tol, s.max_steps, s.seg, s.offsets, s.boxes, s.escape)
        steps[q, r], reached[q, r], stuck_at[q, r] = navigate_into(points[q, r], X[r], at)
    return points, steps, reached, stuck_at


class PaperModel(FieldModel):
    """Eqs. 1-8 and the navigator of section 3.1, with the optional escape."""

    name = "paper"
    walls_count = False  # the paper's d_min counts obstacles only

    def field(self, scenario, params, points):
        e = scenario.edges
        return _field_points(
            points,
            *scenario.goal,
            params.k1 * params.q_goal,
            params.k2 * params.q_obstacle,
            params.d1,
            params.d2,
            e.segments,
            e.offsets,
            e.boxes,
        )

    def navigate_batch(self, scenario, X, escape):
        s = inputs(scenario, escape)
        if len(X) < PARALLEL_ROWS:
            return row_by_row(navigate_into, scenario, X, s)
        return navigate_many(X, s)

    def navigate_one(self, scenario, row, escape):
        return serial(navigate_into, scenario, row, inputs(scenario, escape))

    def navigate_queries(self, cases, X, escape):
        if len(X) < PARALLEL_ROWS:  # small populations: a serial batch per query is faster
            return super().navigate_queries(cases, X, escape)
        s = inputs(cases[0], escape)  # the map's; each query brings its start and goal
        out = []
        for chunk in query_chunks(cases, X):
            starts = np.array([case.start for case in cases[chunk]], dtype=np.float64)
            goals = np.array([case.goal for case in cases[chunk]], dtype=np.float64)
            out += split_queries(*navigate_queries_many(X, starts, goals, s))
        return out


MODEL = PaperModel()
