"""Start/goal queries for map-level tuning: drawn from a seed, or read from a file.

A drawn query's start and goal are uniform in the map's free region at a clearance c (each at
least c from every obstacle and wall: not closer than the robot can start), at least a minimum
separation apart, and in the same connected part of that region, so a path keeping c joins them.
The training and the held-out queries come from two independent streams of one seed
(`numpy.random.SeedSequence(seed).spawn(2)`), and a held-out query equal to a training one is
dropped, so the held-out figures never measure a query the parameters were tuned on.

Queries are arrays of shape (n, 2, 2): query k is ((sx, sy), (gx, gy)) = queries[k].
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import shapely

from navopt import limits
from navopt.geometry.optimum import INFLATION, TooCostly, free_region, grown
from navopt.scenario import Scenario
from navopt.tuning.errors import TuningError

MAX_QUERIES = 100_000  # per draw or file: each is navigated once per evaluation
_ROUNDS = 2000  # candidate batches drawn before giving up: a bounded time on a map with no room
# (a tenth of that left ROS map_circular, 5 % of its bounds free, short of 50 queries)


class FreeSpace:
    """The parts of a scenario's free region at `clearance` (inside the bounds shrunk by it,
    outside the obstacles buffered by it), indexed so that many points are placed at once."""

    def __init__(self, scenario: Scenario, clearance: float):
        clearance = max(clearance, scenario.robot_radius)  # no nearer than the robot's disc fits
        xmin, ymin, xmax, ymax = scenario.bounds
        if not (math.isfinite(clearance) and 0 <= clearance < min(xmax - xmin, ymax - ymin) / 2):
            raise TuningError(
                f"{scenario.source}: clearance {clearance:g} leaves no room inside the bounds"
            )
        room = shapely.box(xmin + clearance, ymin + clearance, xmax - clearance, ymax - clearance)
        blocked = shapely.union_all(np.asarray(scenario.obstacles, dtype=object))
        if clearance > 0 and not blocked.is_empty:
            # the reference's buffer, circumscribed so that the outline keeps c everywhere
            what = f"{scenario.source}: the free space at clearance {clearance:g}"
            try:
                blocked = grown(blocked, clearance * INFLATION, what)
            except TooCostly as exc:
                raise TuningError(str(exc)) from None
        self.scenario = scenario
        self.clearance = clearance
        self.parts = shapely.get_parts(free_region(room, blocked))
        self.tree = shapely.STRtree(self.parts)

    def part_of(self, points: np.ndarray) -> np.ndarray:
        """The index of the part holding each of `points` ((n, 2)) in its interior, -1 if none."""
        out = np.full(len(points), -1, dtype=np.int64)
        found, part = self.tree.query(shapely.points(points), predicate="within")
        out[found] = part
        return out

    def check(self, queries: np.ndarray, source: str) -> None:
        """Raise TuningError naming the first query (row of `source`) whose start or goal lies
        outside this free region, whose goal lies in another part of it than its start, or
        whose start is within the scenario's tolerance of its goal (arrived before a step: its
        path of length 0 would score as the optimum)."""
        starts, goals = self.part_of(queries[:, 0]), self.part_of(queries[:, 1])
        where = f"at clearance {self.clearance:g} " if self.clearance > 0 else ""
        tolerance = self.scenario.tolerance
        for k in range(len(queries)):
            at = f"{source}: query {k}" if len(queries) > 1 else source
            gap = math.dist(queries[k, 0], queries[k, 1])
            if gap < tolerance:
                raise TuningError(
                    f"{at}: start and goal are {gap:.6g} apart, within the tolerance "
                    f"{tolerance:g}: the robot would arrive without a step"
                )
            for name, part, xy in (("start", starts[k], queries[k, 0]),
                                   ("goal", goals[k], queries[k, 1])):  # fmt: skip
                if part < 0:
                    raise TuningError(
                        f"{at}: {name} ({xy[0]:g}, {xy[1]:g}) is not in the free "
                        f"space {where}(outside the bounds, or on or in an obstacle)"
                    )
            if starts[k] != goals[k]:
                raise TuningError(
                    f"{at}: the goal cannot be reached from the start "
                    "(another part of the free space)"
                )


def start_clearance(scenario: Scenario) -> float:
    """The least distance from the scenario's start to an obstacle or a wall."""
    xmin, ymin, xmax, ymax = scenario.bounds
    x, y = scenario.start
    walls = min(x - xmin, xmax - x, y - ymin, ymax - y)
    if not scenario.obstacles:
        return walls
    point = shapely.Point(x, y)
    return min(walls, float(shapely.distance(np.asarray(scenario.obstacles), point).min()))


