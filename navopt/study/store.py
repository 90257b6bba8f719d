"""A study's SQLite store: the schema, the one writer's lock, reading and writing runs.

The driver is the store's only writer and commits one transaction per finished run, so a killed
study loses at most its runs in flight. The layout is described in docs/studies.md.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sqlite3
import stat
from collections.abc import Mapping
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from navopt import limits
from navopt.evaluation.metrics import METRIC_NAMES
from navopt.evaluation.problem import OBJECTIVE_NAMES
from navopt.files import strict
from navopt.params import PARAM_NAMES
from navopt.scenario import Scenario
from navopt.solver import check_result
from navopt.study.anytime import anytime
from navopt.study.definition import (
    RunKey,
    StudyDefinition,
    StudyError,
    canonical_json,
    scenario_hash,
)

# 2 added study.planners and runs.kind, 3 study.stall_tolerance, 4 runs.anytime, 5
# study.problems and runs.hypervolume; older stores are upgraded
SCHEMA_VERSION = 5
KINDS = ("algorithm", "planner")


RUN_COLUMNS: tuple[tuple[str, str], ...] = (
    ("scenario", "TEXT NOT NULL"),
    ("algorithm", "TEXT NOT NULL"),  # the algorithm's or the planner's name
    ("run", "INTEGER NOT NULL"),
    ("kind", f"TEXT NOT NULL DEFAULT 'algorithm' CHECK (kind IN {KINDS})"),
    ("seed", "INTEGER NOT NULL"),
    ("status", "TEXT NOT NULL CHECK (status IN ('ok', 'failed'))"),
    ("fitness", "REAL"),
    *((name, "REAL") for name in PARAM_NAMES),
    *((name, "REAL") for name in OBJECTIVE_NAMES),
    ("reached", "INTEGER"),
    ("collision", "INTEGER"),
    *((f"metric_{name}", "REAL") for name in METRIC_NAMES),
    ("evaluations", "INTEGER"),
    ("generations", "INTEGER"),
    ("time_s", "REAL"),
    ("stop_reason", "TEXT"),
    ("attempts", "INTEGER NOT NULL"),
    ("error", "TEXT"),
    ("worker", "TEXT"),
    ("finished_at", "TEXT NOT NULL"),
    ("anytime", "TEXT"),  # navopt.study.anytime: JSON [[evaluations, best], ...]
    # navopt.study.hypervolume, multi-objective runs: JSON [[evaluations, hypervolume], ...]
    ("hypervolume", "TEXT"),
    ("result", "TEXT"),  # last: rows() leaves it out unless asked
)
COLUMN_NAMES = tuple(name for name, _ in RUN_COLUMNS)
KEY_COLUMNS = ("scenario", "algorithm", "run")
# Columns that hold numbers; SQLite would keep a string stored in one as it is.
NUMERIC_COLUMNS = tuple(n for n, kind in RUN_COLUMNS if kind.split()[0] in ("REAL", "INTEGER"))
NAVOPT_TABLES = {"study", "runs"}
SQLITE_HEADER = b"SQLite format 3\x00"

_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS study (
    id INTEGER PRIMARY KEY CHECK (id = 1),
    schema_version INTEGER NOT NULL,
    navopt_version TEXT NOT NULL,
    scenarios TEXT NOT NULL,
    algorithms TEXT NOT NULL,
    runs INTEGER NOT NULL,
    options TEXT NOT NULL,
    planners TEXT NOT NULL DEFAULT '{{}}',
    problems TEXT NOT NULL DEFAULT '{{}}',
    max_evals INTEGER,
    stall_generations INTEGER NOT NULL,
    max_generations INTEGER NOT NULL,
    stall_tolerance REAL NOT NULL DEFAULT 0,
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS runs (
    {", ".join(f"{name} {kind}" for name, kind in RUN_COLUMNS)},
    PRIMARY KEY (scenario, algorithm, run)
);
"""


_PUT_SQL = (
    f"INSERT INTO runs ({', '.join(COLUMN_NAMES)}) VALUES ({', '.join(['?'] * len(COLUMN_NAMES))}) "
    "ON CONFLICT (scenario, algorithm, run) DO UPDATE SET "
    f"{', '.join(f'{c} = excluded.{c}' for c in COLUMN_NAMES if c not in KEY_COLUMNS)} "
    "WHERE runs.status = 'failed'"
)

