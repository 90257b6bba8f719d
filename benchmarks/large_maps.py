"""Throughput on a large map: the generated 256 × 256 city (benchmarks/city.py, > 4,000 edges)
beside scenarios/env2.json (56 edges), in the same run, and the wall time of one HGSA solve on
the city.

    python benchmarks/large_maps.py [--city SCENARIO.json] [--quick] [--threads N] [--seed S]
                                    [--no-solve]

Without --city the city is generated (benchmarks/city.py, --seed) and imported in-process; with
it, a scenario written by `navopt import` is loaded instead (see benchmarks/README.md).

Prints, for each map: its size (edges, obstacles, holes, the spatial index's cells), then
navigations/s (`navopt.navigate_batch`), metric passes/s (`navopt.measure_batch` on those paths)
and evaluations/s (`navopt.evaluate`: navigation + metrics + fitness) at population 50, with
the mean steps a path takes; each map with its own model (env2: the paper's, the city: the
guided one its importer switches on). Then one HGSA solve on the city, `navopt.solve(city,
"hgsa", seed=S)` in its two parts, each timed: the optimisation (navopt.solver.optimise), then
the comparison of the best path with the reference optima (navopt.geometry.optimum.against_optimum).
Timing as in benchmarks/throughput.py: best of several rounds after a warm-up.

    python benchmarks/large_maps.py --table [--maps DIR] [--max-evals N] [--only NAME ...]
                                    [--timeout S] [--no-reference]

The size-to-time table of docs/import.md instead: for each map, in a process of its own (so
that its peak resident memory is its own, from os.wait4), the outline's edges and the times of
`navopt import` (navopt.importers.import_map), the guided model's guide (guide_of), the first
evaluation (the numba kernels loaded from their cache, or compiled), an HGSA run of N
evaluations (`navopt solve --algo hgsa --max-evals N` without its report: optimise) and the
comparison with the reference optima that `navopt solve` adds (against_optimum). The maps:
the city tiled 1, 2, 4, 8 and 16 times along each side (256² to 4096²), random maps with 30 %
of their cells blocked (256², 512², 1024²), and the real maps of docs/import.md found in --maps
(MAP_FILES; not shipped: third-party files, fetched as docs/import.md says), with willow4000:
willow.yaml laid in a 4000 × 4000 canvas of 0.05 m cells the way gmapping writes a map by
default (`gmapping_canvas`). CPU seconds are
user + system of that process; wall seconds in brackets.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

import navopt
from navopt.algorithms.termination import StopRule
from navopt.evaluation.metrics import measure_batch
from navopt.geometry.optimum import against_optimum
from navopt.importers import import_map
from navopt.solver import optimise

sys.path.insert(0, str(Path(__file__).resolve().parent))
from throughput import ENV2, draw_params, fmt_rate, load, rate  # noqa: E402


def describe(sc: navopt.Scenario) -> str:
    holes = sum(len(p.interiors) for p in sc.obstacles)
    per_obstacle = np.diff(sc.edges.offsets)
    index = getattr(sc, "edge_grid", None)  # absent before the index (see README)
    cells = f"{index.dims[0]}×{index.dims[1]} cells of {index.cell:.3g}" if index else "none"
    return (
        f"{sc.name}: {sc.edges.count:,} edges (largest obstacle {per_obstacle.max()}), "
        f"{len(sc.obstacles)} obstacles, {holes} holes, model {sc.model}, "
        f"max_steps {sc.max_steps}, index {cells}"
    )


def throughput(sc: navopt.Scenario, X: np.ndarray, min_time: float, rounds: int) -> dict:
    batch = navopt.navigate_batch(sc, X)
    return {
        "navigate": rate(lambda: navopt.navigate_batch(sc, X), len(X), min_time, rounds),
        "measure": rate(lambda: measure_batch(sc, batch), len(X), min_time, rounds),
        "evaluate": rate(lambda: navopt.evaluate(sc, X), len(X), min_time, rounds),
        "steps": float(batch.steps.mean()),
        "reached": float(batch.reached.mean()),
    }


# -- the size-to-time table (--table) -----------------------------------------------------------

NOISE = 0.3  # share of blocked cells in a random map
# Real maps read from --maps when there (docs/import.md says where each comes from): start and
# goal in the importer's frame, two free cells of the largest free region near opposite corners.
MAP_FILES = {
    "Paris_1_256.map": ((2.5, -2.5), (248.5, -253.5)),
    "den520d.map": ((17.5, -74.5), (238.5, -213.5)),
    "warehouse-20-40-10-2-1.map": ((3.5, -3.5), (317.5, -119.5)),
    "willow.yaml": ((10.15, 56.55), (35.15, 3.25)),
    "willow6.yaml": ((10.1417, 56.5583), (35.1583, 3.24167)),
}
# gmapping's default map: 4000 × 4000 cells of 0.05 m (x and y from -100 to 100 m), unknown
# but where the robot mapped; the row of that name lays willow.yaml in the middle of one.
CANVAS, CANVAS_RESOLUTION = 4000, 0.05
MAP_FILES["willow4000.yaml"] = MAP_FILES["willow.yaml"]
DERIVED = {"willow4000.yaml": "willow.yaml"}
TILINGS = (1, 2, 4, 8, 16)  # the city tiled k × k
NOISE_SIDES = (256, 512, 1024)


def table_maps(maps: Path | None) -> list[str]:
    names = [f"city{256 * k}" for k in TILINGS] + [f"noise{n}" for n in NOISE_SIDES]
    found = [f for f in MAP_FILES if maps is not None and (maps / DERIVED.get(f, f)).is_file()]
    return names + found


def make_map(name: str, maps: Path | None, tmp: Path):
    """The map file of a table row, written into `tmp` if generated, with its start and goal."""
    if name in DERIVED:
        return gmapping_canvas(maps / DERIVED[name], tmp / name), *MAP_FILES[name]
    if name in MAP_FILES:
        return maps / name, *MAP_FILES[name]
    import city  # noqa: PLC0415 (beside this file; see README)

    if name.startswith("city"):
        k = int(name[4:]) // city.SIZE
        blocked = np.tile(city.city_grid(0), (k, k))
        start, (gx, gy) = city.crossing(*city.ROUTE[0]), city.crossing(*city.ROUTE[1])
        goal = (gx + (k - 1) * city.SIZE, gy - (k - 1) * city.SIZE)  # in the last tile
    else:
        side = int(name[5:])
        blocked = np.random.default_rng(0).random((side, side)) < NOISE
        blocked[:3, :3] = blocked[-3:, -3:] = False
        start, goal = (0.5, -0.5), (side - 0.5, -(side - 0.5))
    path = tmp / f"{name}.map"
    city.write_map(path, blocked)
    return path, start, goal


def gmapping_canvas(source: Path, out: Path) -> Path:
    """The ROS map `source` as gmapping writes a map by default: resampled to CANVAS_RESOLUTION
    a cell (nearest pixel) and laid in the middle of a CANVAS × CANVAS image of unknown cells
    (205), its origin moved so that every point keeps its coordinates; `out` is the YAML."""
    import yaml  # noqa: PLC0415
    from PIL import Image  # noqa: PLC0415

    meta = yaml.safe_load(source.read_text())
    with Image.open(source.parent / meta["image"]) as img:
        scale = meta["resolution"] / CANVAS_RESOLUTION
        width, height = round(img.width * scale), round(img.height * scale)
        mapped = img.convert("L").resize((width, height), Image.Resampling.NEAREST)
    canvas = Image.new("L", (CANVAS, CANVAS), 205)
    left, top = (CANVAS - width) // 2, (CANVAS - height) // 2
    canvas.paste(mapped, (left, top))
    canvas.save(out.with_suffix(".png"))
    x0, y0 = meta["origin"][:2]
    origin = [x0 - left * CANVAS_RESOLUTION, y0 - (CANVAS - top - height) * CANVAS_RESOLUTION, 0.0]
    keys = ("negate", "occupied_thresh", "free_thresh")
    meta = {"image": out.with_suffix(".png").name, "resolution": CANVAS_RESOLUTION,
            "origin": origin, **{k: meta[k] for k in keys if k in meta}}  # fmt: skip
    out.write_text(yaml.safe_dump(meta))
    return out


def grid_size(path: Path) -> tuple[int, int]:
    """(width, height) in cells of a MovingAI map or a ROS map's image."""
    if path.suffix == ".map":
        header = dict(line.split() for line in path.read_text().splitlines()[1:3])
        return int(header["width"]), int(header["height"])
    import yaml  # noqa: PLC0415
    from PIL import Image  # noqa: PLC0415

    image = yaml.safe_load(path.read_text())["image"]
    with Image.open(path.parent / image) as img:
        return img.size


