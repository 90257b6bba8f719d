"""Scenario files: a workspace (bounds, polygonal obstacles), start, goal and the task settings.

`Scenario.load` parses and validates a JSON file (format in docs/scenarios.md); every problem is
raised as one `ScenarioError` whose message names the file and the offending field, so the CLI can
print it on one line and exit with status 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import shapely
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Strict,
    Tag,
    ValidationError,
    field_validator,
)
from shapely.geometry import Point, Polygon

from navopt import limits, models
from navopt.geometry.overlay import area_outside
from navopt.geometry.spatial import EdgeGrid, build_grid, cell_size
from navopt.geometry.workspace import Edges, pack_edges
from navopt.params import DEFAULT_PARAM_BOUNDS, PARAM_NAMES

# Default weights of eq. 12: w1·f1 + w2·f2 + w3·f3 + w4·f4 (the paper does not publish its own).
DEFAULT_WEIGHTS: dict[str, float] = {
    "length": 1.0,  # w1, on f1 = steps·S_w
    "smoothness": 1.0,  # w2, on f2 = rd_back
    "min_distance": 10.0,  # w3, on f3 = 1/d_min
    "safety_distance": 10.0,  # w4, on f4 = 1/D1
}
DEFAULT_TOLERANCE = 0.5
DEFAULT_MAX_STEPS = 200


class ScenarioError(ValueError):
    """A scenario file (or dict) that cannot be used; the message names the source and field."""


Finite = Annotated[float, Strict(), Field(allow_inf_nan=False)]  # for pydantic schemas
# Coordinates and parameter bounds within ±limits.COORDINATE: at 1e308 a difference of two is
# inf and GEOS's noding fails; 1e12 keeps a millimetre's precision on a 1e9 m map.
Bounded = Annotated[Finite, Field(ge=-limits.COORDINATE, le=limits.COORDINATE)]
XY = tuple[Bounded, Bounded]
Ring = list[XY]


class _HoledObstacle(BaseModel):
    """An obstacle with holes: its outer ring and the rings of free space cut out of it."""

    model_config = ConfigDict(extra="forbid")

    shell: Ring
    holes: list[Ring]


# An obstacle is a ring, or an object with holes; the tags name the two forms in error paths,
# and describe_validation_error leaves them out.
_OBSTACLE_FORMS = ("ring", "holed")
Obstacle = Annotated[
    Annotated[Ring, Tag("ring")] | Annotated[_HoledObstacle, Tag("holed")],
    Discriminator(lambda v: "holed" if isinstance(v, dict | _HoledObstacle) else "ring"),
]


class _ScenarioFile(BaseModel):
    """The on-disk schema; cross-field checks live in validators so errors keep a location."""

    model_config = ConfigDict(extra="forbid")

    name: Annotated[str, Strict(), Field(min_length=1)]
    description: Annotated[str, Strict()] = ""
    bounds: tuple[Bounded, Bounded, Bounded, Bounded]
    start: XY
    goal: XY
    obstacles: list[Obstacle]
    tolerance: Bounded = Field(default=DEFAULT_TOLERANCE, gt=0)
    max_steps: Annotated[int, Strict()] = Field(default=DEFAULT_MAX_STEPS, gt=0, le=100_000)
    weights: dict[str, Annotated[Finite, Field(ge=0)]] = Field(default_factory=dict)
    param_bounds: dict[str, tuple[Bounded, Bounded]] = Field(default_factory=dict)
    escape: Annotated[bool, Strict()] = False
    model: Annotated[str, Strict()] = models.DEFAULT  # a name of navopt.models
    model_options: dict[str, Any] = Field(default_factory=dict)  # the model's own settings
    # the robot's disc (0: a point)
    robot_radius: Annotated[Finite, Field(ge=0, le=limits.COORDINATE)] = 0.0

    @field_validator("bounds")
    @classmethod
    def _ordered(cls, b):
        if not (b[0] < b[2] and b[1] < b[3]):
            raise ValueError("must be [xmin, ymin, xmax, ymax] with xmin < xmax and ymin < ymax")
        side, magnitude = min(b[2] - b[0], b[3] - b[1]), max(map(abs, b))
        if not side >= max(limits.SMALLEST, limits.RESOLVABLE * magnitude):
            raise ValueError(
                f"a side of {side:.3g} is too small at coordinates of {magnitude:.3g}: each side "
                f"must be at least {limits.SMALLEST:g} and {limits.RESOLVABLE:g} of them"
            )
        return b

    @field_validator("model")
    @classmethod
    def _known_model(cls, name):
        if name not in models.names():
            raise ValueError(f"unknown model {name!r} (known: {', '.join(models.names())})")
        return name

    @field_validator("weights")
    @classmethod
    def _known_weights(cls, w):
        unknown = sorted(set(w) - set(DEFAULT_WEIGHTS))
        if unknown:
            raise ValueError(f"unknown weight {unknown[0]!r} (known: {', '.join(DEFAULT_WEIGHTS)})")
        return w

    @field_validator("param_bounds")
    @classmethod
    def _known_params(cls, pb):
        for name, (lo, hi) in pb.items():
            if name not in PARAM_NAMES:
                raise ValueError(f"unknown parameter {name!r} (known: {', '.join(PARAM_NAMES)})")
            if not 0 < lo < hi:
                raise ValueError(f"{name}: bounds must satisfy 0 < low < high, got [{lo}, {hi}]")
        return pb


class _Located(ValueError):
    """A validation failure with an explicit field path (raised from model validators)."""

    def __init__(self, where: str, message: str):
        super().__init__(message)
        self.where = where


def _vertex_problem(ring: list[tuple[float, float]]) -> str | None:
    """What is wrong with a ring's vertices (too few, two in a row equal), if anything."""
    if len(ring) < 3:
        return f"needs at least 3 vertices, got {len(ring)}"
    for k in range(len(ring)):
        if ring[k] == ring[k - 1]:
            if k == 0:
                return "first and last vertex are equal (rings are not closed)"
            return f"vertices {k - 1} and {k} coincide"
    return None


