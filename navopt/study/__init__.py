"""Studies: many seeded runs of several algorithms on several scenarios, stored in SQLite.

    study = StudyDefinition.build(["scenarios/env1.json"], ["ga", "hgsa"], 15)
    outcome = run_study(study, "study.db")
    write_report("study.db", "report/")          # navopt.report.write_report

A study is a grid scenario × algorithm × run index. Every run is an ordinary `navopt.solve`
call whose seed is derived from the run's identity (`run_seed`), so any stored run can be
recomputed alone and gives the same result to the bit:

    navopt.solve(scenario, algorithm, seed=row["seed"], options=..., stop=study.stop)

One module per part, in the order the data flows:

- `definition`: what a study computes (`StudyDefinition`, `RunKey`, `run_seed`);
- `store`: the SQLite store (`StudyStore`, `load_rows`), the only thing reports read;
- `worker`: one run in a worker process (`run_task`: plain data in, plain data out);
- `executors`: a local spawn process pool or a Dask cluster, as concurrent.futures executors;
- `driver`: `run_study`, the one loop that submits runs, retries those whose worker died and
  writes each finished run to the store; `paper_study()`, the paper's Table 1.

The store layout, the seed formula and the resume rules are described in docs/studies.md.
"""

from navopt.study.definition import (
    ALL,
    RunKey,
    StudyDefinition,
    StudyError,
    run_seed,
    scenario_hash,
)
from navopt.study.driver import (
    MAX_RETRIES,
    PAPER_OPTIONS,
    StudyOutcome,
    paper_scenarios,
    paper_study,
    print_progress,
    run_study,
)
from navopt.study.executors import SCHEDULER_TIMEOUT
from navopt.study.store import COLUMN_NAMES, RUN_COLUMNS, SCHEMA_VERSION, StudyStore, load_rows
from navopt.study.worker import run_task

__all__ = [
    "ALL",
    "COLUMN_NAMES",
    "MAX_RETRIES",
    "PAPER_OPTIONS",
    "RUN_COLUMNS",
    "SCHEDULER_TIMEOUT",
    "SCHEMA_VERSION",
    "RunKey",
    "StudyDefinition",
    "StudyError",
    "StudyOutcome",
    "StudyStore",
    "load_rows",
    "paper_scenarios",
    "paper_study",
    "print_progress",
    "run_seed",
    "run_study",
    "run_task",
    "scenario_hash",
]