# Upgrades: the columns each version added, with the values every older row has.
_UPGRADES = {
    1: f"""
ALTER TABLE study ADD COLUMN planners TEXT NOT NULL DEFAULT '{{}}';
ALTER TABLE runs ADD COLUMN kind {dict(RUN_COLUMNS)["kind"]};
""",
    2: """
ALTER TABLE study ADD COLUMN stall_tolerance REAL NOT NULL DEFAULT 0;
""",
    3: """
ALTER TABLE runs ADD COLUMN anytime TEXT;
""",
    4: """
ALTER TABLE study ADD COLUMN problems TEXT NOT NULL DEFAULT '{}';
ALTER TABLE runs ADD COLUMN hypervolume TEXT;
""",
}


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class StudyStore:
    """A study's SQLite file. Open with `StudyStore.create_or_resume` (the driver, the only
    writer) or `StudyStore.read` (reports, read-only)."""

    def __init__(self, path: Path, conn: sqlite3.Connection, lock=None):
        self.path = path
        self.conn = conn
        self._lock = lock

    # -- opening -------------------------------------------------------------------------------

    @contextlib.contextmanager
    def _damage_is_bad_input(self):
        """A damaged file (a corrupted page, a truncated store) is the user's, not navopt's."""
        try:
            yield
        except sqlite3.DatabaseError as exc:
            raise StudyError(f"{self.path}: damaged study store (SQLite: {exc})") from None

    @staticmethod
    def _connect(path: Path, readonly: bool) -> sqlite3.Connection:
        target = f"{path.resolve().as_uri()}?mode=ro" if readonly else path
        try:
            conn = sqlite3.connect(target, uri=readonly, isolation_level=None, timeout=30)
            conn.row_factory = sqlite3.Row
            if not readonly:
                conn.execute("PRAGMA journal_mode=WAL")
                conn.execute("PRAGMA synchronous=NORMAL")  # durable across a killed process
            conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
        except sqlite3.DatabaseError as exc:
            raise StudyError(f"{path}: not a navopt study store (SQLite: {exc})") from None
        return conn

    @classmethod
    def read(cls, path: str | os.PathLike) -> StudyStore:
        path = Path(path)
        if not path.is_file():
            raise StudyError(f"{path}: no such study store")
        conn = cls._connect(path, readonly=True)
        store = cls(path, conn)
        with store._damage_is_bad_input():
            stored = store._study_row()
        if stored is None:
            conn.close()
            raise StudyError(f"{path}: not a navopt study store (no study table)")
        return store

    @classmethod
    def create_or_resume(cls, path: str | os.PathLike, definition: StudyDefinition) -> StudyStore:
        """Open `path` for `definition`: create it, or check that it holds the same study
        (raising StudyError naming what differs) and record a grown run count."""
        path = Path(path)
        if not path.parent.exists():
            raise StudyError(f"{path}: folder {path.parent} does not exist")
        _refuse_foreign(path)
        lock = _lock_store(path)
        try:
            conn = cls._connect(path, readonly=False)
            store = cls(path, conn, lock)
            with store._damage_is_bad_input():
                store._open_for(definition)
            return store
        except BaseException:
            _unlock_store(lock)
            raise

    def _open_for(self, definition: StudyDefinition) -> None:
        path, conn = self.path, self.conn
        stored = self._study_row()
        if stored is None:
            _refuse_foreign_tables(conn, path)
            conn.executescript(_SCHEMA)
            self._write_definition(definition)
            return
        differences = _differences(stored, definition)
        if differences:
            raise StudyError(
                f"{path} holds a different study; refusing to mix them "
                f"({'; '.join(differences)}). Use another --store file."
            )
        if stored["schema_version"] < SCHEMA_VERSION:
            with self._transaction():
                for version in range(stored["schema_version"], SCHEMA_VERSION):
                    for statement in filter(str.strip, _UPGRADES[version].split(";")):
                        conn.execute(statement)
                conn.execute(f"UPDATE study SET schema_version = {SCHEMA_VERSION}")
        if definition.runs > stored["runs"]:
            conn.execute(
                "UPDATE study SET runs = ?, updated_at = ? WHERE id = 1",
                (definition.runs, _now()),
            )

    def _study_row(self) -> dict[str, Any] | None:
        try:
            row = self.conn.execute("SELECT * FROM study WHERE id = 1").fetchone()
        except sqlite3.OperationalError:
            return None
        if row is None:
            return None
        data = dict(row)
        if data["schema_version"] not in range(1, SCHEMA_VERSION + 1):
            raise StudyError(
                f"{self.path}: store schema version {data['schema_version']}, this navopt "
                f"reads versions 1 to {SCHEMA_VERSION}"
            )
        data.setdefault("planners", "{}")  # version 1: algorithms only
        data.setdefault("stall_tolerance", 0.0)  # versions 1 and 2: no tolerance
        data.setdefault("problems", "{}")  # versions 1 to 4: scenarios' own queries only
        for key in ("scenarios", "algorithms", "options", "planners", "problems"):
            data[key] = self._parsed(data[key], f"study.{key}")
        return data

    def _parsed(self, text, where: str):
        """A JSON value stored in the store, or a StudyError naming the store and where."""
        try:
            return json.loads(text)
        except (TypeError, ValueError, RecursionError) as exc:  # RecursionError: deep nesting
            why = limits.shown_text(str(exc))
            raise StudyError(f"{self.path}: {where}: not valid JSON ({why})") from None

    def _write_definition(self, d: StudyDefinition) -> None:
        scenarios = [
            {"name": s.name, "sha256": scenario_hash(s), "spec": s.to_dict()} for s in d.scenarios
        ]
        now = _now()
        values = {
            "id": 1,
            "schema_version": SCHEMA_VERSION,
            "navopt_version": d.navopt_version,
            "scenarios": json.dumps(scenarios),
            "algorithms": json.dumps(list(d.algorithms)),
            "runs": d.runs,
            "options": json.dumps(d.options, sort_keys=True),
            "planners": json.dumps(d.planners),  # in the order given: the report keeps it
            "problems": json.dumps(d.problems, sort_keys=True),
            **d.stop.to_dict(),  # max_evals, stall_generations, max_generations, stall_tolerance
            "created_at": now,
            "updated_at": now,
        }
        self.conn.execute(
            f"INSERT INTO study ({', '.join(values)}) VALUES ({', '.join(['?'] * len(values))})",
            tuple(values.values()),
        )

    # -- reading -------------------------------------------------------------------------------

    @property
    def study(self) -> dict[str, Any]:
        """The study row: scenarios ([{name, sha256, spec}]), algorithms, runs, options,
        planners ({name: {options, budget, clearance}}), ..."""
        with self._damage_is_bad_input():
            return self._study_row()

    def scenarios(self) -> dict[str, Scenario]:
        """The study's scenarios by name, rebuilt from the copies the store keeps."""
        return {
            s["name"]: Scenario.from_dict(s["spec"], source=f"{self.path} ({s['name']})")
            for s in self.study["scenarios"]
        }

    def done(self, include_failed: bool = True) -> set[RunKey]:
        sql = "SELECT scenario, algorithm, run FROM runs"
        if not include_failed:
            sql += " WHERE status = 'ok'"
        with self._damage_is_bad_input():
            return {RunKey(*row) for row in self.conn.execute(sql)}

    def rows(self, *, with_result: bool = False) -> list[dict[str, Any]]:
        """Every stored run as a dict of its columns (the result JSON parsed, if asked); a value
        that no navopt wrote (text in a number's column, a result that is not a JSON object)
        is a StudyError naming the run."""
        cols = list(COLUMN_NAMES if with_result else COLUMN_NAMES[:-1])
        with self._damage_is_bad_input():
            present = {r["name"] for r in self.conn.execute("PRAGMA table_info(runs)")}
            if "kind" not in present:  # a version-1 store, read-only: algorithm runs only
                cols[cols.index("kind")] = "'algorithm' AS kind"
            for name in ("anytime", "hypervolume"):  # versions 1-3 and 1-4, read-only
                if name not in present:
                    cols[cols.index(name)] = f"NULL AS {name}"
            stored = self.conn.execute(
                f"SELECT {', '.join(cols)} FROM runs ORDER BY scenario, algorithm, run"
            ).fetchall()
        return [self._checked(dict(row), with_result) for row in stored]

    def _checked(self, data: dict[str, Any], with_result: bool) -> dict[str, Any]:
        run = f"run {data['scenario']}/{data['algorithm']}/{data['run']}"
        for name in NUMERIC_COLUMNS:
            value = data.get(name)
            if value is not None and not isinstance(value, int | float):
                raise StudyError(f"{self.path}: {run}: {name}: not a number ({value!r:.40})")
        if with_result and data["result"] is not None:
            data["result"] = self._parsed(data["result"], f"{run}: result")
            if not isinstance(data["result"], dict):
                raise StudyError(f"{self.path}: {run}: result: not a JSON object")
            # Stored as json.dumps wrote it (d_min inf where no obstacle is in sight): checked
            # as a result file holds it, inf as null.
            check_result(strict(data["result"]), f"{self.path}: {run}: result", StudyError)
            if data["kind"] == "algorithm" and data["result"].get("params") is None:
                raise StudyError(f"{self.path}: {run}: result: params: missing")
        for name in ("anytime", "hypervolume"):
            if data[name] is not None:
                data[name] = self._parsed(data[name], f"{run}: {name}")
        return data

    def failed(self) -> int:
        """How many runs are stored as failed."""
        with self._damage_is_bad_input():
            sql = "SELECT count(*) FROM runs WHERE status = 'failed'"
            return self.conn.execute(sql).fetchone()[0]

    # -- writing -------------------------------------------------------------------------------

    def put(self, row: Mapping[str, Any]) -> None:
        """Store one finished run in its own transaction. An existing "ok" row is never
        replaced; a "failed" one is (its run was retried)."""
        with self._damage_is_bad_input(), self._transaction():
            self.conn.execute(_PUT_SQL, [row.get(c) for c in COLUMN_NAMES])
            self.conn.execute("UPDATE study SET updated_at = ? WHERE id = 1", (_now(),))

    @contextlib.contextmanager
    def _transaction(self):
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise
        self.conn.execute("COMMIT")

    def close(self) -> None:
        with contextlib.suppress(sqlite3.Error):
            self.conn.close()
        _unlock_store(self._lock)
        self._lock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _differences(stored: dict[str, Any], d: StudyDefinition) -> list[str]:
    out = []
    have = {s["name"]: s["sha256"] for s in stored["scenarios"]}
    want = {s.name: scenario_hash(s) for s in d.scenarios}
    if set(have) != set(want):
        out.append(
            f"scenarios: store has {', '.join(sorted(have))}, requested {', '.join(sorted(want))}"
        )
    else:
        changed = sorted(n for n in have if have[n] != want[n])
        if changed:
            out.append(
                f"scenario contents differ for {', '.join(changed)} (SHA-256 of the scenario JSON)"
            )
    out += _named_differences(
        "planners", "definition of planner", list(stored["planners"]), stored["planners"],
        d.planners,
    )  # fmt: skip
    out += _named_differences(
        "algorithms", "options of", stored["algorithms"], stored["options"], d.options
    )
    out += _named_differences(
        "problems", "map-level problem of", list(stored["problems"]), stored["problems"],
        d.problems,
    )  # fmt: skip
    requested = {**d.stop.to_dict(), "navopt_version": d.navopt_version}
    for key, value in requested.items():
        if stored[key] != value:
            out.append(f"{key}: store has {stored[key]}, requested {value}")
    return out


