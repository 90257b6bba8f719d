"""navopt's input limits in one place, and the bounded readers that enforce them.

Every reader checks its input against these before the expensive step (parsing, decoding,
allocating a grid, building polygons), so that a hostile or huge file is refused within seconds
with one line naming the file, the limit and how to raise it, instead of running for minutes
or out of memory. A limit is raised with the environment variable it names (docs/import.md,
docs/scenarios.md, "Limits"); `max_steps`, a scenario key, has its own bound in navopt.scenario.
"""

from __future__ import annotations

import json
import math
import os
import re
import reprlib
import stat
import sys
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Limit:
    """A documented bound: its default, the variable that raises it, and what it counts."""

    default: int | float
    variable: str
    unit: str

    def get(self, error: type[Exception]) -> int | float:
        """The limit in force: the variable's value if set (a bad one raised as `error`)."""
        raw = os.environ.get(self.variable)
        if raw is None:
            return self.default
        try:
            value = float(raw)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise error(f"{self.variable}={shown(raw)}: must be a positive number")
        return int(value) if isinstance(self.default, int) else value

    def check(self, count: float, source: object, what: str, error: type[Exception]) -> None:
        """Raise `error` naming the file, what is too large, the limit and how to raise it."""
        limit = self.get(error)
        if count > limit:
            raise error(
                f"{source}: {what}: {_count(count)} {self.unit}, over the limit of "
                f"{_count(limit)} (raise with {self.variable}=N)"
            )


def _count(n: float) -> str:
    return f"{n:,}" if isinstance(n, int) else f"{n:,g}"


FILE_BYTES = Limit(64 * 2**20, "NAVOPT_MAX_FILE_BYTES", "bytes")  # a scenario, map, result file
YAML_BYTES = Limit(2**20, "NAVOPT_MAX_YAML_BYTES", "bytes")  # a ROS map.yaml
JSON_DEPTH = Limit(64, "NAVOPT_MAX_JSON_DEPTH", "levels")  # nested arrays and objects
INT_DIGITS = Limit(20, "NAVOPT_MAX_INT_DIGITS", "digits")  # one integer in a JSON file
VERTICES = Limit(2_000_000, "NAVOPT_MAX_VERTICES", "vertices")  # all obstacles of a scenario
EDGES = Limit(1_000_000, "NAVOPT_MAX_EDGES", "edges")  # a grid map's outline, before building it
CELLS = Limit(4096 * 4096, "NAVOPT_MAX_CELLS", "cells")  # a grid map or a ROS image's pixels
# The parts one self-crossing shape of a map is cut into by its repair (navopt.importers.base):
# make_valid and the union grow as their square, 11 s at 5,122.
REPAIR_PARTS = Limit(5_000, "NAVOPT_MAX_REPAIR_PARTS", "parts")
# The obstacles' outline points within 2c of each other, for a reference's buffer at clearance c
# (navopt.geometry.optimum): GEOS's buffer grows with them, 5 s and 0.6 GB at 9.6 M.
BUFFER_PAIRS = Limit(10_000_000, "NAVOPT_MAX_BUFFER_PAIRS", "point pairs")
SVG_DEPTH = 256  # SVG element nesting, <use> expansion included (svgelements fails near 1,000)
SVG_ELEMENTS = 50_000  # SVG elements after <use> expansion
MAP_VERTICES = 100_000  # an SVG's (after <use> and curve flattening, estimated) or GeoJSON's
MAP_COORDINATE = 1e9  # an imported map's coordinates, stroke widths and extent: GEOS hangs past
COORDINATE = 1e12  # the largest |coordinate| (and parameter bound) a scenario or map may hold
SMALLEST = 1e-6  # the smallest side of a workspace and cell of a grid map
# A workspace side or a grid cell must be at least this fraction of the largest |coordinate|:
# below it, float round-off is a visible part of the shapes (and GEOS's noding fails on it).
RESOLVABLE = 1e-9
FITNESS = 1e100  # the largest eq. 12 fitness a path may get: every term and sum stays finite

ALL = {
    "file size": FILE_BYTES,
    "ROS YAML size": YAML_BYTES,
    "JSON nesting depth": JSON_DEPTH,
    "integer digits": INT_DIGITS,
    "scenario vertices": VERTICES,
    "grid map edges": EDGES,
    "grid cells / image pixels": CELLS,
    "repaired shape": REPAIR_PARTS,
    "reference buffer": BUFFER_PAIRS,
}

# Values in error messages are shown through this: a user's value is never formatted unbounded
# (a YAML alias bomb expands to gigabytes), and control characters come out escaped.
_SHOWN = reprlib.Repr()
_SHOWN.maxlevel, _SHOWN.maxstring, _SHOWN.maxother = 2, 48, 48
_SHOWN.maxtuple = _SHOWN.maxlist = _SHOWN.maxdict = _SHOWN.maxset = 4


def shown(value: object) -> str:
    """repr(value), cut short: at most a few items of a list and 48 characters of a string."""
    return _SHOWN.repr(value)


# A number as a person types it: ASCII decimal notation. float() takes more: 5_0 (as 50), "５",
# "nan", "infinity".
_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def decimal(text: str) -> float | None:
    """`text` (blanks round it ignored) as a number in ASCII decimal notation, else None: what a
    command line option or a CSV cell holds."""
    text = text.strip()
    return float(text) if _DECIMAL.fullmatch(text) else None


