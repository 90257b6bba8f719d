"""Issue 17's attacks (sections 3 and 4) re-measured: each generated into a temporary folder
(seeded; nothing large is stored), run through the real CLI in a process of its own, and
tabled beside the figure the issue gave when it was filed.

    python benchmarks/hostile_inputs.py [--only NAME ...] [--markdown] [--timeout S] [--max-mb M]

For each command of a case: its exit status, wall seconds, its peak resident memory (through
a small wrapper's RUSAGE_CHILDREN, study workers included) and the first 100 characters of its
first stderr line, with the number of stderr lines. A command is killed at --timeout seconds
("timeout") or when its resident memory passes --max-mb ("over memory"), so that an attack that
still works cannot take the shared machine with it. `verdict` is "refused" (exit 2, one line),
"done" (exit 0) or "BUG: ..." for anything else: another exit status, a traceback, more than one
line on a refusal, an escape character on the terminal, a timeout, too much memory. Cases that
are accepted by design (a map at the limits, a 4000² ROS map) run the documented commands: the
import, then `navopt solve --max-evals 50` on what it wrote. The load average is printed at the
start and the end (the machine is shared). Not generated: the section-3/4 statements without a
measurement (OMPL seed collisions other than 2**32 - 1, the warnings and doubled paths), which
tests/test_cli_hardening.py covers in-process.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navopt.limits import shown_text

ROOT = Path(__file__).resolve().parents[1]
ENV1 = ROOT / "scenarios" / "env1.json"
_SCRIPT = Path(sys.executable).with_name("navopt")
NAVOPT = (
    [str(_SCRIPT)]
    if _SCRIPT.is_file()
    else [sys.executable, "-c", "from navopt.cli import main; main()"]
)
SHOWN = 100  # characters of stderr in the table
ESC = "\x1b"
POLL = 0.05  # seconds between memory checks
SOLVE = ("solve", "out.json", "--max-evals", "50")  # the issue's budget on the large maps

Step = list | Callable[[Path], None]  # a navopt command (its arguments), or work between two


@dataclass
class Case:
    """One attack: what the issue measured, and how to make and run it in a folder."""

    name: str
    issue: str  # the figure the issue gave
    make: Callable[[Path], None]  # writes the inputs into the folder
    steps: list[Step]
    env: dict = field(default_factory=dict)
    setup: list[Step] = field(default_factory=list)  # run first, tabled as "(setup)"


# -- generators -------------------------------------------------------------------------------


def write(name: str, text: str | bytes | Callable[[], str | bytes]) -> Callable[[Path], None]:
    """Writes `text` (or what it returns, made only when the case runs) to `name`."""

    def make(where: Path) -> None:
        data = text() if callable(text) else text
        data = data.encode() if isinstance(data, str) else data
        (where / name).write_bytes(data)

    return make


def both(*makers: Callable[[Path], None]) -> Callable[[Path], None]:
    def make(where: Path) -> None:
        for maker in makers:
            maker(where)

    return make


SVG_HEAD = '<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink"'


def svg(body: str, view_box: str = "0 0 100 100") -> str:
    return f'{SVG_HEAD} viewBox="{view_box}">{body}</svg>'


def use_bomb(levels: int = 10, fold: int = 10) -> str:
    """`fold` <use>s of the level below on each of `levels` levels: fold**levels rects."""
    defs = ['<rect id="l0" x="1" y="1" width="1" height="1"/>']
    for level in range(1, levels + 1):
        uses = f'<use xlink:href="#l{level - 1}"/>' * fold
        defs.append(f'<g id="l{level}">{uses}</g>')
    return svg(f'<defs>{"".join(defs)}</defs><use xlink:href="#l{levels}"/>')


def use_cycle() -> str:
    return svg('<g id="a"><use xlink:href="#b"/></g><g id="b"><use xlink:href="#a"/></g>')


def nested_groups(depth: int = 2000) -> str:
    return svg("<g>" * depth + '<rect x="1" y="1" width="2" height="2"/>' + "</g>" * depth)


def long_path(segments: int, crossing: bool = False) -> str:
    """One closed path of `segments` line segments inside the 100 × 100 page: a star of
    alternating radii (a simple polygon), or a zigzag whose closing segment crosses nearly
    every other one (`crossing`)."""
    if crossing:
        rng = np.random.default_rng(0)
        xs, ys = np.linspace(20, 80, segments), 40 + rng.random(segments) * 20
    else:
        angles = np.linspace(0, 2 * np.pi, segments, endpoint=False)
        radii = np.where(np.arange(segments) % 2, 20.0, 25.0)
        xs, ys = 50 + radii * np.cos(angles), 50 + radii * np.sin(angles)
    coordinates = " ".join(f"{x:.4f},{y:.4f}" for x, y in zip(xs, ys, strict=True))
    return svg(f'<path d="M {coordinates} Z"/>')


def rects(count: int) -> str:
    """`count` 1 × 1 rects on a grid of 40 columns, 2.5 apart."""
    cells = (divmod(i, 40) for i in range(count))
    body = "".join(
        f'<rect x="{1 + 2.5 * col}" y="{1 + 2.5 * row}" width="1" height="1"/>'
        for row, col in cells
    )
    return svg(body, f"0 0 101 {2.5 * math.ceil(count / 40) + 1}")


def geojson(coordinates, bbox=(0, 0, 100, 100)) -> str:
    feature = {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon",
               "coordinates": coordinates}}  # fmt: skip
    collection = {"type": "FeatureCollection", "features": [feature]}
    if bbox is not None:
        collection["bbox"] = list(bbox)
    return json.dumps(collection)


def circle(vertices: int, centre=(50.0, 50.0), radius=20.0) -> list:
    angles = np.linspace(0, 2 * np.pi, vertices, endpoint=False)
    ring = np.column_stack(
        [centre[0] + radius * np.cos(angles), centre[1] + radius * np.sin(angles)]
    )
    ring = np.round(ring, 6).tolist()
    return [[*ring, ring[0]]]


SQUARE = [[[40, 40], [60, 40], [60, 60], [40, 60], [40, 40]]]


def movingai(blocked: np.ndarray) -> bytes:
    rows = np.where(blocked, ord("@"), ord(".")).astype(np.uint8)
    body = np.column_stack([rows, np.full(len(rows), ord("\n"), np.uint8)]).tobytes()
    height, width = blocked.shape
    return f"type octile\nheight {height}\nwidth {width}\nmap\n".encode() + body


def noise(side: int, share: float = 0.3, seed: int = 0) -> np.ndarray:
    blocked = np.random.default_rng(seed).random((side, side)) < share
    blocked[:3, :3] = blocked[-3:, -3:] = False
    return blocked


def ros_yaml(image: str, resolution: float = 0.05, origin: str = "[0.0, 0.0, 0.0]") -> str:
    return (
        f"image: {image}\nresolution: {resolution}\norigin: {origin}\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )


def png_blank(name: str, side: int) -> Callable[[Path], None]:
    """A grey `side` × `side` PNG written row by row through zlib (never held as an image)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return len(data).to_bytes(4, "big") + body + zlib.crc32(body).to_bytes(4, "big")

    def make(where: Path) -> None:
        header = side.to_bytes(4, "big") * 2 + bytes([8, 0, 0, 0, 0])  # 8-bit grey
        packer, row = zlib.compressobj(9), b"\x00" + b"\xfe" * side
        data = b"".join(packer.compress(row) for _ in range(side)) + packer.flush()
        png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", data)
        (where / name).write_bytes(png + chunk(b"IEND", b""))

    return make


