"""A plain-numpy implementation of navopt's model, written independently of the compiled kernels,
as the baseline of benchmarks/throughput.py. Not part of the package.

The model is the one of /work/shared/DESIGN.md section 1:

- Field: E(r) = k1·Q_G·(r_G − r)/|r_G − r|
  + Σ_i [D1 < d_i(r) ≤ D2] · k2·Q_o · Σ_j ∫_{edge j of obstacle i} (r − s)/(|r − s|² − D1²)^{3/2} ds
  with d_i(r) the least distance from r to obstacle i's edges. Each edge is integrated by its own
  arc length: with A its start, u its unit direction, L its length, w = r − A, t = w·u,
  p = w − t·u, c = |p|² − D1², a = −t, b = L − t, q(x) = x² + c:
  ∫ = p·I0 + u·I1, I1 = 1/√q(b) − 1/√q(a), and I0 = b/(c√q(b)) − a/(c√q(a)) where the foot of the
  perpendicular is on the edge (a·b ≤ 0), else the stable form
  I0 = (b² − a²)/((b√q(a) + a√q(b))·√q(a)·√q(b)) with b² − a² = (b − a)(b + a) = L·(a + b).
  An obstacle contributes all of its edges or none (gated on its least edge distance d_i).
- Navigator (the paper's: navopt's optional local-minimum escape is not modelled, so compare with
  escape off): α = atan2(E_y, E_x), r ← r + S_w·(cos α, sin α), stop when |r − goal| < Tol or
  after max_steps steps.
- Collision: a path segment touches or crosses an obstacle edge, or a point leaves the bounds.

Vectorised the natural numpy way: over the population and over the edges, with a Python loop over
the steps. Each step works on the rows that are still moving.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Parameter columns (navopt.PARAM_NAMES order).
Q_GOAL, K1, Q_OBS, K2, D1, D2, STEP = range(7)


@dataclass(frozen=True)
class Workspace:
    """Obstacle edges as plain arrays (at least one obstacle): edge j runs from `start[j]` along
    `unit[j]` for `length[j]`; the edges of an obstacle are consecutive."""

    start: np.ndarray  # (m, 2)
    unit: np.ndarray  # (m, 2)
    length: np.ndarray  # (m,)
    first: np.ndarray  # (n_obstacles,) index of each obstacle's first edge (edges are grouped)
    slots: np.ndarray  # (n_obstacles, most edges): obstacle i's edges in order, padded with m
    bounds: np.ndarray  # (4,) xmin, ymin, xmax, ymax
    start_point: np.ndarray  # (2,)
    goal: np.ndarray  # (2,)
    tolerance: float
    max_steps: int

    @property
    def end(self) -> np.ndarray:
        return self.start + self.unit * self.length[:, None]

    @classmethod
    def from_rings(cls, rings, bounds, start, goal, tolerance=0.5, max_steps=200) -> Workspace:
        """From a list of obstacle rings (each a list of (x, y) vertices, not closed)."""
        starts, ends, first = [], [], []
        for ring in rings:
            ring = np.asarray(ring, dtype=float)
            first.append(sum(len(s) for s in starts))
            starts.append(ring)
            ends.append(np.roll(ring, -1, axis=0))
        a = np.vstack(starts)
        delta = np.vstack(ends) - a
        length = np.hypot(delta[:, 0], delta[:, 1])
        counts = [len(s) for s in starts]
        slots = np.full((len(rings), max(counts)), len(a))
        for i, (lo, count) in enumerate(zip(first, counts, strict=True)):
            slots[i, :count] = np.arange(lo, lo + count)
        return cls(
            start=a,
            unit=delta / length[:, None],
            length=length,
            first=np.asarray(first),
            slots=slots,
            bounds=np.asarray(bounds, dtype=float),
            start_point=np.asarray(start, dtype=float),
            goal=np.asarray(goal, dtype=float),
            tolerance=float(tolerance),
            max_steps=int(max_steps),
        )

    @classmethod
    def from_scenario(cls, scenario) -> Workspace:
        """From a navopt.Scenario (only its plain data is read: rings, bounds, start, goal, …)."""
        rings = [np.asarray(p.exterior.coords)[:-1] for p in scenario.obstacles]
        return cls.from_rings(
            rings,
            scenario.bounds,
            scenario.start,
            scenario.goal,
            scenario.tolerance,
            scenario.max_steps,
        )


def field(ws: Workspace, P: np.ndarray, r: np.ndarray) -> np.ndarray:
    """E at points r (n, 2), point k with the parameter row P[k] (n, 7); returns (n, 2)."""
    r = np.atleast_2d(np.asarray(r, dtype=float))
    ex, ey = field_xy(ws, np.atleast_2d(P), r[:, 0], r[:, 1])
    return np.column_stack([ex, ey])


def field_xy(ws: Workspace, P: np.ndarray, x: np.ndarray, y: np.ndarray):
    """(E_x, E_y) at the points (x[k], y[k]), point k with the parameter row P[k].

    Sums run in a fixed order: each obstacle's edges in turn (a short loop over edge slots), the
    active obstacles in turn (`np.cumsum`, sequential by definition; `np.sum` and
    `np.add.reduceat` may sum pairwise), and the attraction plus that repulsion. That is the
    compiled kernel's order too, so the two agree to the last bit, which matters: a path that
    dithers near an obstacle amplifies a one-ulp difference by a factor of about 1.2 a step.
    """
    attract = P[:, K1] * P[:, Q_GOAL]
    repulse = P[:, K2] * P[:, Q_OBS]
    d1sq = P[:, D1] ** 2
    d2sq = P[:, D2] ** 2

    gx = ws.goal[0] - x
    gy = ws.goal[1] - y
    dist_goal = np.sqrt(gx**2 + gy**2)
    with np.errstate(invalid="ignore", divide="ignore"):
        ex = np.where(dist_goal > 0, attract * gx / dist_goal, 0.0)
        ey = np.where(dist_goal > 0, attract * gy / dist_goal, 0.0)

    # Geometry of every edge against every point: (m, n).
    ux, uy, length = ws.unit[:, 0, None], ws.unit[:, 1, None], ws.length[:, None]
    wx = x - ws.start[:, 0, None]
    wy = y - ws.start[:, 1, None]
    t = wx * ux + wy * uy

    # Least distance from each point to each obstacle, via the nearest point of each edge.
    tc = np.clip(t, 0.0, length)
    dx = wx - tc * ux
    dy = wy - tc * uy
    dist_sq = np.minimum.reduceat(dx * dx + dy * dy, ws.first, axis=0)  # (n_obstacles, n)
    active = (d1sq < dist_sq) & (dist_sq <= d2sq)
    if not active.any():
        return ex, ey

    # The closed-form edge integrals (meaningful only for active obstacles: c > 0 there).
    px = wx - t * ux
    py = wy - t * uy
    c = px * px + py * py - d1sq
    a = -t
    b = length - t
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        sa = np.sqrt(a * a + c)
        sb = np.sqrt(b * b + c)
        i1 = 1.0 / sb - 1.0 / sa
        i0 = np.where(
            a * b > 0.0,
            length * (a + b) / ((b * sa + a * sb) * sa * sb),
            (b / sb - a / sa) / c,
        )
        fx = px * i0 + ux * i1
        fy = py * i0 + uy * i1
    zero = np.zeros((1, len(x)))  # what the padding slots of `ws.slots` read
    fx = np.vstack([fx, zero])
    fy = np.vstack([fy, zero])
    sx = fx[ws.slots[:, 0]]  # (n_obstacles, n)
    sy = fy[ws.slots[:, 0]]
    for slot in ws.slots.T[1:]:
        sx = sx + fx[slot]
        sy = sy + fy[slot]
    rx = np.cumsum(np.where(active, repulse * sx, 0.0), axis=0)[-1]
    ry = np.cumsum(np.where(active, repulse * sy, 0.0), axis=0)[-1]
    return ex + rx, ey + ry


def _atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The C library's atan2, element by element (what the compiled kernel calls). numpy's own
    `np.arctan2` is that too on most builds, but its AVX-512 (SVML) loop differs from it by one
    ulp in about 8% of cases, and a dithering path amplifies that (see `field`). Costs ~2% here."""
    return np.fromiter(map(math.atan2, y.tolist(), x.tolist()), dtype=float, count=len(y))


