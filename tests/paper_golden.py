"""Golden results of the paper's model, the reference for tests/test_guide.py's bit-identity test.

`python tests/paper_golden.py` writes tests/data/paper_golden.json; it was run once at commit
3ef6a10 (before the guided model existed), and the test recomputes the same records with the
current code and compares them to the bit (floats are stored as their exact hex form).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from navopt import Scenario
from navopt.algorithms.termination import StopRule
from navopt.evaluation.navigator import navigate_batch
from navopt.evaluation.problem import evaluate
from navopt.solver import solve

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
GOLDEN = Path(__file__).resolve().parent / "data" / "paper_golden.json"
SOLVES = [
    (name, algo, seed) for name in ("env1", "trap_u") for algo in ("ga", "hgsa") for seed in (0, 1)
]
SOLVE_EVALS = 300
BATCH_SCENARIOS = ("env1", "env2", "env3", "trap_u", "trap_u_escape", "trap_wall")
BATCH_ROWS = 24


def _digest(array) -> str:
    return hashlib.sha256(np.ascontiguousarray(array, dtype=np.float64).tobytes()).hexdigest()


def solve_record(name: str, algo: str, seed: int) -> dict:
    result = solve(
        Scenario.load(SCENARIOS / f"{name}.json"),
        algo,
        seed=seed,
        stop=StopRule(max_evals=SOLVE_EVALS),
    )
    return {
        "fitness": float(result.fitness).hex(),
        "params": [float(v).hex() for v in result.params.to_array()],
        "metrics": {k: float(v).hex() for k, v in result.metrics.items()},
        "evaluations": result.evaluations,
        "path": _digest(result.path),
    }


def batch_record(name: str) -> dict:
    """A fixed random population navigated and scored: the paper kernel and eq. 11-12."""
    scenario = Scenario.load(SCENARIOS / f"{name}.json")
    rng = np.random.default_rng(12345)
    X = scenario.lower + rng.random((BATCH_ROWS, 7)) * (scenario.upper - scenario.lower)
    paths = navigate_batch(scenario, X)
    points = [paths.points[k, : paths.steps[k] + 1] for k in range(BATCH_ROWS)]
    return {
        "paths": _digest(np.concatenate(points)),
        "steps": paths.steps.tolist(),
        "stuck_at": paths.stuck_at.tolist(),
        "fitness": [float(v).hex() for v in evaluate(scenario, X).fitness],
    }


def records() -> dict:
    return {
        "solves": {f"{n}/{a}/{s}": solve_record(n, a, s) for n, a, s in SOLVES},
        "batches": {name: batch_record(name) for name in BATCH_SCENARIOS},
    }


if __name__ == "__main__":
    document = {"command": "python tests/paper_golden.py (at commit 3ef6a10)", **records()}
    GOLDEN.write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")