def one_row(name: str, maps: Path | None, max_evals: int, reference: bool) -> None:
    """Measure one map and print its row as JSON lines, one more key after each stage, so that
    a run stopped by the timeout still tells what it finished."""
    row: dict = {"map": name}

    def stage(key, work):
        wall, cpu = time.perf_counter(), time.process_time()
        out = work()
        row[key] = [time.process_time() - cpu, time.perf_counter() - wall]
        print(json.dumps(row), flush=True)
        return out

    with tempfile.TemporaryDirectory() as tmp:
        path, start, goal = make_map(name, maps, Path(tmp))
        row["cells"] = "{} × {}".format(*grid_size(path))
        data = stage("import", lambda: import_map(path, start, goal))
    sc = navopt.Scenario.from_dict(data)
    row.update(edges=sc.edges.count, bounds=list(sc.bounds))
    stage("guide", lambda: sc.precomputed)
    X = draw_params(sc, 1, 0)
    stage("first", lambda: navopt.evaluate(sc, X))
    run = stage("optimise", lambda: optimise(sc, "hgsa", seed=0, stop=StopRule(max_evals)))
    _, final = run.final()
    best = int(np.argmin(final.fitness))
    path = final.path(best)
    row["reached"] = bool(path.reached and not final.collision[best])
    print(json.dumps(row), flush=True)
    if reference:
        d_min = final.metrics_of(best)["d_min"]
        stage("reference", lambda: against_optimum(sc, path.points, d_min, arrived=row["reached"]))


