"""Reproduce Table 1 of Zou & Zhu: env1–env3 × GA, SA, HGSA, 15 runs each (135 runs) with the
paper's settings (population 50, p_c 0.8, p_m 0.02, η 0.9), on the default executor (a local
process pool of os.cpu_count() workers), then print the wall time and the table.

    python benchmarks/table1.py                      # store and report in a temporary folder
    python benchmarks/table1.py --out table1         # keep table1/study.db and the report
    python benchmarks/table1.py --compare-threads    # also run with numba's default threads

`--compare-threads` runs the study twice into fresh stores, once with one numba thread per
worker (navopt's default) and once with numba's default thread count per worker, prints both
wall times and checks the two stores hold the same results.

The same study from the command line:  navopt study --paper --store study.db --out report
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from navopt.report import write_report
from navopt.study import load_rows, paper_study, run_study


def _progress(done: int, total: int, row) -> None:
    if done % 15 == 0 or done == total:
        print(f"  {done}/{total} runs stored", file=sys.stderr, flush=True)


def run(folder: Path, numba_threads: int | None, workers: int | None) -> tuple[float, Path]:
    store = folder / "study.db"
    started = time.perf_counter()
    outcome = run_study(
        paper_study(), store, workers=workers, numba_threads=numba_threads, progress=_progress
    )
    wall = time.perf_counter() - started
    print(outcome.summary(), file=sys.stderr)
    return wall, store


def _results(store: Path) -> dict:
    out = {}
    for r in load_rows(store, with_result=True):
        result = dict(r["result"])
        result.pop("time_s")
        out[(r["scenario"], r["algorithm"], r["run"])] = json.dumps(result, sort_keys=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="folder for study.db and the report")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--compare-threads", action="store_true")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        folder = args.out or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        workers = args.workers or os.cpu_count()
        print(
            f"Table 1: 135 runs on a local process pool of {workers} workers, 1 numba thread each",
            file=sys.stderr,
        )
        wall, store = run(folder, 1, args.workers)
        report = write_report(store, folder / "report")
        print(f"wall time: {wall:.1f} s for 135 runs ({workers} workers, 1 numba thread each)")
        if args.compare_threads:
            other = folder / "numba-default-threads"
            other.mkdir(exist_ok=True)
            print("again with numba's default thread count per worker", file=sys.stderr)
            wall_default, store_default = run(other, None, args.workers)
            same = _results(store) == _results(store_default)
            print(
                f"wall time: {wall_default:.1f} s with numba's default threads per worker; "
                f"results identical: {same}"
            )
            if not same:
                raise SystemExit("results differ between numba thread counts")
        print()
        print((report.files["table.md"]).read_text())
        if args.out:
            print(f"report: {report.out_dir}")


if __name__ == "__main__":
    main()
