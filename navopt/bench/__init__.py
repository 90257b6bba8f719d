"""Benchmark suites and `navopt bench` (issue 20 §3): named, versioned sets of problem instances
shipped in the package, run through the study machinery (navopt.study) and analysed as anytime
runs (navopt.anytime_report). Contracts: docs/bench.md.

    suite = load_suite("traps")
    outcome = run_bench(suite, ["random", "hgsa"], runs=5, budget=1000, store="b.db")
    write_bench_report("b.db", "bench/")
"""

from navopt.bench.run import bench_definition, bench_stop, run_bench, write_bench_report
from navopt.bench.suite import BenchError, Instance, Suite, load_suite, shipped, write_suite

__all__ = [
    "BenchError",
    "Instance",
    "Suite",
    "bench_definition",
    "bench_stop",
    "load_suite",
    "run_bench",
    "shipped",
    "write_bench_report",
    "write_suite",
]