def _named_differences(kind, what, have, stored, requested) -> list[str]:
    """The names of `kind` the store `have`s against the `requested` ones (name → definition);
    if they agree, each name whose canonical definition differs (`what` NAME: ...)."""
    if sorted(have) != sorted(requested):
        return [
            f"{kind}: store has {', '.join(have) or 'none'}, "
            f"requested {', '.join(requested) or 'none'}"
        ]
    return [
        f"{what} {name}: store has {stored.get(name, {})}, requested {requested[name]}"
        for name in sorted(requested)
        if canonical_json(stored.get(name, {})) != canonical_json(requested[name])
    ]


def _refuse_foreign(path: Path) -> None:
    """Refuse a file that is not a navopt store before anything changes it or appears beside
    it (the lock, WAL mode and its -wal and -shm files): its header, then its tables, read
    only. A file already in WAL mode is checked once open, as a navopt store is one."""
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISREG(mode):
        raise StudyError(f"{path}: not a regular file, so not a navopt study store")
    with open(path, "rb") as handle:
        header = handle.read(100)
    if not header:
        return  # an empty file: SQLite makes it a new database
    if len(header) < 100 or not header.startswith(SQLITE_HEADER):
        raise StudyError(f"{path}: not a navopt study store (not an SQLite database)")
    if header[18] == 2:  # the file format's "WAL" read version
        return
    try:
        conn = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
    except sqlite3.Error as exc:
        raise StudyError(f"{path}: not a navopt study store (SQLite: {exc})") from None
    try:
        _refuse_foreign_tables(conn, path)
    except sqlite3.DatabaseError as exc:
        raise StudyError(f"{path}: not a navopt study store (SQLite: {exc})") from None
    finally:
        conn.close()


