"""Benchmark suites: named, versioned sets of problem instances shipped as files, so that results
from different machines (and papers) are of the same problems (docs/bench.md).

A suite file `<name>-v<version>.json` lists its instances, each a scenario file beside it (its
model and escape setting inside) or a map-level tuning problem (a map's scenario file and a query
file holding the training and the held-out queries), with the SHA-256 of the instance's canonical
content. Loading checks every hash, so an instance edited under an old version is refused: a
changed instance is a new version of the suite.

In a study store an instance is named `<suite>-v<version>.<instance>`: the store's keys and the
runs' seeds (navopt.study.run_seed) then include the suite's name and version.
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navopt import limits
from navopt.files import write_json
from navopt.scenario import Scenario
from navopt.study.definition import StudyError, canonical_json
from navopt.tuning.queries import FreeSpace

SUITES_DIR = Path(__file__).resolve().parent / "suites"
KINDS = ("scenario", "map-tuning")
# Instances of one suite: each is read and hashed before the first run (2 ms for env2), so
# 100,000 of them sat 200 s and 1 GB before anything ran.
MAX_INSTANCES = 10_000
_NAME = re.compile(r"[a-z0-9][a-z0-9_-]*\Z")
_FILE = re.compile(r"(?P<suite>[a-z0-9][a-z0-9_-]*)-v(?P<version>[1-9][0-9]*)\.json\Z")


class BenchError(StudyError):
    """A suite that cannot be run: unknown, malformed, or an instance that no longer matches its
    recorded hash (bad input, exit 2, as a StudyError)."""


@dataclass(frozen=True)
class Instance:
    """One problem of a suite: a scenario (`kind` "scenario"), or a map and its training and
    held-out queries (`kind` "map-tuning")."""

    name: str  # within the suite
    kind: str
    scenario: Scenario
    training: np.ndarray | None = None  # (n, 2, 2), map-tuning only
    heldout: np.ndarray | None = None

    def content(self) -> dict[str, Any]:
        """What the hash covers: the scenario, and for a map-tuning problem its queries."""
        out: dict[str, Any] = {"kind": self.kind, "scenario": self.scenario.to_dict()}
        if self.kind == "map-tuning":
            out["training"] = self.training.tolist()
            out["heldout"] = self.heldout.tolist()
        return out

    @property
    def sha256(self) -> str:
        """SHA-256 of `content()` as canonical JSON (sorted keys, no spaces)."""
        return hashlib.sha256(canonical_json(self.content()).encode()).hexdigest()

    def problem(self) -> dict[str, Any] | None:
        """The study's record of a map-tuning problem (navopt.study.StudyDefinition.problems)."""
        if self.kind != "map-tuning":
            return None
        return {
            "kind": "map-tuning",
            "training": self.training.tolist(),
            "heldout": self.heldout.tolist(),
        }


@dataclass(frozen=True)
class Suite:
    name: str
    version: int
    description: str
    instances: tuple[Instance, ...]
    source: Path

    @property
    def label(self) -> str:
        """`<name>-v<version>`: the prefix of its instances' names in a store."""
        return f"{self.name}-v{self.version}"

    def study_name(self, instance: Instance) -> str:
        return f"{self.label}.{instance.name}"

    def scenarios(self) -> list[Scenario]:
        """The instances' scenarios under their study names (suite, version, instance)."""
        return [dataclasses.replace(i.scenario, name=self.study_name(i)) for i in self.instances]

    def problems(self) -> dict[str, dict[str, Any]]:
        """The map-tuning problems by study name."""
        return {self.study_name(i): i.problem() for i in self.instances if i.kind == "map-tuning"}


def shipped() -> dict[str, list[Path]]:
    """The suite files shipped in the package, by suite name, oldest version first."""
    found: dict[str, list[tuple[int, Path]]] = {}
    for path in SUITES_DIR.glob("*.json"):
        if m := _FILE.match(path.name):
            found.setdefault(m["suite"], []).append((int(m["version"]), path))
    return {name: [p for _, p in sorted(files)] for name, files in sorted(found.items())}


def resolve(suite: str) -> Path:
    """The file of `suite`: a path to a suite file, `<name>-v<version>` or `<name>` (its newest
    shipped version)."""
    path = Path(suite)
    if path.suffix == ".json" or path.is_file():
        if not path.is_file():
            raise BenchError(f"{suite}: no such suite file")
        return path
    available = shipped()
    if m := re.fullmatch(r"(.+)-v([0-9]+)", suite):
        for candidate in available.get(m[1], []):
            if candidate.name == f"{suite}.json":
                return candidate
    elif suite in available:
        return available[suite][-1]
    names = ", ".join(f"{n} (v{len(files)})" for n, files in available.items())
    raise BenchError(f"unknown suite {suite!r} (shipped: {names or 'none'}; or give a file)")