def _goal_distance(x, y, gx, gy):
    """|goal − (x, y)|, written as the kernel computes it (its attraction uses the same value)."""
    dgx, dgy = gx - x, gy - y
    return np.sqrt(dgx * dgx + dgy * dgy)


def navigate_batch(ws: Workspace, X) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Navigate every row of X (n, 7). Returns (points (n, max_steps + 1, 2), steps (n,),
    reached (n,)); path k is points[k, : steps[k] + 1] (rows past its end are NaN)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    n = len(X)
    (sx, sy), (gx, gy), tol = ws.start_point, ws.goal, ws.tolerance
    points = np.full((n, ws.max_steps + 1, 2), np.nan)
    points[:, 0] = ws.start_point
    steps = np.zeros(n, dtype=np.int64)
    reached = np.full(n, _goal_distance(sx, sy, gx, gy) < tol)
    # The rows still moving, their parameters and positions.
    rows = np.flatnonzero(~reached)
    P = X[rows]
    x = np.full(len(rows), sx)
    y = np.full(len(rows), sy)
    for k in range(1, ws.max_steps + 1):
        if rows.size == 0:
            break
        ex, ey = field_xy(ws, P, x, y)
        alpha = _atan2(ey, ex)
        x = x + P[:, STEP] * np.cos(alpha)
        y = y + P[:, STEP] * np.sin(alpha)
        points[rows, k, 0] = x
        points[rows, k, 1] = y
        steps[rows] = k
        now = _goal_distance(x, y, gx, gy) < tol
        if now.any():
            reached[rows[now]] = True
            keep = ~now
            rows, P, x, y = rows[keep], P[keep], x[keep], y[keep]
    return points, steps, reached