def _refuse_foreign_tables(conn: sqlite3.Connection, path: Path) -> None:
    """An SQLite file with tables navopt did not make is someone else's: never written."""
    tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    if tables - NAVOPT_TABLES:
        raise StudyError(f"{path}: an SQLite file that is not a navopt study store")


def _lock_store(path: Path):
    """An advisory lock on `<store>.lock` so two drivers never write one store (released by
    the OS even when the driver is killed). None where fcntl does not exist."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        return None
    handle = open(f"{path}.lock", "a+")  # noqa: SIM115 - held for the store's lifetime
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        raise StudyError(f"{path} is in use by another running study") from None
    return handle


def _unlock_store(handle) -> None:
    if handle is not None:
        handle.close()


def row_from_reply(
    key: RunKey, kind: str, reply: Mapping[str, Any], attempts: int
) -> dict[str, Any]:
    """The store row of a worker's reply (`run_task`) for the run `key` of this `kind`."""
    row: dict[str, Any] = {
        "scenario": key.scenario,
        "algorithm": key.algorithm,
        "run": key.run,
        "kind": kind,
        "seed": key.seed,
        "status": reply.get("status", "failed"),
        "attempts": attempts,
        "error": reply.get("error"),
        "worker": reply.get("worker"),
        "finished_at": _now(),
        "result": None,
    }
    result = reply.get("result")
    if row["status"] == "ok" and result is not None:
        if result.get("seed") != key.seed or result.get("scenario") != key.scenario:
            row["status"] = "failed"
            row["error"] = "the worker returned a result for another run"
            return row
        if kind == "algorithm":  # a planner has no fitness, field parameters or generations
            row["fitness"] = result["fitness"]
            row.update({name: result["params"][name] for name in PARAM_NAMES})
            row.update({name: result["objectives"][name] for name in OBJECTIVE_NAMES})
            row["evaluations"] = result["evaluations"]
            row["generations"] = result["generations"]
            row["anytime"] = json.dumps(anytime(result["history"]))
            if result.get("hypervolume") is not None:
                row["hypervolume"] = json.dumps(result["hypervolume"])
        row["reached"] = int(bool(result["reached"]))
        row["collision"] = int(bool(result["collision"]))
        row.update({f"metric_{m}": _real(result["metrics"].get(m)) for m in METRIC_NAMES})
        row["time_s"] = result["time_s"]  # a planner's: its planning time
        row["stop_reason"] = result.get("stop_reason", result.get("status"))  # a planner's word
        row["result"] = json.dumps(result)
    elif row["status"] == "ok":
        row["status"] = "failed"
        row["error"] = "the worker returned no result"
    return row


def _real(value):
    """SQLite has no inf; store a non-finite metric (d_min with no obstacle) as NULL."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def load_rows(store: str | os.PathLike, *, with_result: bool = False) -> list[dict[str, Any]]:
    """Every run of a study store as dicts of its columns."""
    with StudyStore.read(store) as db:
        return db.rows(with_result=with_result)