def _rings(rings: list[tuple[str, list]]) -> np.ndarray:
    """The (where, vertices) rings as LinearRings, refused at the first that is bad: too few or
    coinciding vertices, self-intersecting, zero area. The shapely checks run on all rings at
    once (a 12,000-obstacle map in a fraction of a second, not seconds)."""
    bad = next((k for k, (_, ring) in enumerate(rings) if _vertex_problem(ring)), len(rings))
    good = [ring for _, ring in rings[:bad]]
    if good:
        coords = np.array([xy for ring in good for xy in ring], dtype=float)
        index = np.repeat(np.arange(len(good)), [len(ring) for ring in good])
        linear = shapely.linearrings(coords, indices=index)
    else:
        linear = np.empty(0, dtype=object)
    simple = shapely.is_simple(linear)
    area = shapely.area(shapely.polygons(linear))
    failing = np.nonzero(~simple | ~(area > 0))[0]
    if len(failing):
        k = failing[0]
        raise _Located(
            rings[k][0], "ring has zero area" if simple[k] else "ring is self-intersecting"
        )
    if bad < len(rings):
        raise _Located(rings[bad][0], _vertex_problem(rings[bad][1]))
    return linear


def _vertex_count(obstacles: Any) -> int:
    """The vertices of a file's obstacles, counted before they are validated (wrong types count
    nothing here; validation refuses them)."""
    if not isinstance(obstacles, list):
        return 0
    count = 0
    for obstacle in obstacles:
        if isinstance(obstacle, dict):
            rings = [obstacle.get("shell"), *(obstacle.get("holes") or [])]
            count += sum(len(r) for r in rings if isinstance(r, list))
        elif isinstance(obstacle, list):
            count += len(obstacle)
    return count


def _check_model_options(spec: _ScenarioFile) -> dict[str, Any]:
    try:
        return models.get(spec.model).check_options(dict(spec.model_options))
    except ValueError as exc:
        raise _Located("model_options", str(exc)) from None