def load_suite(suite: str | Path) -> Suite:
    """Read and check a suite (`resolve`'s forms); raises BenchError naming the file and the
    field, or the instance whose content no longer matches its recorded hash."""
    path = resolve(str(suite))
    data = limits.load_json(path, BenchError)
    if not isinstance(data, dict):
        raise BenchError(f"{path}: top level must be a JSON object")
    unknown = sorted(set(data) - {"suite", "version", "description", "instances"})
    if unknown:
        raise BenchError(f"{path}: {unknown[0]}: unknown key")
    name, version = data.get("suite"), data.get("version")
    if not (isinstance(name, str) and _NAME.match(name)):
        raise BenchError(f"{path}: suite: a name of lower-case letters, digits, - and _")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise BenchError(f"{path}: version: a positive integer")
    m = _FILE.match(path.name)
    if m and (m["suite"], int(m["version"])) != (name, version):
        raise BenchError(f"{path}: suite and version must match the file's name")
    entries = data.get("instances")
    if not isinstance(entries, list) or not entries:
        raise BenchError(f"{path}: instances: a non-empty list")
    if len(entries) > MAX_INSTANCES:
        many = f"{len(entries):,}, over the limit of {MAX_INSTANCES:,}"
        raise BenchError(f"{path}: instances: {many}")
    instances = [_instance(path, k, entry) for k, entry in enumerate(entries)]
    names = [i.name for i in instances]
    if len(set(names)) != len(names):
        raise BenchError(f"{path}: instances: names must be unique")
    return Suite(name, version, str(data.get("description", "")), tuple(instances), path)


def _instance(path: Path, k: int, entry) -> Instance:
    """Instance `k` of the suite file `path`, its content checked against its recorded hash."""
    instance = _read_instance(path, k, entry)
    if instance.sha256 != entry["sha256"]:
        raise BenchError(
            f"{path}: instances[{k}] ({instance.name}): sha256: the instance's content has "
            f"changed since the suite was made (recorded {entry['sha256'][:12]}…, now "
            f"{instance.sha256[:12]}…); a changed instance is a new version of the suite"
        )
    return instance


def _read_instance(path: Path, k: int, entry) -> Instance:
    where = f"{path}: instances[{k}]"
    if not isinstance(entry, dict):
        raise BenchError(f"{where}: an object")
    allowed = {"name", "kind", "scenario", "queries", "sha256", "note"}
    if unknown := sorted(set(entry) - allowed):
        raise BenchError(f"{where}: {unknown[0]}: unknown key")
    name, kind = entry.get("name"), entry.get("kind", "scenario")
    if not (isinstance(name, str) and _NAME.match(name)):
        raise BenchError(f"{where}: name: lower-case letters, digits, - and _")
    if kind not in KINDS:
        raise BenchError(f"{where}: kind: one of {', '.join(KINDS)}")
    for key in ("scenario", "sha256") + (("queries",) if kind == "map-tuning" else ()):
        if not isinstance(entry.get(key), str):
            raise BenchError(f"{where}: {key}: missing or not a string")
    if kind == "scenario" and "queries" in entry:
        raise BenchError(f"{where}: queries: only a map-tuning instance has queries")
    scenario = Scenario.load(_beside(path, entry["scenario"], f"{where}.scenario"))
    if kind == "scenario":
        return Instance(name=name, kind=kind, scenario=scenario)
    training, heldout = _queries(path, entry["queries"], f"{where}.queries", scenario)
    return Instance(name, kind, scenario, training, heldout)


def _beside(path: Path, relative: str, where: str) -> Path:
    """A file named relative to the suite file, inside its folder."""
    target = (path.parent / relative).resolve()
    if not target.is_relative_to(path.parent.resolve()) or not target.is_file():
        raise BenchError(f"{where}: {relative}: no such file beside the suite file")
    return target


def _queries(path: Path, relative: str, where: str, scenario: Scenario):
    """The training and held-out queries of a map-tuning instance: a JSON object {"training":
    [...], "heldout": [...]} of navopt.tuning.read_queries' JSON lists."""
    file = _beside(path, relative, where)
    data = limits.load_json(file, BenchError)
    if not (isinstance(data, dict) and set(data) == {"training", "heldout"}):
        raise BenchError(f"{file}: expected an object with keys training and heldout")
    out = []
    for part in ("training", "heldout"):
        items = data[part]
        if not (isinstance(items, list) and items):
            raise BenchError(f"{file}: {part}: a non-empty list of [[sx, sy], [gx, gy]] queries")
        pairs = [_pair(item, f"{file}: {part}[{k}]") for k, item in enumerate(items)]
        queries = np.array(pairs, dtype=float).reshape(-1, 2, 2)
        FreeSpace(scenario, 0.0).check(queries, f"{file}: {part}")
        out.append(queries)
    return tuple(out)


def _pair(item, where: str) -> list[list[float]]:
    ok = (
        isinstance(item, list)
        and len(item) == 2
        and all(isinstance(p, list) and len(p) == 2 for p in item)
        and all(isinstance(v, int | float) and not isinstance(v, bool) for p in item for v in p)
    )
    if not ok:
        raise BenchError(f"{where}: expected [[sx, sy], [gx, gy]]")
    return item


def write_suite(path: Path, description: str, entries: list[dict[str, Any]]) -> Suite:
    """Write the suite file `path` (`<name>-v<version>.json`) listing `entries` ({"name",
    "kind", "scenario", and "queries" for a map-tuning problem: files relative to `path`), each
    with its hash; return the suite as read back. For a new suite or a new version only: the
    files of a published version never change."""
    m = _FILE.match(path.name)
    if m is None:
        raise BenchError(f"{path}: a suite file is named <name>-v<version>.json")
    draft = {"suite": m["suite"], "version": int(m["version"]), "description": description}
    listed = []
    for k, item in enumerate(entries):
        instance = _read_instance(path, k, {**item, "sha256": ""})
        listed.append({**item, "sha256": instance.sha256})
    write_json(path, {**draft, "instances": listed})
    return load_suite(path)