def shown_text(text: str, most: int = 200) -> str:
    """Text for a message line (a file name, a parser's message): control characters escaped,
    so no newline or ANSI code reaches the terminal, and the middle cut out past `most`."""
    if len(text) > most:
        text = f"{text[: most // 2]}...{text[-most // 2 :]}"
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def regular_file(path: str | Path, error: type[Exception], limit: Limit = FILE_BYTES) -> int:
    """Open `path` for reading if it is a regular file within `limit` bytes; its descriptor.
    A FIFO or a device is refused at once, never read (stat first, then open without
    blocking, then check that what was opened is the file that was checked)."""
    fd = _opened(path, error)
    try:
        limit.check(os.fstat(fd).st_size, path, "file size", error)
    except BaseException:
        os.close(fd)
        raise
    os.set_blocking(fd, True)
    return fd


def readable(path: str | Path, error: type[Exception]) -> None:
    """Raise `error` as regular_file would for a file that is missing, unreadable or not a
    regular file, without reading it: a command checks its inputs so before it loads the
    modules its work needs, which took 0.8 of the 1.2 s a mistyped name waited for its error."""
    os.close(_opened(path, error))


def _opened(path: str | Path, error: type[Exception]) -> int:
    """A non-blocking descriptor of `path`, checked to be a regular file before and after the
    open."""
    try:
        _regular(path, os.stat(path).st_mode, error)
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise error(f"{path}: cannot read file: {exc.strerror or exc}") from None
    try:
        _regular(path, os.fstat(fd).st_mode, error)  # not swapped for a FIFO since the stat
    except BaseException:
        os.close(fd)
        raise
    return fd


def _regular(path: str | Path, mode: int, error: type[Exception]) -> None:
    if not stat.S_ISREG(mode):
        raise error(f"{path}: cannot read file: it is {_kind(mode)}, not a regular file")


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "something else"


def read_bytes(path: str | Path, error: type[Exception], limit: Limit = FILE_BYTES) -> bytes:
    """The whole of a regular file of at most `limit` bytes (regular_file's checks)."""
    fd = regular_file(path, error, limit)
    most = limit.get(error)
    with os.fdopen(fd, "rb") as file:
        try:
            data = file.read(most + 1)
        except OSError as exc:
            raise error(f"{path}: cannot read file: {exc.strerror or exc}") from None
    limit.check(len(data), path, "file size", error)  # it may have grown after the check
    return data


def read_stdin(error: type[Exception], limit: Limit = FILE_BYTES) -> str:
    """Standard input to its end as UTF-8 text, within `limit` bytes (`--pairs -`: a pipe the
    user gave on purpose, where a FIFO named as a file is refused)."""
    data = sys.stdin.buffer.read(limit.get(error) + 1)
    limit.check(len(data), "stdin", "size", error)
    return _utf8(data, "stdin", error)


def read_text(path: str | Path, error: type[Exception], limit: Limit = FILE_BYTES) -> str:
    return _utf8(read_bytes(path, error, limit), path, error)


def _utf8(data: bytes, source: str | Path, error: type[Exception]) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{source}: not a UTF-8 text file") from None


# A JSON token that opens or closes a level, or a string (skipped whole, brackets inside it
# do not count); the scan is linear, done in C by the regex engine.
_JSON_LEVELS = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]')


def json_depth(text: str) -> int:
    """The deepest nesting of arrays and objects in a JSON text (brackets inside strings are not
    counted; an unbalanced text gives what json.loads will then refuse)."""
    depth = deepest = 0
    for token in _JSON_LEVELS.findall(text):
        if token in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif token in "]}":
            depth -= 1
    return deepest


class _Refused(Exception):
    """Raised from json's number hooks; turned into the caller's error type."""


def _int_parser(source: object, error: type[Exception]):
    most = INT_DIGITS.get(error)

    def parse_int(text: str) -> int:
        if len(text.lstrip("-")) > most:
            INT_DIGITS.check(len(text.lstrip("-")), source, "an integer", error)
        return int(text)

    return parse_int


def _parse_constant(name: str):
    raise _Refused(f"{name} is not a JSON number (only finite numbers are)")


def _parse_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):  # 1e999
        raise _Refused(f"the number {shown(text)} is not finite")
    return value


def _unique_keys(pairs: list[tuple[str, object]]) -> dict:
    """A JSON object whose keys differ: json.loads keeps the last of two equal ones silently."""
    data = dict(pairs)
    if len(data) < len(pairs):
        seen = set()
        for key, _ in pairs:
            if key in seen:
                raise _Refused(f"duplicate key {shown(key)}")
            seen.add(key)
    return data


def load_json(path: str | Path, error: type[Exception], *, finite: bool = True):
    """A JSON file parsed within the limits: a regular file of at most FILE_BYTES, nested at most
    JSON_DEPTH deep, integers of at most INT_DIGITS digits, no object with a key twice, and, if
    `finite`, only finite numbers (no NaN, Infinity or 1e999; a caller whose schema refuses them
    naming the field passes finite=False). Every refusal is raised as `error` naming the file."""
    return parse_json(read_text(path, error), path, error, finite=finite)


def parse_json(text: str, path: str | Path, error: type[Exception], *, finite: bool = True):
    """`text`, read from `path`, parsed as load_json parses a file: for a reader that looks at
    the text before it knows the format (navopt.tuning.queries)."""
    depth = json_depth(text)
    JSON_DEPTH.check(depth, path, "nesting depth", error)
    hooks = {"parse_float": _parse_float, "parse_constant": _parse_constant} if finite else {}
    try:
        return json.loads(
            text, parse_int=_int_parser(path, error), object_pairs_hook=_unique_keys, **hooks
        )
    except json.JSONDecodeError as exc:
        raise error(
            f"{path}: invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None
    except _Refused as exc:
        raise error(f"{path}: {exc}") from None
    except RecursionError:  # deeper than the interpreter allows, if the limit was raised so far
        raise error(f"{path}: nesting depth {depth:,} is deeper than Python can parse") from None