def _check_fitness_ceiling(spec: _ScenarioFile) -> None:
    """Refuse weights and parameter bounds under which eq. 12 could overflow: the largest fitness
    any path can get (an unfinished path, eq. 11's 2.5·max_steps steps of the longest step, plus
    the guided model's remaining distance, under 10⁶ times the bounds' perimeter; at most
    max_steps reversals; the floors of d_min and D1) must stay below limits.FITNESS."""
    from navopt.models.base import D_MIN_FLOOR

    weights = {**DEFAULT_WEIGHTS, **spec.weights}
    bounds = {**default_param_bounds(spec.tolerance), **spec.param_bounds}
    xmin, ymin, xmax, ymax = spec.bounds
    longest = 2.5 * spec.max_steps * bounds["step"][1] + 2e6 * ((xmax - xmin) + (ymax - ymin))
    ceiling = (
        weights["length"] * longest
        + weights["smoothness"] * spec.max_steps
        + weights["min_distance"] / D_MIN_FLOOR
        + weights["safety_distance"] / min(bounds["d1"][0], D_MIN_FLOOR)
    )
    if not ceiling <= limits.FITNESS:
        raise _Located(
            "weights",
            f"a path's fitness (eq. 12) could reach {ceiling:.3g}, over the limit of "
            f"{limits.FITNESS:g}: lower the weights (or raise param_bounds.d1's low bound)",
        )


def _polygons(obstacles: list[Ring | _HoledObstacle]) -> tuple[Polygon, ...]:
    """The obstacles as normalised polygons, each ring checked by _rings, each obstacle with
    holes checked to be a valid polygon."""
    rings = []
    for i, obstacle in enumerate(obstacles):
        if isinstance(obstacle, _HoledObstacle):
            rings.append((f"obstacles[{i}].shell", obstacle.shell))
            rings += [(f"obstacles[{i}].holes[{k}]", h) for k, h in enumerate(obstacle.holes)]
        else:
            rings.append((f"obstacles[{i}]", obstacle))
    linear = _rings(rings)
    out = np.empty(len(obstacles), dtype=object)
    plain = [i for i, o in enumerate(obstacles) if not isinstance(o, _HoledObstacle)]
    first = np.cumsum([0] + [1 + len(getattr(o, "holes", ())) for o in obstacles])
    out[plain] = shapely.polygons(linear[first[plain]])
    for i in sorted(set(range(len(obstacles))) - set(plain)):
        poly = Polygon(linear[first[i]], linear[first[i] + 1 : first[i + 1]])
        if not poly.is_valid:
            # e.g. "Hole lies outside shell[3 5]", "Self-intersection[2 2]"
            reason = shapely.is_valid_reason(poly)
            raise _Located(f"obstacles[{i}]", f"holes do not fit the shell: {reason}")
        out[i] = poly
    return tuple(shapely.normalize(out))


def _check_geometry(spec: _ScenarioFile) -> tuple[Polygon, ...]:
    """Checks that need the shapes: valid rings, start and goal in free space, a reachable goal."""
    xmin, ymin, xmax, ymax = spec.bounds
    polygons = _polygons(spec.obstacles)
    for key in ("start", "goal"):
        x, y = getattr(spec, key)
        if not (xmin < x < xmax and ymin < y < ymax):
            raise _Located(key, f"({x}, {y}) is not strictly inside the bounds")
        hit = np.nonzero(shapely.intersects(np.array(polygons, dtype=object), Point(x, y)))[0]
        if len(hit):
            raise _Located(key, f"({x}, {y}) lies inside or on obstacles[{hit[0]}]")
        if spec.robot_radius > 0:
            _check_disc(key, (x, y), spec, polygons)
    gap = math.dist(spec.start, spec.goal)
    if gap < spec.tolerance:  # the navigator's own test of arrival, before its first step
        raise _Located(
            "tolerance",
            f"{spec.tolerance:g} reaches from the goal to the start ({gap:.6g} apart): the robot "
            "would arrive without a step",
        )
    step_hi = spec.param_bounds.get("step", (0.0, 0.0))[1]
    if step_hi > 2 * spec.tolerance:
        raise _Located(
            "param_bounds.step",
            f"upper bound {step_hi} exceeds 2*tolerance = {2 * spec.tolerance}: "
            "the robot could circle the goal without ever reaching it",
        )
    return polygons


