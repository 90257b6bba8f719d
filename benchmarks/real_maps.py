"""Issue 10's evaluation: import maps of each kind, solve them with the guided model, and compare
the paths with the optimum at equal clearance.

    python benchmarks/real_maps.py                 # 10 pairs per map, about 2 minutes
    python benchmarks/real_maps.py --seeds 0,1,2,3,4   # five draws of maps and pairs
    python benchmarks/real_maps.py --pairs 3 --kinds maze,ros
    python benchmarks/real_maps.py --map Berlin_1_256.map   # a map of your own (--kinds too)

Map kinds (the files are written to a temporary directory and read back by navopt.importers):

- svg-parking: a 20 × 16 parking lot exported as SVG (cars as rounded rects, in groups with
  transforms; some bays empty), generated from the seed; every start is 0.02 from a car;
- svg-warehouse: a 90 × 87 warehouse of racks as SVG paths with relative commands;
- movingai: a 32 × 32 MovingAI grid with 10 % of the cells blocked at random (the layout of the
  MAPF benchmark's random-32-32-10 map, generated: no MovingAI map file with a stated licence
  was found to copy);
- ros: navigation2's map_circular (benchmarks/data, Apache-2.0): a circular arena with pillars,
  unknown space outside;
- ros-depot, ros-sandbox: navigation2's depot (a 30 × 15 m building with racks and pillars, walls
  one pixel thick, 4,288 edges once imported) and TurtleBot3's sandbox (benchmarks/data,
  Apache-2.0); not in the default kinds (a depot solve takes 1–22 s);
- maze: three staggered walls that force an S, as SVG.

`--map FILE` (repeatable) adds any map navopt imports, such as a MovingAI benchmark map
downloaded from movingai.com; its kind is the file's name, and its pairs are drawn from the seed
alone, in the same way.

Each seed draws its own generated maps and pairs (the ROS map is the same file). For each map,
start/goal pairs are drawn from the seed: uniform in the largest free region,
at least a third of its bounding box's diagonal apart. Each pair is imported with `import_map` (the
guided model, fitted settings) and solved once by `navopt.solve(..., "hgsa", seed=k)`. A pair
succeeds when the path reaches the goal collision-free; the length ratio is the result's
`length_ratio_same_clearance` (navopt.geometry.optimum.against_optimum), which is null where
against_optimum finds no
reference at the path's clearance; `length_ratio` (the optimum at clearance 0) is printed
beside it. The table prints per seed and map the success rate and the median and worst ratios
over the successful pairs, and with several seeds the same over all of them per map kind.
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import shapely

from navopt import solve
from navopt.algorithms.termination import StopRule
from navopt.importers import READERS, MapError, import_map
from navopt.importers.base import clean_polygons
from navopt.scenario import Scenario

DATA = Path(__file__).resolve().parent / "data"
# The order the pairs are drawn in: a kind's pairs do not depend on which kinds are run.
ORDER = ("svg-parking", "svg-warehouse", "movingai", "ros", "maze", "ros-depot", "ros-sandbox")
KINDS = ORDER[:5]  # run by default
HUG = {"svg-parking": 0.02}  # the lot's starts are 2 cm from a car, as in issue 10
SVG_HEAD = '<svg xmlns="http://www.w3.org/2000/svg" width="{w}cm" height="{h}cm" '
SVG_HEAD += 'viewBox="0 0 {w} {h}">\n'


def parking_lot(rng: np.random.Generator) -> str:
    """Two double rows of cars (1.8 × 4.2, rounded corners) along 5-unit aisles; a third of the
    bays are empty. Each car is a rect inside a translated group."""
    out = [SVG_HEAD.format(w=20, h=16)]
    for row_y in (0.6, 11.2):
        for bay in range(8):
            if rng.random() < 1 / 3:
                continue
            x = 1.0 + 2.3 * bay + rng.uniform(-0.15, 0.15)
            y = row_y + rng.uniform(-0.1, 0.1)
            out.append(
                f'<g transform="translate({x:.3f},{y:.3f})">'
                '<rect width="1.8" height="4.2" rx="0.35"/></g>\n'
            )
    out.append('<rect x="0" y="0" width="20" height="16" fill="none" stroke="none"/>\n</svg>\n')
    return "".join(out)


def warehouse(rng: np.random.Generator) -> str:
    """Eight columns of racks (2 wide) separated by 3-unit aisles, each column split by cross
    aisles at random heights; racks are relative-command paths."""
    out = [SVG_HEAD.format(w=90, h=87)]
    for column in range(8):
        x = 8.0 + 10.0 * column + rng.uniform(-1, 1)
        y = 6.0
        while y < 78:
            length = rng.uniform(12, 30)
            length = min(length, 81 - y)
            out.append(f'<path d="m {x:.2f},{y:.2f} h 2 v {length:.2f} h -2 z"/>\n')
            out.append(f'<path d="m {x + 5:.2f},{y:.2f} h 2 v {length:.2f} h -2 z"/>\n')
            y += length + rng.uniform(4, 6)
    return "".join(out) + "</svg>\n"


def maze(rng: np.random.Generator) -> str:
    """A 40 × 40 room with three walls that leave gaps at alternate ends: the route is an S."""
    out = [SVG_HEAD.format(w=40, h=40)]
    for k, y in enumerate((10.0, 20.0, 30.0)):
        x0 = 0.0 if k % 2 == 0 else 8.0
        out.append(f'<rect x="{x0}" y="{y}" width="32" height="1"/>\n')
    return "".join(out) + "</svg>\n"


def movingai(rng: np.random.Generator, size: int = 32, blocked: float = 0.1) -> str:
    cells = np.where(rng.random((size, size)) < blocked, "@", ".")
    rows = "\n".join("".join(row) for row in cells)
    return f"type octile\nheight {size}\nwidth {size}\nmap\n{rows}\n"


def maps(directory: Path, rng: np.random.Generator) -> dict[str, Path]:
    files = {
        "svg-parking": ("parking.svg", parking_lot(rng)),
        "svg-warehouse": ("warehouse.svg", warehouse(rng)),
        "movingai": ("random-32-32-10.map", movingai(rng)),
        "maze": ("maze.svg", maze(rng)),
    }
    out = {}
    for kind, (name, text) in files.items():
        (directory / name).write_text(text)
        out[kind] = directory / name
    out["ros"] = DATA / "map_circular.yaml"
    out["ros-depot"] = DATA / "depot.yaml"
    out["ros-sandbox"] = DATA / "tb3_sandbox.yaml"
    return out


def drawn(directory: Path, seed: int, kinds, count: int):
    """(kind, map file, `count` imported scenarios) for each of `kinds` in the draw of `seed`,
    the maps written to `directory`. Every kind up to the last one asked for is drawn, in ORDER,
    so a kind's pairs do not depend on which kinds are asked for."""
    rng = np.random.default_rng(seed)
    files = maps(directory, rng)
    for kind in ORDER[: max(map(ORDER.index, kinds)) + 1]:
        scenarios = pairs(files[kind], count, rng, HUG.get(kind))
        if kind in kinds:
            yield kind, files[kind], scenarios


