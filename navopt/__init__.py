"""navopt: vector-field robot navigation tuned by evolutionary optimisation (Zou & Zhu).

Data flows one way: scenario file → Scenario (workspace) → field → navigator → Path → metrics →
NavigationProblem → algorithm → result → store, report, figures.
"""

from importlib import import_module

from navopt.kernel_cache import keep_out_of_the_package

keep_out_of_the_package()  # before any kernel is decorated

from navopt.version import __version__  # noqa: E402

# The public names and their modules, imported on first use (PEP 562): `navopt --help` and a
# refused input need none of numba, scipy or pymoo, which take most of a second to import.
_HOMES = {
    "measure": "navopt.evaluation.metrics",
    "Path": "navopt.evaluation.navigator",
    "PathBatch": "navopt.evaluation.navigator",
    "field": "navopt.evaluation.navigator",
    "navigate": "navopt.evaluation.navigator",
    "navigate_batch": "navopt.evaluation.navigator",
    "NavigationProblem": "navopt.evaluation.problem",
    "evaluate": "navopt.evaluation.problem",
    "PARAM_NAMES": "navopt.params",
    "FieldParams": "navopt.params",
    "Scenario": "navopt.scenario",
    "ScenarioError": "navopt.scenario",
    "SolveResult": "navopt.solver",
    "solve": "navopt.solver",
}

__all__ = ["__version__", *_HOMES]


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module 'navopt' has no attribute {name!r}")
    value = getattr(import_module(_HOMES[name]), name)
    globals()[name] = value  # found directly from now on
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_HOMES})
