"""How long the command line takes before it does any work: what a user waits for `--help`, for
the refusal of a mistyped file name, and for the smallest real command, beside the Python
interpreter's own start.

    python benchmarks/startup.py [--runs 7]

Each command runs in a new process, --runs times, interleaved; printed: the median and the
fastest wall time, in seconds. `navopt go` on env2 is bound to a field tuned in a scratch folder
first (`navopt tune`, seed 0, 150 evaluations), and its first query's `time_s` is printed too.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENV2 = str(ROOT / "scenarios" / "env2.json")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args()
    navopt = shutil.which("navopt") or sys.exit("navopt is not on PATH: pip install -e . first")
    scratch = Path(tempfile.mkdtemp(prefix="navopt-startup-"))
    tuned = scratch / "env2.tuned.json"
    subprocess.run([navopt, "tune", ENV2, "--out", str(tuned), "--max-evals", "150", "--queries",
                    "3", "--heldout", "2"], check=True, capture_output=True)  # fmt: skip
    go = [navopt, "go", str(tuned), "--scenario", ENV2, "--start", "30,2", "--goal", "3,20"]
    commands = {
        "python -c pass": [sys.executable, "-c", "pass"],
        "navopt --help": [navopt, "--help"],
        "navopt solve missing.json": [navopt, "solve", str(scratch / "missing.json")],
        "navopt validate env2.json": [navopt, "validate", ENV2],
        "navopt go env2 (one query)": [*go, "--json"],
    }
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    walls: dict[str, list[float]] = {name: [] for name in commands}
    first_query: list[float] = []
    for _ in range(args.runs):
        for name, command in commands.items():
            started = time.perf_counter()
            done = subprocess.run(command, capture_output=True, text=True)
            walls[name].append(time.perf_counter() - started)
            if command[1:2] == ["go"]:
                first_query.append(json.loads(done.stdout)["time_s"])
    for name, values in walls.items():
        print(f"  {name:>28}  {statistics.median(values):.2f} s  (fastest {min(values):.2f})")
    print(f"  go's first query, time_s: {1000 * statistics.median(first_query):.1f} ms")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