def pgm(name: str, image: Callable[[], np.ndarray]) -> Callable[[Path], None]:
    def make(where: Path) -> None:
        pixels = image()
        height, width = pixels.shape
        (where / name).write_bytes(f"P5\n{width} {height}\n255\n".encode() + pixels.tobytes())

    return make


def pgm_noise(side: int) -> np.ndarray:
    return np.random.default_rng(0).integers(0, 256, (side, side), dtype=np.uint8)


def rooms(side: int = 4000) -> np.ndarray:
    """A `side`² occupancy image (254 free, 0 wall) of 4 × 4 rooms, walls 4 pixels thick,
    each wall with a door of 40 pixels: an office as gmapping writes it, at 0.05 m."""
    image = np.full((side, side), 254, np.uint8)
    image[:4], image[-4:], image[:, :4], image[:, -4:] = 0, 0, 0, 0
    room = side // 4
    for k in range(1, 4):
        image[k * room - 2 : k * room + 2], image[:, k * room - 2 : k * room + 2] = 0, 0
        for j in range(4):
            door = slice(j * room + room // 2 - 20, j * room + room // 2 + 20)
            image[k * room - 2 : k * room + 2, door] = 254
            image[door, k * room - 2 : k * room + 2] = 254
    return image


def alias_bomb(levels: int = 9) -> str:
    lines = ['a0: &a0 ["x","x","x","x","x","x","x","x","x"]']
    lines += [f"a{i}: &a{i} [{','.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    return "\n".join(lines) + "\n" + ros_yaml("room.pgm", 0.5, f"*a{levels - 1}")


def scenario(**change) -> str:
    return json.dumps({**json.loads(ENV1.read_text()), **change})


def nested_json(depth: int) -> str:
    return '{"name": ' + "[" * depth + "]" * depth + "}"


def big_integer(digits: int) -> str:
    """env1 with a `max_steps` of `digits` digits."""
    return scenario(max_steps="BIG").replace('"BIG"', "9" * digits)


TINY_PGM = pgm("room.pgm", lambda: np.full((4, 4), 254, np.uint8))


# -- the study store, damaged between two commands ----------------------------------------------

STUDY = ["study", "env1.json", "--algo", "ga", "--runs", "1", "--max-evals", "40",
         "-o", "pop_size=4", "--store", "s.db", "--out", "report"]  # fmt: skip


def damage_page(where: Path) -> None:
    """Overwrite the runs table's root page with noise, as a bad disk sector would."""
    conn = sqlite3.connect(where / "s.db")
    conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    size = conn.execute("PRAGMA page_size").fetchone()[0]
    page = conn.execute("SELECT rootpage FROM sqlite_master WHERE name = 'runs'").fetchone()[0]
    conn.close()
    with open(where / "s.db", "r+b") as handle:
        handle.seek((page - 1) * size)
        handle.write(bytes(range(256)) * (size // 256))


def sql(statement: str) -> Callable[[Path], None]:
    def change(where: Path) -> None:
        conn = sqlite3.connect(where / "s.db")
        with conn:
            conn.execute(statement)
        conn.close()

    return change


# -- the cases ----------------------------------------------------------------------------------


def imported(name: str, start: str, goal: str, *extra: str) -> list:
    return ["import", name, "--start", start, "--goal", goal, "--out", "out.json", *extra]


EXIT_1 = "internal error (exit 1)"
SVG_IMPORT = ("1,-1", "99,-99")
WRITE_ENV1 = write("env1.json", ENV1.read_text())


def cases() -> list[Case]:
    return [
        # section 3: bounded time and memory, or a clear refusal
        Case("svg-use-bomb", "past 90 s and 2 GB", write("m.svg", use_bomb()),
             [imported("m.svg", *SVG_IMPORT)]),
        Case("svg-use-cycle", "RecursionError (exit 1)", write("m.svg", use_cycle()),
             [imported("m.svg", *SVG_IMPORT)]),
        Case("svg-nested-g-2000", "RecursionError (exit 1)", write("m.svg", nested_groups()),
             [imported("m.svg", *SVG_IMPORT)]),
        Case("svg-path-2e6-segments", "3.3-6.4 GB, then std::bad_alloc",
             write("m.svg", lambda: long_path(2_000_000)), [imported("m.svg", *SVG_IMPORT)]),
        Case("svg-path-99000-segments", "accepted by design (docs: 25 s, 230 MB)",
             write("m.svg", lambda: long_path(99_000)),
             [imported("m.svg", *SVG_IMPORT), list(SOLVE)]),
        Case("svg-path-99000-crossing", "not in the issue: within the limits, self-crossing",
             write("m.svg", lambda: long_path(99_000, crossing=True)),
             [imported("m.svg", *SVG_IMPORT)]),
        Case("svg-50000-rects", "imports; solve gives nothing in 5 min",
             write("m.svg", lambda: rects(50_000)), [imported("m.svg", "0.2,-0.2", "100.8,-3000")]),
        Case("svg-1000-rects", "accepted by design (docs: 5.6 s)", write("m.svg", rects(1000)),
             [imported("m.svg", "0.2,-0.2", "100.8,-63.3"), list(SOLVE)]),
        Case("ros-fifo-image", "hangs",
             both(write("m.yaml", ros_yaml("m.pgm")), fifo("m.pgm")),
             [imported("m.yaml", "0.01,0.01", "0.02,0.02")]),
        Case("ros-pillow-bomb-20000", EXIT_1,
             both(write("m.yaml", ros_yaml("m.png")), png_blank("m.png", 20_000)),
             [imported("m.yaml", "1,1", "999,999")], env={"NAVOPT_MAX_CELLS": str(10**9)}),
        Case("ros-pgm-noise-8000", "11 GB, then fails",
             both(write("m.yaml", ros_yaml("m.pgm")), pgm("m.pgm", lambda: pgm_noise(8000))),
             [imported("m.yaml", "1,1", "399,399")]),
        Case("ros-png-13000", "accepted: 15 s, 5.0 GB",
             both(write("m.yaml", ros_yaml("m.png")), png_blank("m.png", 13_000)),
             [imported("m.yaml", "1,1", "649,649")]),
        Case("ros-rooms-4000", "accepted by design (real ROS maps are 4000²)",
             both(write("m.yaml", ros_yaml("m.pgm")), pgm("m.pgm", rooms)),
             [imported("m.yaml", "5,5", "195,195"), list(SOLVE)]),
        Case("movingai-noise-4096", "killed at 4.6 GB, past 4 min",
             write("m.map", lambda: movingai(noise(4096))),
             [imported("m.map", "0.5,-0.5", "4095.5,-4095.5")]),
        Case("movingai-tiling-512", "import 45 s, guide 79 s, no solve in 10 min",
             write("m.map", lambda: movingai(np.tile(noise(64, 0.2), (8, 8)))),
             [imported("m.map", "0.5,-0.5", "511.5,-511.5"), list(SOLVE)]),
        Case("geojson-1e6-vertices", "imports; solve gives nothing in 5 min",
             write("m.geojson", lambda: geojson(circle(10**6))),
             [imported("m.geojson", "5,5", "95,95", "--crs", "planar")]),
        Case("geojson-99000-vertices", "accepted by design (limit 100,000)",
             write("m.geojson", lambda: geojson(circle(99_000))),
             [imported("m.geojson", "5,5", "95,95", "--crs", "planar"), list(SOLVE)]),
        Case("json-nesting-1e5-scenario", EXIT_1, write("s.json", nested_json(10**5)),
             [["validate", "s.json"]]),
        Case("json-nesting-1e5-geojson", EXIT_1, write("m.geojson", nested_json(10**5)),
             [imported("m.geojson", "5,5", "95,95")]),
        Case("json-5000-digits-scenario", EXIT_1, write("s.json", big_integer(5000)),
             [["validate", "s.json"]]),
        Case("json-5000-digits-geojson", EXIT_1,
             write("m.geojson", geojson(SQUARE).replace("[40, 40]", f"[40, {'9' * 5000}]", 1)),
             [imported("m.geojson", "5,5", "95,95", "--crs", "planar")]),
        Case("yaml-alias-bomb", "5.5 GB, raw traceback",
             both(write("m.yaml", alias_bomb()), TINY_PGM),
             [imported("m.yaml", "0.2,0.2", "1.8,1.8")]),
        Case("study-runs-1e9", "7.3 GB in 120 s, stores nothing", WRITE_ENV1,
             [["study", "env1.json", "--algo", "ga", "--runs", "1000000000"]]),
        Case("solve-pop-size-1e9", "MemoryError (exit 1)", WRITE_ENV1,
             [["solve", "env1.json", "-o", "pop_size=1000000000"]]),
        # section 4: degenerate numbers are bad input
        *[Case(f"svg-viewbox-{label}", EXIT_1, write("m.svg", svg(
              '<rect x="1" y="1" width="2" height="2"/>', box)), [imported("m.svg", *SVG_IMPORT)])
          for label, box in (("zero", "0 0 0 0"), ("negative", "0 0 -10 -10"),
                             ("nan", "0 0 NaN 100"), ("garbage", "a b c d"))],
        Case("svg-negative-sizes", "drawn as obstacles (SVG says not drawn)", write("m.svg", svg(
             '<rect x="10" y="10" width="-5" height="5"/><circle cx="50" cy="50" r="-3"/>')),
             [imported("m.svg", *SVG_IMPORT)]),
        Case("geojson-bbox-zero", EXIT_1, write("m.geojson", geojson(SQUARE, (0, 0, 0, 0))),
             [imported("m.geojson", "5,5", "95,95", "--crs", "planar")]),
        Case("geojson-bbox-negative", EXIT_1, write("m.geojson", geojson(SQUARE, (100, 100, 0, 0))),
             [imported("m.geojson", "5,5", "95,95", "--crs", "planar")]),
        Case("geojson-coordinate-1e308", EXIT_1,
             write("m.geojson", geojson([[[40, 40], [1e308, 40], [60, 60], [40, 40]]])),
             [imported("m.geojson", "5,5", "95,95", "--crs", "planar")]),
        Case("geojson-coordinate-null", EXIT_1,
             write("m.geojson", geojson([[[40, 40], [None, 40], [60, 60], [40, 40]]])),
             [imported("m.geojson", "5,5", "95,95", "--crs", "planar")]),
        Case("wkt-empty-polygon", EXIT_1, write("m.wkt", "POLYGON EMPTY"),
             [imported("m.wkt", "5,5", "95,95")]),
        Case("grid-resolution-1e-300", EXIT_1,
             write("m.map", movingai(np.eye(4, dtype=bool)[:, ::-1])),
             [imported("m.map", "0.5,-0.5", "3.5,-3.5", "--resolution", "1e-300")]),
        Case("ros-origin-1e308", EXIT_1,
             both(write("m.yaml", ros_yaml("room.pgm", 0.5, "[1.0e+308, -2.0, 0.0]")), TINY_PGM),
             [imported("m.yaml", "0.2,0.2", "1.8,1.8")]),
        Case("scenario-bounds-zero", EXIT_1, write("s.json", scenario(bounds=[0, 0, 0, 0])),
             [["solve", "s.json", "--max-evals", "20"]]),
        Case("scenario-bounds-1e308", EXIT_1 + ", GEOS noding error",
             write("s.json", scenario(bounds=[0, 0, 1e308, 1e308])),
             [["solve", "s.json", "--max-evals", "20"]]),
        Case("scenario-weights-overflow", "validate ok, then solve exit 1",
             write("s.json", scenario(weights={"length": 1e300, "smoothness": 1e300,
                                               "min_distance": 1e300, "safety_distance": 1e300})),
             [["validate", "s.json"], ["solve", "s.json", "--max-evals", "20"]]),
        Case("scenario-param-bounds-1e308", "d2 = inf written as null; plot refuses it",
             write("s.json", scenario(param_bounds={"d2": [1, 1e308]})),
             [["validate", "s.json"], ["solve", "s.json", "--max-evals", "20"]]),
        Case("movingai-width-1e14", EXIT_1,
             write("m.map", "type octile\nheight 2\nwidth 100000000000000\nmap\n..\n..\n"),
             [imported("m.map", "0.5,-0.5", "1.5,-1.5")]),
        Case("movingai-height-superscript", EXIT_1,
             write("m.map", "type octile\nheight ²\nwidth 2\nmap\n..\n..\n"),
             [imported("m.map", "0.5,-0.5", "1.5,-1.5")]),
        Case("store-corrupted-page", EXIT_1, WRITE_ENV1, [STUDY], setup=[STUDY, damage_page]),
        Case("store-bad-fitness", EXIT_1, WRITE_ENV1,
             [STUDY], setup=[STUDY, sql("UPDATE runs SET fitness = 'abc'")]),
        Case("store-bad-result", EXIT_1, WRITE_ENV1,
             [STUDY], setup=[STUDY, sql("UPDATE runs SET result = '{\"path\": [1, '")]),
        Case("solve-seed-minus-1", EXIT_1, WRITE_ENV1, [["solve", "env1.json", "--seed", "-1"]]),
        Case("pareto-seed-minus-1", EXIT_1, WRITE_ENV1,
             [["pareto", "env1.json", "--out", "front", "--seed", "-1"]]),
        Case("ompl-seed-4294967295", "same path as seed 0", WRITE_ENV1,
             [["plan", "env1.json", "--planner", "ompl-rrtconnect", "--seed", str(2**32 - 1)]]),
        Case("scenario-name-ansi", "escape codes and newlines reach the terminal",
             write("s.json", scenario(name="evil\x1b[2J\x1b[31m\nforged line\r")),
             [["validate", "s.json"],
              ["solve", "s.json", "--max-evals", "20", "-o", "pop_size=4"]]),
        # found in stop 30, on the readers the issue's passes did not reach
        Case("result-fifo", "stop 30: hangs", fifo("r.json"), [PLOT]),
        Case("result-nesting-1e5", "stop 30: " + EXIT_1, write("r.json", nested_json(10**5)),
             [PLOT]),
        Case("result-78mb-history", "stop 30: 15 s, 2.9 GB", write("r.json", long_history),
             [PLOT]),
        Case("seed-30-digits", "stop 30: a result plot refuses", WRITE_ENV1,
             [["solve", "env1.json", "--max-evals", "20", "--seed", "9" * 30, "--out", "r.json"]]),
        Case("store-no-metrics", "stop 30: KeyError (exit 1)", WRITE_ENV1, [STUDY],
             setup=[STUDY, sql("UPDATE runs SET result = json_remove(result, '$.metrics')")]),
        Case("store-anytime-nesting-1e5", "stop 30: RecursionError (exit 1)", WRITE_ENV1,
             [STUDY], setup=[STUDY, sql(f"UPDATE runs SET anytime = '{nested_json(10**5)}'")]),
        Case("suite-100000-instances", "stop 30: 200 s and 1 GB before a run",
             write("big-v1.json", big_suite), [["bench", "big-v1.json", "--algo", "random"]]),
        Case("queries-csv-2e6", "stop 30: 7.1 s, 750 MB before refusing",
             both(WRITE_ENV1, write("q.csv", lambda: "sx,sy,gx,gy\n" + "2,2,38,38\n" * 2_000_000)),
             [["tune", "env1.json", "--pairs", "q.csv", "--out", "t.json"]]),
        Case("option-5000-digits", "stop 30: " + EXIT_1, WRITE_ENV1,
             [["solve", "env1.json", "-o", "pop_size=" + "9" * 5000]]),
        Case("option-100000-characters", "stop 30: 200 KB of stderr", WRITE_ENV1,
             [["solve", "env1.json", "-o", "pop_size=" + "x" * 100_000]]),
    ]  # fmt: skip


PLOT = ["plot", "r.json", "--out", "r.png"]


def fifo(name: str) -> Callable[[Path], None]:
    return lambda where: os.mkfifo(where / name)


def long_history() -> str:
    """A result of env1 whose history has 1,600,000 rows (78 MB)."""
    rows = ",".join('{"generation": 0, "evaluations": 1, "best": 1.0}' for _ in range(1_600_000))
    return f'{{"scenario": "env1", "path": [[2, 2]], "metrics": {{}}, "history": [{rows}]}}'


def big_suite() -> str:
    """A suite of 100,000 instances (refused on their count, before any is read)."""
    entry = {"name": "e", "scenario": "env1.json", "sha256": "0" * 64}
    return json.dumps({"suite": "big", "version": 1, "instances": [entry] * 100_000})


# -- running ------------------------------------------------------------------------------------


@dataclass
class Outcome:
    status: str  # the exit status, "timeout" or "over memory"
    seconds: float
    peak_mb: float
    stderr: list[str]
    stdout: str


# The command runs under this small wrapper, which reports its exit status and peak RSS
# (RUSAGE_CHILDREN: the command's and its workers'). Not os.wait4 on the command itself: a
# child's ru_maxrss counts what it held before exec, a copy of this process and the inputs it
# generated (hundreds of MB).
WRAPPER = (
    "import resource, subprocess, sys; code = subprocess.call(sys.argv[2:]); "
    "peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss; "
    "open(sys.argv[1], 'w').write(f'{code} {peak}')"
)


def session_mb(session: int) -> float:
    """The resident memory of every process of `session`, in MB (from /proc)."""
    total = 0
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # ended meanwhile
        if int(fields[3]) == session:  # the session id; RSS in pages is field 21
            total += int(fields[21])
    return total * os.sysconf("SC_PAGE_SIZE") / 2**20


def run(args: list[str], where: Path, env: dict, timeout: float, max_mb: float) -> Outcome:
    """One navopt command in a session of its own, with its peak RSS; killed (with its workers)
    past `timeout` seconds or `max_mb` of resident memory, its peak then the largest seen."""
    out, err, report = where / ".stdout", where / ".stderr", where / ".peak"
    environ = {**os.environ, "COLUMNS": "200", **env}
    command = [sys.executable, "-c", WRAPPER, str(report), *NAVOPT, *args]
    begin, seen, status = time.perf_counter(), 0.0, None
    with open(out, "wb") as stdout, open(err, "wb") as stderr:
        child = subprocess.Popen(command, cwd=where, env=environ, stdin=subprocess.DEVNULL,
                                 stdout=stdout, stderr=stderr, start_new_session=True)  # fmt: skip
    while child.poll() is None:
        seen = max(seen, session_mb(child.pid))
        elapsed = time.perf_counter() - begin
        if elapsed > timeout or seen > max_mb:
            status = "timeout" if elapsed > timeout else "over memory"
            os.killpg(child.pid, signal.SIGKILL)
            child.wait()
            break
        time.sleep(POLL)
    seconds = time.perf_counter() - begin
    peak = seen
    if status is None:
        code, kb = report.read_text().split()
        status, peak = code, int(kb) / 1024
    report.unlink(missing_ok=True)
    lines = [x for x in err.read_text(errors="replace").splitlines() if x.strip()]
    return Outcome(status, seconds, peak, lines, out.read_text(errors="replace"))


def verdict(outcome: Outcome) -> str:
    text = "\n".join(outcome.stderr) + outcome.stdout
    if outcome.status not in ("0", "2"):
        killed = outcome.status in ("timeout", "over memory")
        return f"BUG: {outcome.status if killed else 'exit ' + outcome.status}"
    if "Traceback" in text:
        return "BUG: traceback"
    if ESC in text or "\r" in text:
        return "BUG: control character on the terminal"
    if outcome.status == "2" and len(outcome.stderr) != 1:
        return f"BUG: {len(outcome.stderr)} stderr lines"
    return "refused" if outcome.status == "2" else "done"


COLUMNS = ("case", "command", "issue", "exit", "wall s", "peak MB", "lines", "verdict", "stderr")


def run_case(case: Case, timeout: float, max_mb: float) -> list[dict]:
    """The case's rows; a command after one that did not exit 0 is not run (its input is
    missing), and tabled as such."""
    rows, failed = [], False
    env = "".join(f"{k}={v} " for k, v in case.env.items())
    steps = [(s, "(setup)") for s in case.setup] + [(s, case.issue) for s in case.steps]
    with tempfile.TemporaryDirectory(prefix="hostile-") as tmp:
        where = Path(tmp)
        case.make(where)
        for step, issue in steps:
            if callable(step):
                step(where)
                continue
            command = env + "navopt " + shown_text(" ".join(step), 120)  # a 5,000-digit option
            row = {"case": case.name, "command": command, "issue": issue}
            if failed:
                rows.append({**row, **dict.fromkeys(COLUMNS[3:], "-"), "verdict": "not run"})
                continue
            outcome = run(step, where, case.env, timeout, max_mb)
            failed = outcome.status != "0"
            first = outcome.stderr[0] if outcome.stderr else ""
            rows.append({
                **row, "exit": outcome.status, "wall s": f"{outcome.seconds:.1f}",
                "peak MB": f"{outcome.peak_mb:.0f}", "lines": str(len(outcome.stderr)),
                "verdict": verdict(outcome),
                "stderr": shown_text(first)[:SHOWN],
            })  # fmt: skip
    return rows


def print_table(rows: list[dict], markdown: bool) -> None:
    if markdown:
        print("| " + " | ".join(COLUMNS) + " |")
        print(
            "| "
            + " | ".join("---:" if c in ("wall s", "peak MB") else "---" for c in COLUMNS)
            + " |"
        )
        for row in rows:
            cells = [row[c].replace("|", "\\|") for c in COLUMNS]
            cells[1] = f"`{cells[1]}`"
            print("| " + " | ".join(cells) + " |")
        return
    for row in rows:
        print("\t".join(row[c] for c in COLUMNS))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run only these cases")
    parser.add_argument("--markdown", action="store_true", help="print the table as markdown")
    parser.add_argument("--timeout", type=float, default=300.0, help="seconds per command")
    parser.add_argument("--max-mb", type=float, default=6000.0, help="resident memory per command")
    parser.add_argument("--list", action="store_true", help="list the cases and stop")
    opts = parser.parse_args(argv)
    chosen = cases()
    if opts.list:
        print("\n".join(f"{c.name}\t{c.issue}" for c in chosen))
        return 0
    if opts.only:
        unknown = set(opts.only) - {c.name for c in chosen}
        if unknown:
            parser.error(f"unknown case(s): {', '.join(sorted(unknown))} (see --list)")
        chosen = [c for c in chosen if c.name in opts.only]
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    rows = []
    for case in chosen:
        new = run_case(case, opts.timeout, opts.max_mb)
        for row in new:
            print(f"# {row['case']}: {row['exit']} in {row['wall s']} s, {row['peak MB']} MB, "
                  f"{row['verdict']}", file=sys.stderr, flush=True)  # fmt: skip
        rows += new
    print_table(rows, opts.markdown)
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
