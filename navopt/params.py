"""The seven field parameters the optimisers search (the paper's seven sub-strings).

The order of `PARAM_NAMES` is the order everywhere: a `FieldParams`, a row of a pymoo `X`,
the `params` object of a result file and the columns of a study store.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import astuple, dataclass, fields

import numpy as np

from navopt import limits


@dataclass(frozen=True)
class FieldParams:
    """One parametrisation of the vector field and the navigator."""

    q_goal: float  # Q_G, charge of the goal
    k1: float  # attraction coefficient
    q_obstacle: float  # Q_o = l_i, line charge density of obstacle edges
    k2: float  # repulsion coefficient
    d1: float  # D1, basic safety distance (the singularity sits at distance D1)
    d2: float  # D2, range of the repulsive field
    step: float  # S_w, motion step size

    @classmethod
    def from_array(cls, values) -> FieldParams:
        values = np.asarray(values, dtype=float)
        if values.shape != (len(PARAM_NAMES),):
            raise ValueError(f"expected {len(PARAM_NAMES)} parameter values, got {values.shape}")
        return cls(*(float(v) for v in values))

    @classmethod
    def from_dict(cls, values: Mapping) -> FieldParams:
        """From outside data (a result or tuned file's `params`, `--params`): exactly the seven
        names, each a positive number within navopt.limits.COORDINATE, as every scenario's
        `param_bounds` are; a ValueError says which is not. Beyond it the field's terms can
        overflow: Q_o = 1e308 made every step of a path NaN."""
        if not isinstance(values, Mapping) or set(values) != set(PARAM_NAMES):
            raise ValueError(f"must be an object of exactly {', '.join(PARAM_NAMES)}")
        for name in PARAM_NAMES:
            value = values[name]
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not 0 < value <= limits.COORDINATE
            ):
                raise ValueError(
                    f"{name}: must be a positive number of at most {limits.COORDINATE:g}, "
                    f"got {limits.shown(value)}"
                )
        return cls(**{name: float(values[name]) for name in PARAM_NAMES})

    def to_array(self) -> np.ndarray:
        return np.array(astuple(self), dtype=float)

    def to_dict(self) -> dict[str, float]:
        return dict(zip(PARAM_NAMES, astuple(self), strict=True))


PARAM_NAMES: tuple[str, ...] = tuple(f.name for f in fields(FieldParams))

# Default search box. Only the direction of E matters, so the four charge/coefficient genes
# share one range; step stops at 2*Tol (0.5 by default) so the goal can always be hit.
DEFAULT_PARAM_BOUNDS: dict[str, tuple[float, float]] = {
    "q_goal": (0.1, 10.0),
    "k1": (0.1, 10.0),
    "q_obstacle": (0.1, 10.0),
    "k2": (0.1, 10.0),
    "d1": (0.1, 3.0),
    "d2": (0.5, 10.0),
    "step": (0.2, 1.0),
}

DEFAULT_PARAMS = FieldParams(q_goal=1.0, k1=1.0, q_obstacle=1.0, k2=1.0, d1=0.5, d2=3.0, step=0.5)
"""The one documented parametrisation, what `navopt solve --algo default` evaluates: the row of
docs/api.md's example. The paper publishes no parameter values, so each is a plain reading:
q_goal = k1 = k2 = 1 and q_obstacle = 1 (the paper fixes l_i = 1), unit charges and coefficients
whose ratio k1·Q_G / (k2·Q_o) = 1 weighs attraction and repulsion alike; d1 = 0.5, the default
goal tolerance Tol; d2 = 3.0 = 6·D1, a repulsive range of a few steps; step = 0.5 = Tol, inside
the default step range 0.2 – 2·Tol. A scenario whose `param_bounds` exclude a value gets it
clipped into them (`navopt.algorithms.baselines.DefaultRow`)."""
