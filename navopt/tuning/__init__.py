"""Map-level tuning (issue 19): one parameter set for every start and goal on a map.

`draw_queries` and `read_queries` give the training and held-out queries, `MapTuningProblem` is
the pymoo problem over them, `tune` runs an algorithm on it and returns a `TunedField`, which
`go` (or `TunedField.on(scenario).go`) applies to a new query without optimising.
"""

from navopt.tuning.errors import TuningError
from navopt.tuning.problem import MapTuningProblem
from navopt.tuning.queries import draw_queries, draw_split, read_queries
from navopt.tuning.tuned import TunedField, fingerprint, go, read_tuned, tune

__all__ = [
    "MapTuningProblem",
    "TunedField",
    "TuningError",
    "draw_queries",
    "draw_split",
    "fingerprint",
    "go",
    "read_queries",
    "read_tuned",
    "tune",
]