STAGES = ("import", "guide", "first", "optimise", "reference")


class _Child(subprocess.Popen):
    """A Popen that keeps the resource usage of its wait (os.wait4): the child's own peak RSS."""

    rusage = None

    def _try_wait(self, wait_flags):
        pid, status, self.rusage = os.wait4(self.pid, wait_flags)
        return pid, status


def measured(name: str, args) -> dict:
    """One map's row, measured in a child process (killed past --timeout), with its peak RSS."""
    command = [sys.executable, __file__, "--row", name, "--max-evals", str(args.max_evals)]
    command += ["--maps", str(args.maps)] if args.maps else []
    command += [] if args.reference else ["--no-reference"]
    child = _Child(command, stdout=subprocess.PIPE, text=True)
    try:
        out, _ = child.communicate(timeout=args.timeout)
    except subprocess.TimeoutExpired:
        child.kill()
        out, _ = child.communicate()
    lines = out.splitlines()
    row = json.loads(lines[-1]) if lines else {"map": name}
    row["failed"] = child.returncode != 0
    row["peak_mb"] = child.rusage.ru_maxrss / 1024 if child.rusage else float("nan")
    return row


def print_table(args) -> int:
    print(
        f"numba {numba.__version__}, {numba.get_num_threads()} threads, HGSA with --max-evals "
        f"{args.max_evals}, timeout {args.timeout:g} s a map; load average at start: {load()}"
    )
    print("CPU s (wall s) of each stage; 'stopped' where the timeout or an error ended it")
    print()
    print(
        "| map | cells | edges | import s | guide s | first evaluation s | solve s "
        "| reference s | peak MB | reached |"
    )
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    for name in args.only or table_maps(args.maps):
        row = measured(name, args)
        missing = [k for k in STAGES if k not in row and (k != "reference" or args.reference)]
        cells = [
            f"{row[k][0]:.1f} ({row[k][1]:.0f})"
            if k in row
            else ("stopped" if missing and k == missing[0] and row["failed"] else "—")
            for k in STAGES
        ]
        edges = f"{row['edges']:,}" if "edges" in row else "—"
        print(
            f"| {name} | {row.get('cells', '—')} | {edges} | {' | '.join(cells)} "
            f"| {row['peak_mb']:.0f} | {row.get('reached', '—')} |",
            flush=True,
        )
    print()
    print(f"load average at end: {load()}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer and shorter timing rounds")
    parser.add_argument("--threads", type=int, default=None, help="numba threads (set_num_threads)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the city and the draws")
    parser.add_argument("--no-solve", action="store_true", help="skip the timed HGSA solve")
    parser.add_argument("--city", type=Path, help="the city as an imported scenario file")
    parser.add_argument("--table", action="store_true", help="the size-to-time table instead")
    parser.add_argument("--maps", type=Path, help="folder of the real maps (MAP_FILES) for --table")
    parser.add_argument("--max-evals", type=int, default=50, help="HGSA's budget in --table")
    parser.add_argument("--only", nargs="+", help="these rows of --table only")
    parser.add_argument(
        "--timeout", type=float, default=900.0, help="seconds a --table row may take"
    )
    parser.add_argument(
        "--no-reference",
        dest="reference",
        action="store_false",
        help="skip the comparison with the reference optima in --table",
    )
    parser.add_argument("--row", help=argparse.SUPPRESS)  # one --table row, in its own process
    args = parser.parse_args(argv)
    if args.threads is not None:
        numba.set_num_threads(args.threads)
    if args.row:
        one_row(args.row, args.maps, args.max_evals, args.reference)
        return 0
    if args.table:
        unknown = [n for n in args.only or () if n not in table_maps(args.maps)]
        if unknown:
            parser.error(f"--only: no such row {unknown[0]!r} (known: {table_maps(args.maps)})")
        return print_table(args)
    min_time = 0.5 if args.quick else 2.0
    rounds = 5 if args.quick else 10

    t0 = time.perf_counter()
    if args.city:
        town = navopt.Scenario.load(args.city)
    else:
        import city  # imports navopt.importers, which older checkouts lack (see README)

        town = city.city_scenario(args.seed)
    imported = time.perf_counter() - t0
    env2 = navopt.Scenario.load(ENV2)
    print("navopt on a large map")
    print(
        f"  numba {numba.__version__}, {numba.get_num_threads()} threads; "
        f"load average at start: {load()}"
    )
    print(f"  {describe(env2)}")
    print(f"  {describe(town)}")
    print(f"  (city {'loaded' if args.city else 'generated and imported'} in {imported:.1f} s)")
    print(f"  population of 50, parameters uniform in each scenario's bounds, seed {args.seed}")
    print()
    rows = {}
    for sc in (env2, town):
        X = draw_params(sc, 50, args.seed)
        navopt.evaluate(sc, X)  # compile or load the cache before timing
        rows[sc.name] = throughput(sc, X, min_time, rounds)
    print(
        f"  {'workspace':<12}{'edges':>8}{'navigations/s':>15}{'metrics/s':>12}"
        f"{'evaluations/s':>15}{'steps/path':>12}{'reached':>9}"
    )
    for sc in (env2, town):
        r = rows[sc.name]
        print(
            f"  {sc.name:<12}{sc.edges.count:>8,}{fmt_rate(r['navigate']):>15}"
            f"{fmt_rate(r['measure']):>12}{fmt_rate(r['evaluate']):>15}"
            f"{r['steps']:>12.0f}{r['reached']:>9.0%}"
        )
    print()
    if not args.no_solve:
        # navopt.solve = this optimisation + navopt.geometry.optimum.against_optimum of the best
        # path, timed
        # apart: the references are cached per scenario and clearance.
        print(f'One HGSA solve: navopt.solver.optimise(city, "hgsa", seed={args.seed})')
        t0 = time.perf_counter()
        run = optimise(town, "hgsa", seed=args.seed)
        _, final = run.final()
        wall = time.perf_counter() - t0
        ok = final.paths.reached & ~final.collision
        best = int(np.argmin(final.fitness))
        print(
            f"  {wall:.1f} s ({run.evaluations:,} evaluations, {run.termination.generations} "
            f"generations, stop: {run.termination.reason}); the optimum found: fitness "
            f"{final.fitness[best]:.1f}, reached collision-free {bool(ok[best])}, length "
            f"{final.metrics['length'][best]:.1f}, d_min {final.metrics['d_min'][best]:.3g}"
        )
        print(f"  ({town.description})")
        usable = np.where(final.collision | ~final.paths.reached, np.inf, final.fitness)
        pick = int(np.argmin(usable if np.isfinite(usable).any() else final.fitness))
        path, metrics = final.path(pick), final.metrics_of(pick)
        t0 = time.perf_counter()
        ref = against_optimum(
            town, path.points, metrics["d_min"], arrived=path.reached and not path.collision
        )
        lengths = f"optimum {ref['optimal_length']:.1f} at clearance 0"
        if ref["reference_clearance"] is not None:
            lengths += (
                f", {ref['optimal_length_same_clearance']:.1f} at the path's clearance "
                f"{ref['reference_clearance']:.3g}"
            )
        print(
            f"  compare, the rest of navopt.solve (navopt.geometry.optimum): "
            f"{time.perf_counter() - t0:.1f} s; {lengths}"
        )
    print(f"  load average at end: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
