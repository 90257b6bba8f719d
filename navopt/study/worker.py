"""The worker side of a study: plain data in, plain data out."""

from __future__ import annotations

import os
import socket
import threading
import traceback
import warnings
from collections.abc import Mapping
from typing import Any

import numba

from navopt.algorithms.termination import StopRule
from navopt.evaluation.problem import evaluate
from navopt.registry import ShadowedPluginWarning
from navopt.scenario import Scenario
from navopt.solver import solve

_warmed = False
_warmed_planners: set[str] = set()
_warm_lock = threading.Lock()


def _warm_up(scenario: Scenario) -> None:
    """Compile (or load from numba's cache) every kernel a run uses, once per process, so the
    first run's time_s does not include it."""
    global _warmed
    with _warm_lock:
        if not _warmed:
            mid = (scenario.lower + scenario.upper) / 2
            evaluate(scenario, mid[None, :])  # the batch kernels: all a run uses
            _warmed = True


def _warm_up_planner(scenario: Scenario, name: str, options: Mapping[str, Any]) -> None:
    """Plan once for one iteration with planner `name`, once per process, so that its first
    run's planning time does not include importing its library (OMPL) and building its
    bindings."""
    from navopt.planners import Budget, plan

    with _warm_lock:
        if name not in _warmed_planners:
            plan(scenario, name, options=dict(options), budget=Budget(iterations=1))
            _warmed_planners.add(name)


def run_task(task: Mapping[str, Any]) -> dict[str, Any]:
    """Run one study task in a worker. An algorithm's task, {"kind": "algorithm", "scenario":
    Scenario.to_dict(), "algorithm", "seed", "options", "stop" (StopRule.to_dict()),
    "numba_threads"}, is a `navopt.solve` call; a
    planner's, {"kind": "planner", "scenario", "algorithm" (the planner's name), "seed",
    "options", "budget" (Budget.to_dict()), "clearance", "simplify", "numba_threads"}, a
    `navopt.planners.plan` call. Either returns {"status": "ok", "result": the result's
    to_dict(), "worker"} or {"status": "failed", "error"} when the run raised. A worker that
    dies returns nothing; the driver notices."""
    worker = f"{socket.gethostname()}:{os.getpid()}"
    try:
        threads = task.get("numba_threads")
        if threads:
            numba.set_num_threads(min(int(threads), numba.config.NUMBA_NUM_THREADS))
        scenario = Scenario.from_dict(
            task["scenario"], source=f"<study: {task['scenario']['name']}>"
        )
        _warm_up(scenario)
        if task.get("kind", "algorithm") == "planner":
            from navopt.planners import Budget, plan  # only planner runs need them

            _warm_up_planner(scenario, task["algorithm"], task["options"])
            result = plan(
                scenario,
                task["algorithm"],
                seed=task["seed"],
                options=task["options"],
                clearance=task["clearance"],
                budget=Budget(**{"iterations": None, **task["budget"]}),
                simplify=task["simplify"],
            )
        else:
            with warnings.catch_warnings():  # the driver has said it once (validate_plugins)
                warnings.simplefilter("ignore", ShadowedPluginWarning)
                result = solve(
                    scenario,
                    task["algorithm"],
                    seed=task["seed"],
                    options=task["options"],
                    stop=StopRule(**task["stop"]),
                )
        return {"status": "ok", "result": result.to_dict(), "worker": worker}
    except Exception as exc:
        return {
            "status": "failed",
            "error": f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=20)}",
            "worker": worker,
        }
