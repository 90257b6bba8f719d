"""OMPL's RRT-Connect, RRT*, BIT* and PRM* for a point robot, on navopt's own exact checks.

The `ompl` package (an extra: `pip install "navopt[ompl]"`) is imported only when a planner
plans, so navopt works without it; a missing package is a PlannerError.

Collision checks: OMPL's discretised motion checking is replaced. A state is valid, and a
motion between two states is valid, when the closed segment between them (one point for a
state) stays in the bounds and keeps at least the clearance from every obstacle — at clearance
0, touches no obstacle — computed by navopt.evaluation.metrics.polyline_clearance, the kernel that
measures every navopt path (in the guided model the workspace walls count as obstacles there).
That kernel counts from the robot's disc (the scenario's `robot_radius`), so the planners plan
for the disc: a state is valid where the disc, grown by the clearance, touches nothing.

Reproducibility: OMPL seeds every generator it creates from one seed sequence, so it is
reseeded from `seed` before anything of OMPL is built. (OMPL logs an error when it is reseeded
in a process that has already drawn seeds; the reseeding works — the tests plan twice in one
process and compare — so that one message is silenced.) The iteration budget counts the
planner's checks of its termination condition, once per turn of its main loop, which is
OMPL's own IterationTerminationCondition. A turn differs between planners: one sample and its
extension for the RRTs and PRM*, one edge taken from BIT*'s queue (most are discarded by its
heuristic without a collision check), so BIT* needs about ten times the iterations of
RRT-Connect for a first path and spends a tenth of the time on each. A budget with stages
(Budget.stages: the default) is run as successive solves of the same planner, which go on from
the tree it has, until one ends with an exact path. PRM* checks for a solution in a second
thread every millisecond and alternates growing and expanding its roadmap by the clock, so here
its roadmap is grown in one thread for the budget (PRM::growRoadmap) and its answer, the
shortest path through the roadmap, is taken with Dijkstra's algorithm on the roadmap it built
(at each stage, until it joins start and goal). The path simplifier (`simplify=True`:
PathSimplifier.simplifyMax, which draws from an OMPL generator created after the seed and has
no clock in it) is reproducible too; its result is checked again by navopt like every path.
"""

from __future__ import annotations

import importlib.util
import math
import time
from collections.abc import Callable
from functools import cache

import numpy as np
from scipy.sparse import coo_array, csr_array
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from navopt import limits
from navopt.evaluation.metrics import clearance_inputs, polyline_clearance
from navopt.planners import Budget, Planned, PlannerError
from navopt.registry import plugin
from navopt.scenario import Scenario


@cache
def _bindings():
    """OMPL's modules and the two checker classes (they subclass OMPL's, so they are defined
    once OMPL is imported)."""
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError as exc:
        raise PlannerError(
            f"the OMPL planners need the ompl package (pip install 'navopt[ompl]'): {exc}"
        ) from None
    ou.setLogLevel(ou.LogLevel.LOG_WARN)  # OMPL writes its progress to stdout

    class StateChecker(ob.StateValidityChecker):
        def __init__(self, si, free: Callable[[float, float, float, float], bool]):
            super().__init__(si)
            self.free = free

        def isValid(self, state) -> bool:
            return self.free(state[0], state[1], state[0], state[1])

    class MotionChecker(ob.MotionValidator):
        def __init__(self, si, free: Callable[[float, float, float, float], bool]):
            super().__init__(si)
            self.free = free

        def checkMotion(self, a, b) -> bool:
            return self.free(a[0], a[1], b[0], b[1])

    return ob, og, ou, StateChecker, MotionChecker


class SegmentTest:
    """Is the closed segment (x1, y1)–(x2, y2) in the bounds and at least `clearance` from every
    obstacle (touching none at clearance 0)? navopt's exact kernel on a 2-point polyline."""

    def __init__(self, scenario: Scenario, clearance: float):
        self.arrays = clearance_inputs(scenario)
        self.clearance = clearance
        self.points = np.empty((2, 2))

    def __call__(self, x1: float, y1: float, x2: float, y2: float) -> bool:
        self.points[0] = x1, y1
        self.points[1] = x2, y2
        collisions, d_min, _ = polyline_clearance(self.points, 2, *self.arrays)
        return collisions == 0 and d_min >= self.clearance


