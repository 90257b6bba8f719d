"""Selecting a study's stored rows (`navopt.study.store.load_rows`) for its tables and figures:
the ok runs of one cell, a cell's best run, what kind a name is, whether a run succeeded."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def kind_of(rows, name: str) -> str:
    """ "algorithm" or "planner": the kind the rows record for `name`."""
    return next((r.get("kind", "algorithm") for r in rows if r["algorithm"] == name), "algorithm")


def succeeded(row: Mapping[str, Any]) -> bool:
    """The run reached the goal without a collision."""
    return bool(row["reached"]) and not row["collision"]


def best_run(ok: Sequence[Mapping[str, Any]], kind: str) -> Mapping[str, Any] | None:
    """An algorithm's best run: least fitness. A planner's: its shortest successful path."""
    if kind == "planner":
        ok = [r for r in ok if succeeded(r)]
        return min(ok, key=lambda r: r["metric_length"], default=None)
    return min(ok, key=lambda r: r["fitness"], default=None)


def ok_runs(rows, scenario: str, algorithm: str) -> list[Mapping[str, Any]]:
    """The runs of one cell stored with status "ok"."""
    return [
        r
        for r in rows
        if r["scenario"] == scenario and r["algorithm"] == algorithm and r["status"] == "ok"
    ]


def fitness_of(cell) -> np.ndarray:
    """The fitness of a cell's ok runs."""
    return np.array([r["fitness"] for r in cell if r["status"] == "ok"], dtype=float)
