"""The study driver: run every run of a definition not yet in its store, on an executor, with
retries for runs whose worker died, and report progress."""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import FIRST_COMPLETED, CancelledError, Future, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from navopt.study.definition import RunKey, StudyDefinition, StudyError
from navopt.study.executors import SCHEDULER_TIMEOUT, Backend, DaskCluster, LocalPool
from navopt.study.store import StudyStore, row_from_reply
from navopt.study.worker import run_task
from navopt.terminal import printable

MAX_RETRIES = 2  # a run whose worker dies is retried this many times before it is "failed"


Progress = Callable[[int, int, dict[str, Any]], None]


# The driver


@dataclass(frozen=True)
class StudyOutcome:
    store: Path
    total: int  # runs in the study
    found: int  # runs already stored when this call started (not recomputed)
    computed: int  # runs this call stored
    failed: int  # runs stored with status "failed" at the end
    retried: int  # runs restarted because their worker died
    wall_s: float
    executor: str

    @property
    def complete(self) -> bool:
        return self.found + self.computed == self.total

    def summary(self) -> str:
        return (
            f"{self.store}: {self.found + self.computed}/{self.total} runs stored "
            f"({self.found} found, {self.computed} computed, {self.failed} failed, "
            f"{self.retried} retried) in {self.wall_s:.1f} s on {self.executor}"
        )


def run_study(
    definition: StudyDefinition,
    store: str | os.PathLike,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress | None = None,
    numba_threads: int | None = 1,
    max_retries: int = MAX_RETRIES,
    retry_failed: bool = True,
    scheduler_timeout: float = SCHEDULER_TIMEOUT,
) -> StudyOutcome:
    """Run every (scenario, algorithm or planner, run index) of `definition` (build it with
    `StudyDefinition.build`) not yet in `store`.

    `workers` sizes the local process pool (default os.cpu_count()); `scheduler="tcp://host:port"`
    uses that Dask cluster instead. `progress(done, total, row)` is called after each stored run
    with the row's columns (without the result JSON). `numba_threads` is set in every worker
    (None: numba's default; results are the same either way). A run whose worker dies is
    retried up to `max_retries` times, then stored as "failed"; with `retry_failed`, runs stored
    as failed by an earlier call are tried again.

    Raises StudyError (store of another study, unreachable scheduler, bad input) or PluginError
    (unknown or broken algorithm, rejected options; or the same for a planner).
    """
    started = time.perf_counter()
    definition.validate_plugins()
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise StudyError(f"workers must be a positive integer, got {workers!r}")
    if max_retries < 0:
        raise StudyError(f"max_retries must be >= 0, got {max_retries}")

    with StudyStore.create_or_resume(store, definition) as db:
        recorded = db.study["runs"]
        if recorded > definition.runs:  # never shrink a store: complete what it records
            definition = dataclasses.replace(definition, runs=recorded)
        keys = definition.keys()
        stored = db.done(include_failed=not retry_failed)
        todo = [k for k in keys if k not in stored]
        found = len(keys) - len(todo)
        computed = retried = 0
        executor = "nothing to run"
        if todo:
            if scheduler:
                backend: Backend = DaskCluster(scheduler, scheduler_timeout)
            else:
                backend = LocalPool(workers or os.cpu_count() or 1)
            executor = backend.description
            try:
                computed, retried = _drive(
                    db, definition, todo, backend, found, progress, numba_threads, max_retries
                )
            finally:
                backend.close()
        return StudyOutcome(
            store=db.path,
            total=len(keys),
            found=found,
            computed=computed,
            failed=db.failed(),
            retried=retried,
            wall_s=time.perf_counter() - started,
            executor=executor,
        )


def _task(definition: StudyDefinition, key: RunKey, numba_threads) -> dict[str, Any]:
    """The plain data `run_task` needs for the run `key`."""
    task = {
        "kind": definition.kind(key.algorithm),
        "scenario": definition.scenario(key.scenario).to_dict(),
        "algorithm": key.algorithm,
        "seed": key.seed,
        "numba_threads": numba_threads,
    }
    if task["kind"] == "planner":
        return {**task, **definition.planners[key.algorithm]}  # options, budget, clearance
    return {
        **task,
        "options": definition.options[key.algorithm],
        "stop": definition.stop.to_dict(),
        "problem": definition.problems.get(key.scenario),
    }


