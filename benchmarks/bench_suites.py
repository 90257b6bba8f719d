"""Write the shipped benchmark suites (navopt/bench/suites, docs/bench.md) from their sources.

    python benchmarks/bench_suites.py            # every suite, as version 1

Run once per new version: a published version's files never change (loading one checks each
instance against its recorded hash). The imported maps' start/goal pairs and the map-level
queries are drawn from fixed seeds, so the script writes the same files again.
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import real_maps  # noqa: E402

from navopt.bench import write_suite  # noqa: E402
from navopt.files import write_json  # noqa: E402
from navopt.scenario import Scenario  # noqa: E402
from navopt.tuning import draw_split  # noqa: E402

SUITES = ROOT / "navopt" / "bench" / "suites"
DATA, MAPS = ROOT / "benchmarks" / "data", ROOT / "tests" / "data" / "maps"
SEED = 20


def copied(suite: str, names) -> list[dict]:
    (SUITES / suite).mkdir(parents=True, exist_ok=True)
    for name in names:
        shutil.copy(ROOT / "scenarios" / f"{name}.json", SUITES / suite / f"{name}.json")
    return [{"name": n, "kind": "scenario", "scenario": f"{suite}/{n}.json"} for n in names]


def imported(sources: dict[str, Path]) -> list[dict]:
    """One seeded start/goal pair per map (benchmarks/real_maps.py's draw), imported."""
    (SUITES / "maps").mkdir(parents=True, exist_ok=True)
    entries = []
    for k, (name, path) in enumerate(sources.items()):
        rng = np.random.default_rng([SEED, k])
        (data,) = real_maps.pairs(path, 1, rng, real_maps.HUG.get(name))
        write_json(SUITES / "maps" / f"{name}.json", {**data, "name": name})
        entries.append({"name": name, "kind": "scenario", "scenario": f"maps/{name}.json"})
    return entries


def tuning(sources: dict[str, Path], n: int) -> list[dict]:
    """A map (imported with a seeded pair) and `n` training and `n` held-out seeded queries."""
    (SUITES / "map-tuning").mkdir(parents=True, exist_ok=True)
    entries = []
    for k, (name, path) in enumerate(sources.items()):
        (data,) = real_maps.pairs(path, 1, np.random.default_rng([SEED, 100 + k]), None)
        write_json(SUITES / "map-tuning" / f"{name}.json", {**data, "name": name})
        scenario = Scenario.from_dict({**data, "name": name}, source=name)
        train, heldout = draw_split(scenario, n, n, SEED)
        queries = {"training": train.tolist(), "heldout": heldout.tolist()}
        (SUITES / "map-tuning" / f"{name}_queries.json").write_text(json.dumps(queries) + "\n")
        entries.append(
            {
                "name": name,
                "kind": "map-tuning",
                "scenario": f"map-tuning/{name}.json",
                "queries": f"map-tuning/{name}_queries.json",
            }
        )
    return entries


def main() -> None:
    write_suite(
        SUITES / "paper-v1.json",
        "The paper's workspaces env1-env3 (Zou & Zhu, section 5), paper model.",
        copied("paper", ["env1", "env2", "env3"]),
    )
    write_suite(
        SUITES / "traps-v1.json",
        "The local-minimum traps: a U and a wall, with the paper model and its escape, and "
        "with the guided model.",
        copied("traps", ["trap_u_escape", "trap_wall_escape", "trap_u_guided", "trap_wall_guided"]),
    )
    with tempfile.TemporaryDirectory() as tmp:
        generated = real_maps.maps(Path(tmp), np.random.default_rng(SEED))
        sources = {
            "ros-circular": DATA / "map_circular.yaml",
            "ros-sandbox": DATA / "tb3_sandbox.yaml",
            "ros-room": MAPS / "room.yaml",
            "movingai-grid": MAPS / "grid.map",
            "svg-world": MAPS / "world.svg",
            "movingai-random": generated["movingai"],
            "svg-parking": generated["svg-parking"],
            "svg-maze": generated["maze"],
        }
        write_suite(
            SUITES / "maps-v1.json",
            "Imported maps with a fixed start and goal each, guided model (sources and "
            "licences: navopt/bench/suites/README.md).",
            imported(sources),
        )
    write_suite(
        SUITES / "map-tuning-v1.json",
        "Map-level tuning: one field for every query on a map, judged on 6 training queries, "
        "figures on 6 held-out ones.",
        tuning({"ros-room": MAPS / "room.yaml", "movingai-grid": MAPS / "grid.map"}, 6),
    )


if __name__ == "__main__":
    main()