def pairs(path: Path, count: int, rng: np.random.Generator, hug: float | None) -> list[dict]:
    """`count` imported scenarios with seeded start/goal pairs (free, reachable, far apart);
    with `hug`, the start is moved to that distance from the obstacle nearest to it."""
    shapes = READERS[path.suffix.lower()](path, None)
    blocked = shapely.union_all(clean_polygons(shapes.shapes, shapes.bounds, path))
    free = largest_free(shapes.bounds, blocked)
    xmin, ymin, xmax, ymax = free.bounds
    found, tries = [], 0
    while len(found) < count:
        tries += 1
        if tries > 200 * count:
            raise RuntimeError(f"{path}: found only {len(found)} usable pairs")
        a, b = rng.uniform((xmin, ymin), (xmax, ymax), size=(2, 2))
        if math.dist(a, b) < math.hypot(xmax - xmin, ymax - ymin) / 3:
            continue
        if hug is not None:
            a = _hugging(blocked, a, hug)
        if not (free.contains(shapely.points(a)) and free.contains(shapely.points(b))):
            continue
        try:
            found.append(import_map(path, tuple(a), tuple(b), name=f"{path.stem}-{len(found)}"))
        except MapError:  # unreachable, or outside the bounds
            continue
    return found


def _hugging(blocked, point: np.ndarray, gap: float) -> np.ndarray:
    """The point `gap` from the obstacle nearest to `point`, on the line towards it."""
    near = np.asarray(shapely.shortest_line(blocked, shapely.points(point)).coords[0])
    away = point - near
    return near + gap * away / max(np.hypot(*away), 1e-300)