def default_clearance(scenario: Scenario) -> float:
    """The scenario's own start clearance, capped at Tol: a start placed far out in the open
    would otherwise rule out most of the map."""
    return min(start_clearance(scenario), scenario.tolerance)


def default_separation(scenario: Scenario) -> float:
    """A tenth of the bounds' diagonal."""
    xmin, ymin, xmax, ymax = scenario.bounds
    return math.hypot(xmax - xmin, ymax - ymin) / 10


def draw_queries(
    scenario: Scenario,
    n: int,
    seed,
    *,
    min_separation: float | None = None,
    clearance: float | None = None,
    exclude: np.ndarray | None = None,
) -> np.ndarray:
    """`n` queries ((n, 2, 2)) drawn from `seed` (an int or a numpy SeedSequence) as the module
    says; `exclude` holds queries not to draw again. Raises TuningError if the map has too little
    room for them (a bounded number of candidates is tried)."""
    if not 0 <= n <= MAX_QUERIES:
        raise TuningError(f"{scenario.source}: {n} queries: must be 0 to {MAX_QUERIES}")
    space = FreeSpace(scenario, default_clearance(scenario) if clearance is None else clearance)
    separation = default_separation(scenario) if min_separation is None else min_separation
    taken = {tuple(q.ravel()) for q in np.asarray(exclude if exclude is not None else [])}
    rng = np.random.default_rng(seed)
    xmin, ymin, xmax, ymax = scenario.bounds
    batch = max(64, 4 * n)
    drawn: list[np.ndarray] = []
    for _ in range(_ROUNDS):
        if len(drawn) >= n:
            break
        candidates = rng.uniform((xmin, ymin), (xmax, ymax), size=(batch, 2, 2))
        starts, goals = space.part_of(candidates[:, 0]), space.part_of(candidates[:, 1])
        apart = np.hypot(*(candidates[:, 1] - candidates[:, 0]).T) >= separation
        for k in np.nonzero((starts >= 0) & (starts == goals) & apart)[0]:
            if len(drawn) < n and tuple(candidates[k].ravel()) not in taken:
                drawn.append(candidates[k])
    if len(drawn) < n:
        raise TuningError(
            f"{scenario.source}: drew only {len(drawn)} of {n} queries at clearance "
            f"{space.clearance:g} and separation {separation:g}: the free space is too small"
        )
    return np.array(drawn, dtype=float).reshape(n, 2, 2)


def draw_split(
    scenario: Scenario, n_train: int, n_heldout: int, seed: int, *, train=None, **options
):
    """(training, held-out) queries from two independent streams of `seed`; no held-out query
    is a training query. `train` gives the training queries instead of drawing them (from a
    file); `options` go to `draw_queries`."""
    train_seed, heldout_seed = np.random.SeedSequence(seed).spawn(2)
    if train is None:
        train = draw_queries(scenario, n_train, train_seed, **options)
    heldout = draw_queries(scenario, n_heldout, heldout_seed, exclude=train, **options)
    return train, heldout