def _check_disc(key: str, xy: tuple[float, float], spec: _ScenarioFile, polygons) -> None:
    """A start or goal where the robot's disc would overlap an obstacle or a wall (its centre
    nearer than robot_radius) is no place for the robot to be."""
    x, y = xy
    xmin, ymin, xmax, ymax = spec.bounds
    radius = spec.robot_radius
    walls = min(x - xmin, xmax - x, y - ymin, ymax - y)
    if walls < radius:
        raise _Located(
            key, f"({x}, {y}) is {walls:.6g} from the bounds, closer than robot_radius {radius:g}"
        )
    if polygons:
        gaps = shapely.distance(np.array(polygons, dtype=object), Point(x, y))
        nearest = int(np.argmin(gaps))
        if gaps[nearest] < radius:
            raise _Located(
                key,
                f"({x}, {y}) is {gaps[nearest]:.6g} from obstacles[{nearest}], closer than "
                f"robot_radius {radius:g}",
            )


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated navigation task. Build it with `Scenario.load` or `Scenario.from_dict`."""

    name: str
    bounds: tuple[float, float, float, float]
    start: tuple[float, float]
    goal: tuple[float, float]
    obstacles: tuple[Polygon, ...]
    tolerance: float = DEFAULT_TOLERANCE
    max_steps: int = DEFAULT_MAX_STEPS
    weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))
    param_bounds: dict[str, tuple[float, float]] = field(
        default_factory=lambda: dict(DEFAULT_PARAM_BOUNDS)
    )
    description: str = ""
    escape: bool = False  # the navigator's local-minimum escape (navopt.evaluation.navigator)
    model: str = models.DEFAULT  # the field the robot follows: a name of navopt.models
    model_options: dict[str, Any] = field(default_factory=dict)  # FieldModel.check_options
    robot_radius: float = 0.0  # the robot's disc: collision and clearance count from it
    source: str = "<dict>"

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        source = str(path)
        # NaN and 1e999 are read as floats: the schema refuses them naming the field
        data = limits.load_json(source, ScenarioError, finite=False)
        return cls.from_dict(data, source=source)

    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>") -> Scenario:
        if not isinstance(data, dict):
            raise ScenarioError(
                f"{source}: top level must be a JSON object, got {type(data).__name__}"
            )
        limits.VERTICES.check(_vertex_count(data.get("obstacles")), source, "obstacles",
                              ScenarioError)  # fmt: skip
        try:
            spec = _ScenarioFile.model_validate(data)
            _check_fitness_ceiling(spec)
            model_options = _check_model_options(spec)
            obstacles = _check_geometry(spec)
        except ValidationError as exc:
            raise ScenarioError(f"{source}: {describe_validation_error(exc)}") from None
        except _Located as exc:
            raise ScenarioError(f"{source}: {exc.where}: {exc}") from None
        return cls(
            name=spec.name,
            description=spec.description,
            bounds=tuple(spec.bounds),
            start=tuple(spec.start),
            goal=tuple(spec.goal),
            obstacles=obstacles,
            tolerance=spec.tolerance,
            max_steps=spec.max_steps,
            weights={**DEFAULT_WEIGHTS, **spec.weights},
            param_bounds={**default_param_bounds(spec.tolerance), **spec.param_bounds},
            escape=spec.escape,
            model=spec.model,
            model_options=model_options,
            robot_radius=spec.robot_radius,
            source=source,
        )

    def to_dict(self) -> dict[str, Any]:
        """The scenario as a JSON-ready dict that `from_dict` reads back to an equal scenario
        (without `model` for the paper's and `robot_radius` for a point robot, so older
        scenarios serialise as they always did)."""
        data = {
            "name": self.name,
            "description": self.description,
            "bounds": list(self.bounds),
            "start": list(self.start),
            "goal": list(self.goal),
            "obstacles": [_obstacle_dict(poly) for poly in self.obstacles],
            "tolerance": self.tolerance,
            "max_steps": self.max_steps,
            "weights": dict(self.weights),
            "param_bounds": {k: list(v) for k, v in self.param_bounds.items()},
            "escape": self.escape,
        }
        if self.model != models.DEFAULT:
            data["model"] = self.model
        if self.model_options:
            data["model_options"] = dict(self.model_options)
        if self.robot_radius > 0:
            data["robot_radius"] = self.robot_radius
        return data

    @cached_property
    def edges(self) -> Edges:
        """Obstacle edges packed into flat arrays for the compiled kernels."""
        return pack_edges(self.obstacles)

    @cached_property
    def edge_grid(self) -> EdgeGrid:
        """The edges' spatial index (navopt.geometry.spatial), cells sized from the D2 range
        searched."""
        return build_grid(self.edges, cell_size(self.edges, self.param_bounds["d2"]))

    @property
    def field_model(self) -> models.FieldModel:
        """The field model named by `model` (navopt.models)."""
        return models.get(self.model)

    @cached_property
    def precomputed(self):
        """What the model computes once per scenario (the guided model's guide), on first use.
        Held here so that a navigation does not look it up again; a model may cache it per
        geometry too, so that copies of one map share it."""
        return self.field_model.prepare(self)

    def with_model(self, name: str) -> Scenario:
        """This scenario with the field model `name`; raises ScenarioError for an unknown one."""
        if name not in models.names():
            known = ", ".join(models.names())
            raise ScenarioError(f"{self.source}: model: unknown model {name!r} (known: {known})")
        return self._same_geometry(model=name)

    def with_model_options(self, options: dict[str, Any], source: str | None = None) -> Scenario:
        """This scenario with its model's `options` (FieldModel.check_options); raises
        ScenarioError naming the option, and `source` (default: this scenario's file) as where
        they came from, if the model refuses them."""
        try:
            checked = self.field_model.check_options(dict(options))
        except ValueError as exc:
            raise ScenarioError(f"{source or self.source}: model_options: {exc}") from None
        return self._same_geometry(model_options=checked)

    def with_query(self, start, goal) -> Scenario:
        """This map with another start and goal (unchecked: navopt.tuning.queries checks them)."""
        return self._same_geometry(start=tuple(map(float, start)), goal=tuple(map(float, goal)))

    def _same_geometry(self, **changes) -> Scenario:
        """A copy with `changes` that shares the packed edges and their grid, which depend only on
        the geometry, rather than building them again; what the model precomputes is not shared
        (it depends on the model and the goal)."""
        copy = replace(self, **changes)
        for name in ("edges", "edge_grid"):
            copy.__dict__[name] = getattr(self, name)  # cached_property's own slot
        return copy

    @property
    def lower(self) -> np.ndarray:
        return np.array([self.param_bounds[n][0] for n in PARAM_NAMES])

    @property
    def upper(self) -> np.ndarray:
        return np.array([self.param_bounds[n][1] for n in PARAM_NAMES])

    @property
    def free_area(self) -> float:
        return area_outside(shapely.box(*self.bounds), self.obstacles)


def _obstacle_dict(poly: Polygon) -> list | dict:
    """A polygon in the file format: a bare ring unless it has holes (coordinates read in one
    call per ring, not one Python object per vertex: a 12,000-obstacle map in 0.3 s, not 3)."""
    ring = shapely.get_coordinates(poly.exterior)[:-1].tolist()
    if not poly.interiors:
        return ring
    holes = [shapely.get_coordinates(hole)[:-1].tolist() for hole in poly.interiors]
    return {"shell": ring, "holes": holes}


def default_param_bounds(tolerance: float) -> dict[str, tuple[float, float]]:
    """The search box a scenario of this tolerance gets by default: steps of at most 2·Tol,
    so that the robot cannot circle the goal."""
    lo, hi = DEFAULT_PARAM_BOUNDS["step"]
    return {**DEFAULT_PARAM_BOUNDS, "step": (min(lo, tolerance), min(hi, 2 * tolerance))}


def describe_validation_error(exc: ValidationError) -> str:
    """The first pydantic error as 'field.path: message' with list indices in brackets."""
    err = exc.errors()[0]
    where = ""
    for before, part in zip((None, *err["loc"]), err["loc"], strict=False):
        if isinstance(before, int) and part in _OBSTACLE_FORMS:
            continue
        where += f"[{part}]" if isinstance(part, int) else (f".{part}" if where else str(part))
    message = err["msg"]
    if err["type"] == "extra_forbidden":
        message = "unknown key"
    elif err["type"] == "missing":
        message = "too few items" if isinstance(err["loc"][-1], int) else "missing required key"
    elif err["type"] == "finite_number":
        message = f"must be a finite number, got {err['input']!r}"
    if message.startswith("Value error, "):
        message = message[len("Value error, ") :]
    return f"{where}: {message}" if where else message