def largest_free(bounds, blocked):
    """The largest component of the free region (a ROS map's arena, not the unknown space round
    it), prepared."""
    free = max(shapely.get_parts(shapely.box(*bounds).difference(blocked)), key=_area)
    shapely.prepare(free)
    return free


def _area(geometry) -> float:
    return geometry.area


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=10)
    parser.add_argument("--seeds", default="0", help="comma-separated seeds, one draw each")
    kinds_help = f"of {','.join(ORDER)} (default: {','.join(KINDS)}; none with --map)"
    parser.add_argument("--kinds", help=kinds_help)
    parser.add_argument("--max-evals", type=int, default=None, help="budget per solve")
    parser.add_argument("--map", type=Path, action="append", default=[], help="a map file too")
    args = parser.parse_args()
    kinds = args.kinds.split(",") if args.kinds is not None else ([] if args.map else list(KINDS))
    rows = [run_seed(int(seed), kinds, args) for seed in args.seeds.split(",")]
    rows = [row for per_seed in rows for row in per_seed]
    print()
    header = (
        "seed",
        "map kind",
        "file",
        "pairs",
        "reached collision-free",
        "ratio at equal clearance: median, worst (of how many)",
        "ratio at clearance 0: median, worst",
        "median solve s",
    )
    print("| " + " | ".join(header) + " |")
    print("| --- " * len(header) + "|")
    if "," in args.seeds:  # several seeds: add the pooled rows
        for kind in dict.fromkeys(row[1] for row in rows):
            same = [row for row in rows if row[1] == kind]
            pooled = [sum((row[k] for row in same), []) for k in (5, 6, 7)]
            rows.append(
                ("all", kind, "", sum(row[3] for row in same), sum(row[4] for row in same))
                + tuple(pooled)
            )
    for seed, kind, name, n, reached, ratios, flat, times in rows:
        print(
            f"| {seed} | {kind} | {name} | {n} | {reached}/{n} ({100 * reached / n:.0f} %) "
            f"| {_spread(ratios)} ({len(ratios)}) | {_spread(flat)} "
            f"| {statistics.median(times):.1f} |"
        )


def run_seed(seed: int, kinds: list[str], args) -> list[tuple]:
    """Draw the maps and pairs of `seed`, solve each pair, and return a table row per map kind."""
    with tempfile.TemporaryDirectory() as tmp:
        draws = list(drawn(Path(tmp), seed, kinds, args.pairs)) if kinds else []
        for path in args.map:  # each one's pairs from the seed alone
            rng = np.random.default_rng(seed)
            draws.append((path.name, path, pairs(path, args.pairs, rng, None)))
        return [solved(seed, kind, file, scenarios, args) for kind, file, scenarios in draws]


def solved(seed: int, kind: str, file: Path, scenarios: list[dict], args) -> tuple:
    """Solve each of a map's scenarios; its table row."""
    ratios, flat, times, reached = [], [], [], 0
    for k, data in enumerate(scenarios):
        spec = Scenario.from_dict(data, source=f"{kind}[{k}]")
        began = time.perf_counter()
        result = solve(spec, "hgsa", seed=k, stop=StopRule(max_evals=args.max_evals))
        times.append(time.perf_counter() - began)
        nodes = "×".join(
            map(str, spec.precomputed.distance.shape[::-1])
        )  # refined where doors close
        ok = result.reached and not result.collision
        ratio = result.reference.get("length_ratio_same_clearance") if ok else None
        reached += ok
        if ratio is not None:
            ratios.append(ratio)
        if ok and result.reference.get("length_ratio") is not None:
            flat.append(result.reference["length_ratio"])
        print(
            f"seed {seed} {kind:14s} pair {k:2d}: {'ok  ' if ok else 'FAIL'} "
            f"ratio {ratio if ratio is None else f'{ratio:.3f}'}  "
            f"{len(spec.obstacles)} obstacles, {spec.edges.count} edges, "
            f"max_steps {spec.max_steps}, guide {nodes} nodes, {times[-1]:.1f} s",
            flush=True,
        )
    return (seed, kind, file.name, len(scenarios), reached, ratios, flat, times)


def _spread(values: list[float]) -> str:
    return f"{statistics.median(values):.3f}, {max(values):.3f}" if values else "n/a"


if __name__ == "__main__":
    main()
