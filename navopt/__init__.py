"""navopt: vector-field robot navigation tuned by evolutionary optimisation (Zou & Zhu).

Data flows one way: scenario file → Scenario (workspace) → field → navigator → Path → metrics →
NavigationProblem → algorithm → result → store, report, figures.
"""

from navopt.kernel_cache import keep_out_of_the_package

keep_out_of_the_package()  # before any kernel is decorated

# ruff: noqa: E402
from navopt.evaluation.metrics import measure
from navopt.evaluation.navigator import Path, PathBatch, field, navigate, navigate_batch
from navopt.evaluation.problem import NavigationProblem, evaluate
from navopt.params import PARAM_NAMES, FieldParams
from navopt.scenario import Scenario, ScenarioError
from navopt.solver import SolveResult, solve
from navopt.version import __version__

__all__ = [
    "__version__",
    "PARAM_NAMES",
    "FieldParams",
    "NavigationProblem",
    "Path",
    "PathBatch",
    "Scenario",
    "ScenarioError",
    "SolveResult",
    "evaluate",
    "field",
    "measure",
    "solve",
    "navigate",
    "navigate_batch",
]