def _orient(ax, ay, bx, by, cx, cy):
    return np.sign((bx - ax) * (cy - ay) - (by - ay) * (cx - ax))


def _within(ax, ay, bx, by, cx, cy):
    return (
        (np.minimum(ax, bx) <= cx)
        & (cx <= np.maximum(ax, bx))
        & (np.minimum(ay, by) <= cy)
        & (cy <= np.maximum(ay, by))
    )


def collides(ws: Workspace, path: np.ndarray) -> bool:
    """Does the polyline `path` (k, 2) touch or cross an obstacle edge, or leave the bounds?"""
    xmin, ymin, xmax, ymax = ws.bounds
    x, y = path[:, 0], path[:, 1]
    if not np.all((xmin <= x) & (x <= xmax) & (ymin <= y) & (y <= ymax)):
        return True
    if len(path) < 2:
        return False
    x1, y1 = x[:-1, None], y[:-1, None]
    x2, y2 = x[1:, None], y[1:, None]
    end = ws.end
    x3, y3, x4, y4 = ws.start[:, 0], ws.start[:, 1], end[:, 0], end[:, 1]
    o1 = _orient(x1, y1, x2, y2, x3, y3)
    o2 = _orient(x1, y1, x2, y2, x4, y4)
    o3 = _orient(x3, y3, x4, y4, x1, y1)
    o4 = _orient(x3, y3, x4, y4, x2, y2)
    touch = (
        ((o1 != o2) & (o3 != o4))
        | ((o1 == 0) & _within(x1, y1, x2, y2, x3, y3))
        | ((o2 == 0) & _within(x1, y1, x2, y2, x4, y4))
        | ((o3 == 0) & _within(x3, y3, x4, y4, x1, y1))
        | ((o4 == 0) & _within(x3, y3, x4, y4, x2, y2))
    )
    return bool(touch.any())


def navigate(ws: Workspace, params) -> tuple[np.ndarray, bool, bool, int]:
    """One parameter set (7 values): (points, reached, collision, steps), like navopt.navigate."""
    points, steps, reached = navigate_batch(ws, np.asarray(params, dtype=float)[None])
    path = points[0, : steps[0] + 1]
    return path, bool(reached[0]), collides(ws, path), int(steps[0])