class Stop:
    """The budget as a termination condition that counts the planner's checks of it, up to
    `limit` (one of the budget's stages) for an iteration budget."""

    def __init__(self, budget: Budget):
        self.budget = budget
        self.limit = budget.iterations
        self.iterations = 0
        self.deadline = None  # a wall-time budget starts at the planner's first check

    def __call__(self) -> bool:
        if self.budget.seconds is None:
            done = self.iterations >= self.limit
        else:
            now = time.perf_counter()
            if self.deadline is None:
                self.deadline = now + self.budget.seconds
            done = now >= self.deadline
        if not done:
            self.iterations += 1
        return done


OMPL_SEEDS = 2**32 - 1  # OMPL's seeds are 1 .. 2**32 − 1


def _ompl_seed(seed: int) -> int:
    """navopt's seed 0 .. 2**32 − 2 as OMPL's 1 .. 2**32 − 1, one to one, so that two seeds
    never give one path silently; any other seed is refused."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < OMPL_SEEDS:
        raise PlannerError(f"seed {seed!r}: OMPL's planners take seeds 0 to {OMPL_SEEDS - 1}")
    return seed + 1


# The default budget's cap per planner: at least four times the most any of the 11 maps of
# docs/results.md ("Planner budgets") needed; a query without a path (env2, its goal walled in)
# then costs RRT-Connect 3.5 s, RRT* 4.7 s, PRM* 7.7 s (0.56 GB), BIT* 12 s on 2 busy cores,
# where at 256,000 RRT* took 113 s and PRM* 283 s and 3.9 GB.
UNTIL_SOLUTION = {"RRTConnect": 64_000, "RRTstar": 32_000, "BITstar": 256_000, "PRMstar": 32_000}


class OmplPlanner:
    """One OMPL geometric planner, configured by `configure(planner)` from the factory's
    options; `default_budget` is navopt's default with this planner's cap."""

    def __init__(self, kind: str, configure: Callable | None = None):
        self.kind = kind
        self.configure = configure
        self.default_budget = Budget.default(UNTIL_SOLUTION[kind])

    def plan(
        self, scenario: Scenario, *, seed: int, clearance: float, budget: Budget, simplify: bool
    ) -> Planned:
        ompl_seed = _ompl_seed(seed)
        ob, og, _, _, _ = _bindings()
        si, checkers = _space_information(scenario, clearance, ompl_seed)
        if (invalid := _invalid_end(checkers[0].free, scenario.start, scenario.goal)) is not None:
            # OMPL's RRTs and BIT* would spend their whole budget on it (or every stage of one)
            return Planned(np.array([scenario.start], dtype=float), 0, invalid)
        pdef, objective = _query(si, scenario.start, scenario.goal)
        planner = getattr(og, self.kind)(si)
        if self.configure is not None:
            self.configure(planner)
        planner.setProblemDefinition(pdef)
        planner.setup()

        stop = Stop(budget)
        if self.kind == "PRMstar":
            path, status = self._roadmap(ob, og, si, planner, stop)
        else:
            for stop.limit in budget.stages():  # each solve goes on from the tree it has
                status = planner.solve(ob.PlannerTerminationCondition(stop)).asString()
                if pdef.hasExactSolution():
                    break
            path = pdef.getSolutionPath() if pdef.hasSolution() else None
        if path is not None and simplify:
            og.PathSimplifier(si, pdef.getGoal(), objective).simplifyMax(path)
        points = (
            np.array([(s[0], s[1]) for s in path.getStates()])
            if path is not None
            else np.array([scenario.start], dtype=float)
        )
        return Planned(points=points, iterations=stop.iterations, status=status)

    @staticmethod
    def _roadmap(ob, og, si, planner, stop: Stop):
        """PRM*: the start and goal milestones (a solve that stops at once), the roadmap grown
        in this thread to each stage of the budget until it joins them, then the shortest path
        through it."""
        planner.solve(ob.plannerAlwaysTerminatingCondition())
        for limit in stop.budget.stages():
            stop.limit = limit
            planner.growRoadmapPtc(ob.PlannerTerminationCondition(stop))
            data = ob.PlannerData(si)
            planner.getPlannerData(data)
            n = data.numVertices()
            xy = np.array([_xy(data, i) for i in range(n)])
            edges = np.array([(i, j) for i in range(n) for j in data.getEdges(i)], dtype=int)
            order = _shortest(xy, edges.reshape(-1, 2), data.getStartIndex(0), data.getGoalIndex(0))
            if order is not None:
                states = [data.getVertex(i).getState() for i in order]
                return og.PathGeometric(si, states), "Exact solution"
        return None, "No solution"


def _space_information(scenario: Scenario, clearance: float, ompl_seed: int):
    """OMPL reseeded, then the plane of `scenario`'s bounds with navopt's exact checks at
    `clearance`: (SpaceInformation, its two checkers, kept alive beside it)."""
    ob, _, ou, StateChecker, MotionChecker = _bindings()
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    ou.RNG.setSeed(ompl_seed)
    ou.setLogLevel(level)
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    xmin, ymin, xmax, ymax = scenario.bounds
    bounds.setLow(0, xmin)
    bounds.setLow(1, ymin)
    bounds.setHigh(0, xmax)
    bounds.setHigh(1, ymax)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    free = SegmentTest(scenario, clearance)
    checkers = StateChecker(si, free), MotionChecker(si, free)
    si.setStateValidityChecker(checkers[0])
    si.setMotionValidator(checkers[1])
    si.setup()
    return si, checkers


def _query(si, start_xy, goal_xy):
    """A problem definition from `start_xy` to `goal_xy` minimising path length, and its
    objective."""
    ob = _bindings()[0]
    start, goal = si.allocState(), si.allocState()
    start[0], start[1] = start_xy
    goal[0], goal[1] = goal_xy
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(start, goal)
    objective = ob.PathLengthOptimizationObjective(si)
    pdef.setOptimizationObjective(objective)
    return pdef, objective


def _invalid_end(free: Callable, start, goal) -> str | None:
    """OMPL's status for a query whose start or goal is not a valid state, else None."""
    for name, xy in (("start", start), ("goal", goal)):
        if not free(*xy, *xy):
            return f"Invalid {name}"
    return None


