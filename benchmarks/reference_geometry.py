"""The reference's GEOS work (navopt.geometry.optimum) beside the plain GEOS call it replaces, on
each scenario's obstacles: the union, the buffer at a clearance, and the arrival disc's cut.

    python benchmarks/reference_geometry.py --scenario wh.json --scenario willow.json \
        [--star 12000] [--clearances 0.0144,0.05,0.1] [--rounds 3]

Per scenario: `shapely.union_all` of the obstacles against `optimum._union` (valid obstacles
that do not touch are their own union); per clearance c, ``shapely.buffer` of that union by
c·INFLATION against `optimum.grown` (groups within 2c of each other buffered alone, a wall with
pockets as its shell grown and its holes shrunk), and the arrival disc's cut of the buffered
obstacles, `union(difference(blocked, disc), obstacles)` against `optimum._opened` (only the
parts the disc meets). CPU seconds, the best of --rounds; each pair is checked to give the same
region (symmetric difference below 1e-9 of its area). Each buffer row also gives
`optimum.buffer_pairs`, what navopt.limits.BUFFER_PAIRS bounds: where it is over the limit,
the reference is not computed, and only GEOS's time is shown. `--star N` adds a star of N
spikes between radii 20 and 25 in a 100 × 100 room (benchmarks/hostile_inputs.py's shape, whose
buffer grows with the square of N).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import shapely

from navopt.geometry import optimum
from navopt.scenario import Scenario


def best(rounds: int, call, *args) -> tuple[float, object]:
    """The least CPU time of `rounds` calls, and the last call's result."""
    spent = []
    for _ in range(rounds):
        begun = time.process_time()
        result = call(*args)
        spent.append(time.process_time() - begun)
    return min(spent), result


def union_again(obstacles_wkb):
    optimum._union.cache_clear()
    return optimum._union(obstacles_wkb)


def plain_buffer(obstacles, distance):
    return shapely.buffer(obstacles, distance, quad_segs=optimum.QUAD_SEGS)


def plain_cut(blocked, disc, obstacles):
    return shapely.union(shapely.difference(blocked, disc), obstacles)


def star(spikes: int) -> Scenario:
    angles = np.linspace(0, 2 * np.pi, 2 * spikes, endpoint=False)
    radii = np.where(np.arange(2 * spikes) % 2, 20.0, 25.0)
    ring = np.column_stack([50 + radii * np.cos(angles), 50 + radii * np.sin(angles)])
    spec = {"name": f"star{spikes}", "bounds": [0, 0, 100, 100], "start": [1, 1]}
    return Scenario.from_dict({**spec, "goal": [99, 99], "obstacles": [ring.tolist()]})


def row(name: str, what: str, plain: tuple, fast: tuple | None, extra: str = "") -> None:
    if fast is None:
        print(f"{name:>12}  {what:<16} GEOS {plain[0]:7.3f}  navopt skipped  {extra}")
        return
    equal = shapely.symmetric_difference(plain[1], fast[1]).area <= 1e-9 * max(
        plain[1].area, 1e-300
    )
    times = f"GEOS {plain[0]:7.3f}  navopt {fast[0]:7.3f}"
    print(f"{name:>12}  {what:<16} {times}  same {equal}  {extra}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, action="append", default=[])
    parser.add_argument("--star", type=int, action="append", default=[], help="spikes")
    parser.add_argument("--clearances", default="0.0144,0.05,0.1")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    k = args.rounds
    print(f"load average at start: {os.getloadavg()[0]:.2f}; CPU s, best of {k}")
    for s in [*map(Scenario.load, args.scenario), *map(star, args.star)]:
        _, wkb = optimum._for_disc(s)
        fast = best(k, union_again, wkb)
        row(s.name, "union", best(k, shapely.union_all, shapely.from_wkb(list(wkb))), fast)
        union = fast[1]
        disc = shapely.buffer(shapely.Point(s.goal), s.tolerance * optimum.INFLATION,
                              quad_segs=optimum.QUAD_SEGS)  # fmt: skip
        for c in map(float, args.clearances.split(",")):
            r = c * optimum.INFLATION
            pairs = optimum.buffer_pairs(union, r)
            within = pairs <= optimum.limits.BUFFER_PAIRS.get(SystemExit)  # as grown decides
            grown = best(k, optimum.grown, union, r) if within else None
            row(s.name, f"buffer {c:g}", best(k, plain_buffer, union, r), grown,
                f"pairs {pairs:,}")  # fmt: skip
            if grown is None:
                continue
            row(s.name, f"arrival cut {c:g}", best(k, plain_cut, grown[1], disc, union),
                best(k, optimum._opened, grown[1], union, disc))  # fmt: skip
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