def _drive(db, definition, todo, backend, found, progress, numba_threads, max_retries):
    """The one driver loop over any concurrent.futures executor; returns (computed, retried).

    Local pool: a worker that dies breaks every future of the pool, so each run in flight is
    lost. Those runs are then re-run one at a time ("isolated"); a crash in isolation is
    charged to the one run in flight, and a run charged more than `max_retries` times is
    stored as failed. Dask reschedules a dead worker's task itself and raises KilledWorker
    after its own `allowed-failures`; that run is stored as failed.
    """
    total = found + len(todo)
    queue: deque[RunKey] = deque(todo)
    suspects: deque[RunKey] = deque()
    crashes: Counter[RunKey] = Counter()
    attempts: Counter[RunKey] = Counter()
    in_flight: dict[Future, RunKey] = {}
    computed = 0
    retried = 0

    def submit(source: deque[RunKey]) -> bool:
        """Submit the next run of `source`; False (the run put back) if the pool broke since
        the last wait: a worker died while the driver was storing, and the pool refuses work."""
        key = source.popleft()
        try:
            future = backend.executor().submit(run_task, _task(definition, key, numba_threads))
        except BrokenProcessPool:
            source.appendleft(key)
            return False
        attempts[key] += 1
        in_flight[future] = key
        return True

    def store(key: RunKey, reply: dict[str, Any]) -> None:
        nonlocal computed
        row = row_from_reply(key, definition.kind(key.algorithm), reply, attempts[key])
        db.put(row)
        computed += 1
        if progress is not None:
            progress(found + computed, total, {k: v for k, v in row.items() if k != "result"})

    def settle(finished: Iterable[Future]) -> list[RunKey]:
        """Store the replies of `finished`; return the runs lost with their worker."""
        lost = []
        for fut in finished:
            key = in_flight.pop(fut)
            try:
                reply = fut.result()
            except (BrokenProcessPool, CancelledError):
                lost.append(key)
                continue
            except Exception as exc:  # e.g. Dask's KilledWorker: the cluster gave up on it
                reply = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
            store(key, reply)
        return lost

    while queue or suspects or in_flight:
        accepted = True
        if not suspects:
            while queue and (backend.capacity is None or len(in_flight) < backend.capacity):
                if not (accepted := submit(queue)):
                    break
        elif not in_flight:
            accepted = submit(suspects)
        if not (accepted or in_flight):  # broken with nothing in flight: only a restart helps
            backend.restart()
            continue
        lost = settle(wait(in_flight, return_when=FIRST_COMPLETED).done)
        if lost and backend.lose_all_on_crash:
            # The pool is broken: its other futures resolve promptly, with a result or broken.
            lost += settle(wait(in_flight, timeout=60).done)
            lost += in_flight.values()
            in_flight.clear()
            backend.restart()
        if len(lost) == 1:  # alone in flight: this run killed its worker
            key = lost[0]
            crashes[key] += 1
            if crashes[key] > max_retries:
                error = (
                    f"the worker process died while running it "
                    f"({crashes[key]} times in isolation, {attempts[key]} attempts)"
                )
                store(key, {"status": "failed", "error": error})
            else:
                retried += 1
                suspects.appendleft(key)
        else:
            retried += len(lost)
            suspects.extend(lost)
    return computed, retried


def print_progress(done: int, total: int, row: Mapping[str, Any]) -> None:
    """A plain progress line on stderr (the CLI draws its own bar)."""
    fit = row.get("fitness")
    if row["status"] != "ok":
        what = row["status"]
    elif isinstance(fit, float):
        what = f"{fit:.4f}"
    else:  # a planner run: no fitness
        reached = "reached" if row["reached"] and not row["collision"] else "did not reach"
        what = f"{reached} in {row['time_s']:.3f} s"
    line = f"[{done}/{total}] {row['scenario']} {row['algorithm']} run {row['run']}: {what}"
    print(printable(line), file=sys.stderr, flush=True)


def paper_scenarios() -> tuple[Path, ...]:
    """The shipped workspaces env1–env3 (package data if installed so, else the source tree)."""
    here = Path(__file__).resolve().parents[1]  # the navopt package
    for folder in (here / "scenarios", here.parent / "scenarios"):
        files = tuple(folder / f"env{i}.json" for i in (1, 2, 3))
        if all(f.is_file() for f in files):
            return files
    return tuple(Path("scenarios") / f"env{i}.json" for i in (1, 2, 3))


# Section 5 of the paper: population 50, p_c 0.8, p_m 0.02, η 0.9, 15 runs, all three algorithms
# with the same stop rule (best unchanged for 20 generations, at most 200 generations).
PAPER_OPTIONS: dict[str, dict[str, Any]] = {
    "ga": {"pop_size": 50, "crossover_rate": 0.8, "mutation_rate": 0.02},
    "sa": {"pop_size": 50, "cooling": 0.9},
    "hgsa": {"pop_size": 50, "crossover_rate": 0.8, "mutation_rate": 0.02, "cooling": 0.9},
}


def paper_study(runs: int = 15) -> StudyDefinition:
    """The paper's Table 1: env1-env3 × GA, SA, HGSA × `runs` runs, the paper's options and its
    stop rule; `run_study(paper_study(), "table1.db")`."""
    return StudyDefinition.build(
        paper_scenarios(), ("ga", "sa", "hgsa"), runs, options=PAPER_OPTIONS
    )