def _shortest(xy: np.ndarray, edges: np.ndarray, source: int, target: int) -> list[int] | None:
    """The vertices of the shortest path from `source` to `target` in the undirected graph of
    `edges` ((m, 2) indices into `xy`), weighted by Euclidean length; None if none joins them."""
    n = len(xy)
    weight = np.hypot(*(xy[edges[:, 0]] - xy[edges[:, 1]]).T)
    graph = coo_array((weight, (edges[:, 0], edges[:, 1])), shape=(n, n)).tocsr()
    dist, previous = dijkstra(graph, directed=False, indices=source, return_predecessors=True)
    if not math.isfinite(dist[target]):
        return None
    order = [target]
    while order[-1] != source:
        order.append(int(previous[order[-1]]))
    return order[::-1]


class Roadmap:
    """OMPL's PRM* roadmap of one map, grown once and kept for every query (`query`).

    Built from the scenario's own start and goal, then grown for `budget` in this thread, as
    `ompl-prmstar` does for one query. A query leaves the roadmap as it is: it joins the start,
    then the goal, to their k nearest roadmap vertices by the motions navopt's exact check
    accepts, with PRM*'s k = ceil((e + e/2) log n) for n vertices counting the new one (OMPL's
    KStarStrategy), and takes the shortest path through the graph. OMPL's own way, a query
    cleared with `PRM::clearQuery` and a solve that only adds the two milestones, leaves the
    answer in OMPL's graph, and reading it back (`getPlannerData`) copies the whole roadmap:
    25-50 ms at 1,000 milestones, which would time the bindings rather than the query. Here the
    roadmap is read once, and the answers do not depend on the order of the queries."""

    K_CONSTANT = math.e + math.e / 2  # PRM*'s kPRMConstant in the plane

    def __init__(self, scenario: Scenario, *, seed: int = 0, clearance: float = 0.0,
                 budget: Budget):  # fmt: skip
        ob, og, _, _, _ = _bindings()
        si, checkers = _space_information(scenario, clearance, _ompl_seed(seed))
        pdef, _ = _query(si, scenario.start, scenario.goal)
        self.planner = og.PRMstar(si)
        self.planner.setProblemDefinition(pdef)
        self.planner.setup()
        self.planner.solve(ob.plannerAlwaysTerminatingCondition())
        self.stop = Stop(budget)
        self.planner.growRoadmapPtc(ob.PlannerTerminationCondition(self.stop))
        data = ob.PlannerData(si)
        self.planner.getPlannerData(data)
        n = data.numVertices()
        self.xy = np.array([_xy(data, i) for i in range(n)]).reshape(-1, 2)
        edges = np.array([(i, j) for i in range(n) for j in data.getEdges(i)], dtype=int)
        edges = edges.reshape(-1, 2)  # both directions: PRM's planner data is undirected
        weight = np.hypot(*(self.xy[edges[:, 0]] - self.xy[edges[:, 1]]).T)
        self.graph = coo_array((weight, (edges[:, 0], edges[:, 1])), shape=(n, n)).tocsr()
        self.tree = cKDTree(self.xy)
        self.free = checkers[1].free
        self._keep = si, checkers  # OMPL's objects live as long as the planner

    @property
    def vertices(self) -> int:
        return len(self.xy)

    def _nearest(self, xy, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The distances and indices of the roadmap vertices among the k nearest to `xy` when
        the roadmap with the new vertex has `n`."""
        k = min(math.ceil(self.K_CONSTANT * math.log(n)), self.vertices)
        distances, near = self.tree.query(xy, k)
        return np.atleast_1d(distances), np.atleast_1d(near)

    def _joined(self, xy, near: np.ndarray) -> np.ndarray:
        return np.array([j for j in near if self.free(*xy, *self.xy[j])], dtype=int)

    def query(self, start, goal) -> Planned:
        """The shortest path from `start` to `goal` through the roadmap (no path: the start
        alone, status "No solution", or "Invalid start"/"Invalid goal" as OMPL says)."""
        start, goal = tuple(map(float, start)), tuple(map(float, goal))
        if (invalid := _invalid_end(self.free, start, goal)) is not None:
            return Planned(np.array([start]), 0, invalid)
        n = self.vertices
        starts = self._joined(start, self._nearest(start, n + 1)[1])
        # the goal comes second, so the start may be one of its k nearest: a direct motion
        k = math.ceil(self.K_CONSTANT * math.log(n + 2))
        distances, near = self._nearest(goal, n + 2)
        direct = math.dist(start, goal)
        if len(near) < k or direct < distances[-1]:
            near = near[: k - 1]
            direct = direct if self.free(*start, *goal) else math.inf
        else:
            direct = math.inf
        goals = self._joined(goal, near)
        row = np.hypot(*(self.xy[starts] - start).T)  # the start as vertex n, edges out of it
        graph = _with_source(self.graph, starts, row)
        dist, previous = dijkstra(graph, indices=n, return_predecessors=True)
        through = dist[goals] + np.hypot(*(self.xy[goals] - goal).T) if len(goals) else []
        best = int(np.argmin(through)) if len(goals) else -1
        if len(goals) and math.isfinite(through[best]) and through[best] < direct:
            order = [int(goals[best])]
            while order[-1] != n:
                order.append(int(previous[order[-1]]))
            points = [start, *self.xy[order[-2::-1]], goal]
        elif math.isfinite(direct):
            points = [start, goal]
        else:
            return Planned(np.array([start]), 0, "No solution")
        return Planned(np.array(points, dtype=float), 0, "Exact solution")


def _with_source(graph, targets: np.ndarray, weights: np.ndarray):
    """`graph` (CSR, n × n) with a vertex n whose edges go out to `targets`: one row appended."""
    n = graph.shape[0]
    indptr = np.concatenate([graph.indptr, [graph.indptr[-1] + len(targets)]])
    indices = np.concatenate([graph.indices, targets])
    data = np.concatenate([graph.data, weights])
    return csr_array((data, indices, indptr), shape=(n + 1, n + 1))


def _xy(data, vertex: int) -> tuple[float, float]:
    state = data.getVertex(vertex).getState()
    return state[0], state[1]


# The largest option values navopt gives OMPL. RRT* joins each sample to k = rewire_factor ×
# 4.08 ln n neighbours, a motion check each, so its time grows with the factor; BIT*'s k is an
# unsigned int that overflows from a factor of about 1e8, and its time grows with the factor
# times the batch. What they cost at and past these bounds: `python
# benchmarks/planner_budgets.py --out pb --options`; docs/cli.md ("--option") has the figures.
RRTSTAR_REWIRE = 4.0
BITSTAR_REWIRE = 10.0
SAMPLES_PER_BATCH = 10_000

# Each planner's options: OMPL's setter and the largest value navopt gives it; every value must
# be above 0, and an option with an int bound is an integer (OMPL's setter takes an unsigned
# int).
OPTIONS = {
    "RRTConnect": {"range": ("setRange", limits.COORDINATE)},
    "RRTstar": {
        "range": ("setRange", limits.COORDINATE),
        "goal_bias": ("setGoalBias", 1.0),
        "rewire_factor": ("setRewireFactor", RRTSTAR_REWIRE),
    },
    "BITstar": {
        "samples_per_batch": ("setSamplesPerBatch", SAMPLES_PER_BATCH),
        "rewire_factor": ("setRewireFactor", BITSTAR_REWIRE),
    },
    "PRMstar": {},
}


def _planner(kind: str, **given) -> OmplPlanner:
    """OMPL's planner `kind` with the options given (None: OMPL's default), each checked
    against OPTIONS first: OMPL's setters take any value, and fail or plan for minutes."""
    calls = []
    for name, value in given.items():
        if value is None:
            continue
        setter, most = OPTIONS[kind][name]
        integer = isinstance(most, int)
        if (
            isinstance(value, bool)
            or not isinstance(value, int if integer else int | float)
            or not 0 < value <= most
        ):
            what, bound = ("an integer", f"{most:,}") if integer else ("a number", f"{most:g}")
            raise ValueError(f"{name} must be {what} above 0 and at most {bound}, got {value!r}")
        calls.append((setter, value if integer else float(value)))

    def configure(planner):
        for setter, value in calls:
            getattr(planner, setter)(value)

    return OmplPlanner(kind, configure)