def read_queries(path: str | Path) -> np.ndarray:
    """Queries from a CSV file (header sx,sy,gx,gy) or a JSON file (a list of [[sx, sy], [gx, gy]]
    pairs or of {"start": [sx, sy], "goal": [gx, gy]} objects); raises TuningError naming the
    file and the row. Whether they lie in a map's free space is `FreeSpace.check`'s business.

    A name ending in .csv or .json says the format; any other (/dev/stdin, q.txt) is JSON if its
    first non-blank character is `[` or `{` (a CSV's header starts with sx), else CSV. A UTF-8
    byte-order mark, which Excel writes, is skipped. `-` is standard input, to its end."""
    if str(path) == "-":
        source, text = "stdin", limits.read_stdin(TuningError)
    else:
        source, text = str(path), limits.read_text(path, TuningError)
    text = text.removeprefix("\ufeff")
    if _is_json(source, text):
        data = limits.parse_json(text, source, TuningError)
        if not isinstance(data, list):
            raise TuningError(f"{source}: top level must be a JSON list of queries")
        _check_count(len(data), source)
        rows = [_json_row(item, source, k) for k, item in enumerate(data)]
    else:
        rows = _csv_rows(text, source)
    _check_count(len(rows), source)
    return np.array(rows, dtype=float).reshape(len(rows), 2, 2)


def _is_json(source: str, text: str) -> bool:
    suffix = Path(source).suffix.lower()
    if suffix in (".csv", ".json"):
        return suffix == ".json"
    return text.lstrip()[:1] in ("[", "{")


def _check_count(n: int, source: str, more: str = "") -> None:
    if not 0 < n <= MAX_QUERIES:
        raise TuningError(f"{source}: {n:,}{more} queries: must be 1 to {MAX_QUERIES:,}")


_HEADER = ["sx", "sy", "gx", "gy"]


def _csv_rows(text: str, source: str) -> list[list[float]]:
    reader = csv.reader(io.StringIO(text))
    header = [cell.strip() for cell in next(reader, [])]
    if header != _HEADER:
        raise TuningError(f"{source}: line 1: the header must be sx,sy,gx,gy")
    rows = []
    for line, cells in enumerate(reader, start=2):
        if not cells:
            continue
        where = f"{source}: line {line}"
        if len(cells) != len(_HEADER):
            raise TuningError(f"{where}: expected {len(_HEADER)} numbers")
        named = zip(_HEADER, cells, strict=True)
        rows.append([_csv_number(cell, f"{where}: {name}") for name, cell in named])
        if len(rows) > MAX_QUERIES:  # refused before the rest is parsed
            _check_count(len(rows), source, more=" or more")
    return rows


def _csv_number(cell: str, where: str) -> float:
    return _coordinate(limits.decimal(cell), cell, where)


def _json_row(item, source: str, k: int) -> list[float]:
    where = f"{source}: [{k}]"
    if isinstance(item, dict):
        unknown = sorted(set(item) - {"start", "goal"})
        if unknown or len(item) != 2:
            raise TuningError(f"{where}: expected keys start and goal")
        item = [item["start"], item["goal"]]
    if not (isinstance(item, list) and len(item) == 2):
        raise TuningError(f"{where}: expected [[sx, sy], [gx, gy]] or {{start, goal}}")
    return _json_point(item[0], f"{where}.start") + _json_point(item[1], f"{where}.goal")


def _json_point(item, where: str) -> list[float]:
    if not isinstance(item, list) or len(item) != 2:
        raise TuningError(f"{where}: expected 2 numbers")
    return [_json_number(value, where) for value in item]


def _json_number(value, where: str) -> float:
    """Only a JSON number: not a string ("30") nor a boolean (true is an int to Python)."""
    number = isinstance(value, int | float) and not isinstance(value, bool)
    return _coordinate(float(value) if number else None, value, where)


def _coordinate(value: float | None, raw, where: str) -> float:
    """`value`, `raw` read as a number (None if it is not one), if it is a finite coordinate."""
    if value is None:
        raise TuningError(f"{where}: {limits.shown(raw)} is not a number")
    if not (math.isfinite(value) and abs(value) <= limits.COORDINATE):
        raise TuningError(f"{where}: {limits.shown(raw)} is not a finite coordinate")
    return value
