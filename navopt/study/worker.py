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
import numpy as np

from navopt.algorithms.termination import StopRule
from navopt.evaluation.problem import OBJECTIVE_NAMES, NavigationProblem, evaluate
from navopt.registry import ShadowedPluginWarning, load_plugin
from navopt.scenario import Scenario
from navopt.solver import solve
from navopt.study.hypervolume import HypervolumeTrace, reference_point
from navopt.tuning import tune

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
    "numba_threads"}, is a `navopt.solve` call (a multi-objective algorithm's result also holds
    its anytime "hypervolume", navopt.study.hypervolume), or with "problem" (a map-level tuning
    problem of the study's `problems`) a `navopt.tuning.tune` call; a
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
                budget=Budget.from_dict(task["budget"]),
                simplify=task["simplify"],
            ).to_dict()
        else:
            with warnings.catch_warnings():  # the driver has said it once (validate_plugins)
                warnings.simplefilter("ignore", ShadowedPluginWarning)
                result = (_tuned if task.get("problem") else _solved)(scenario, task)
        return {"status": "ok", "result": result, "worker": worker}
    except Exception as exc:
        return {
            "status": "failed",
            "error": f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=20)}",
            "worker": worker,
        }


def _solved(scenario: Scenario, task: Mapping[str, Any]) -> dict[str, Any]:
    """`navopt.solve`'s result of an algorithm task; for a multi-objective algorithm with the
    anytime hypervolume of what it evaluated and the reference point it is normalised by."""
    trace = None
    if load_plugin(task["algorithm"]).multi_objective:
        trace = HypervolumeTrace(reference_point(scenario))
    result = solve(
        scenario,
        task["algorithm"],
        seed=task["seed"],
        options=task["options"],
        stop=StopRule(**task["stop"]),
        problem=None
        if trace is None
        else lambda multi: trace.watch(NavigationProblem(scenario, multi_objective=multi)),
    ).to_dict()
    if trace is not None:
        result["hypervolume"] = trace.record()
        result["hypervolume_reference"] = dict(
            zip(OBJECTIVE_NAMES, trace.reference.tolist(), strict=True)
        )
    return result


def _tuned(scenario: Scenario, task: Mapping[str, Any]) -> dict[str, Any]:
    """A map-level tuning run (navopt.tuning.tune) as a study result: the keys a store row
    reads, with `fitness` the tuning problem's single objective and `held_out` (and
    `training`) the tuned field's figures on those queries."""
    problem = task["problem"]
    tuning = tune(
        scenario,
        np.asarray(problem["training"], dtype=float),
        task["algorithm"],
        seed=task["seed"],
        options=task["options"],
        stop=StopRule(**task["stop"]),
        heldout=np.asarray(problem["heldout"], dtype=float),
    )
    tuned = tuning.field
    history, figures = tuned.history, tuned.figures
    return {
        "scenario": scenario.name,
        "algorithm": task["algorithm"],
        "seed": task["seed"],
        "options": tuned.options,
        "params": tuned.params.to_dict(),
        "fitness": history[-1]["best"],  # the best so far: the tuned row's objective
        "objectives": dict.fromkeys(OBJECTIVE_NAMES),
        "metrics": {},
        "reached": figures["training"]["success"] == 1.0,  # every training query arrived
        "collision": False,
        "evaluations": tuned.evaluations,
        "generations": tuned.generations,
        "time_s": tuning.time_s,
        "stop_reason": tuned.stop_reason,
        "history": history,
        "multi_objective": False,
        "map_tuning": True,
        "training": figures["training"],
        "held_out": figures["heldout"],
    }