def _installed() -> bool:
    try:
        return importlib.util.find_spec("ompl") is not None
    except (ImportError, ValueError):  # a module entry without a spec: hidden
        return False


# `navopt algos` says so when the extra is missing (the planners then raise PlannerError).
_OMPL = "ompl" if _installed() else "ompl, NOT INSTALLED: pip install 'navopt[ompl]'"


@plugin(description=f"OMPL RRT-Connect: bidirectional RRT, fast, not optimising ({_OMPL})")
def rrtconnect(*, range: float | None = None):
    return _planner("RRTConnect", range=range)


@plugin(description=f"OMPL RRT*: asymptotically optimal RRT ({_OMPL})")
def rrtstar(
    *,
    range: float | None = None,
    goal_bias: float | None = None,
    rewire_factor: float | None = None,
):
    return _planner("RRTstar", range=range, goal_bias=goal_bias, rewire_factor=rewire_factor)


@plugin(description=f"OMPL BIT*: batch informed trees, asymptotically optimal ({_OMPL})")
def bitstar(*, samples_per_batch: int | None = None, rewire_factor: float | None = None):
    return _planner("BITstar", samples_per_batch=samples_per_batch, rewire_factor=rewire_factor)


@plugin(description=f"OMPL PRM*: asymptotically optimal probabilistic roadmap ({_OMPL})")
def prmstar():
    return _planner("PRMstar")
