"""navopt.limits: the bounded readers (regular files only, size, JSON depth, integer digits,
finite numbers), the limits' variables, and messages that never show a user's value unbounded."""

from __future__ import annotations

import json
import math
import os
import signal
import time
from pathlib import Path

import pytest

from navopt import limits
from navopt.importers.base import MapError
from navopt.scenario import ScenarioError


@pytest.fixture(autouse=True)
def _alarm():
    """A reader that blocks (a FIFO read) fails the test instead of hanging it."""
    signal.alarm(20)
    yield
    signal.alarm(0)


def refused(path, *fragments, error=ScenarioError, **kw) -> str:
    with pytest.raises(error) as info:
        limits.load_json(path, error, **kw)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_json_depth_counts_levels_outside_strings():
    assert limits.json_depth('{"a": [1, [2, {"b": 3}]]}') == 4
    assert limits.json_depth('["[[[[", "\\"]]]{{{", {}]') == 2  # brackets in strings, escapes
    assert limits.json_depth("3") == 0


def test_deep_nesting_is_refused_before_parsing(tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    begin = time.perf_counter()
    refused(deep, "nesting depth: 100,000 levels", "limit of 64", "NAVOPT_MAX_JSON_DEPTH")
    assert time.perf_counter() - begin < 2


def test_depth_limit_is_raised_by_its_variable(tmp_path, monkeypatch):
    nested = tmp_path / "nested.json"
    nested.write_text("[" * 100 + "]" * 100)
    refused(nested, "100 levels")
    monkeypatch.setenv("NAVOPT_MAX_JSON_DEPTH", "200")
    assert limits.json_depth(nested.read_text()) == 100
    assert limits.load_json(nested, ScenarioError) is not None


def test_a_bad_limit_setting_is_the_callers_error(tmp_path, monkeypatch):
    good = tmp_path / "good.json"
    good.write_text("{}")
    for raw in ("lots", "-3", "nan", "0"):
        monkeypatch.setenv("NAVOPT_MAX_JSON_DEPTH", raw)
        with pytest.raises(MapError, match="NAVOPT_MAX_JSON_DEPTH=.*must be a positive number"):
            limits.load_json(good, MapError)


def test_huge_integers_are_refused_and_long_ones_read(tmp_path):
    big = tmp_path / "big.json"
    big.write_text('{"max_steps": ' + "9" * 5000 + "}")
    refused(big, "an integer: 5,000 digits", "limit of 20", "NAVOPT_MAX_INT_DIGITS")
    big.write_text('{"max_steps": -' + "9" * 20 + "}")
    assert limits.load_json(big, ScenarioError) == {"max_steps": -int("9" * 20)}


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e999"])
def test_non_finite_numbers(tmp_path, literal):
    file = tmp_path / "x.json"
    file.write_text(f"[1.5, {literal}]")
    refused(file, "finite")
    value = limits.load_json(file, ScenarioError, finite=False)[1]  # the schema's to refuse
    assert not math.isfinite(value)


@pytest.mark.parametrize("finite", [True, False])
def test_a_key_twice_in_an_object_is_refused(tmp_path, finite):
    """json.loads keeps the last value silently: a second "params" replaced the first."""
    file = tmp_path / "x.json"
    file.write_text('{"a": 1, "b": [{"c": 2, "c": 3}]}')
    assert refused(file, finite=finite) == f"{file}: duplicate key 'c'"
    file.write_text('{"a": {"c": 2}, "b": [{"c": 3}]}')  # the same key in two objects
    assert limits.load_json(file, ScenarioError, finite=finite) == {"a": {"c": 2}, "b": [{"c": 3}]}


def test_invalid_json_names_line_and_column(tmp_path):
    file = tmp_path / "x.json"
    file.write_text('{"a":\n  [1, 2,,]}')
    refused(file, "invalid JSON at line 2 column")


def test_file_size_limit(tmp_path, monkeypatch):
    file = tmp_path / "x.json"
    file.write_text(json.dumps(list(range(100))))
    monkeypatch.setenv("NAVOPT_MAX_FILE_BYTES", "100")
    refused(file, "file size", "over the limit of 100", "NAVOPT_MAX_FILE_BYTES")
    monkeypatch.delenv("NAVOPT_MAX_FILE_BYTES")
    assert limits.load_json(file, ScenarioError) == list(range(100))


def test_a_fifo_is_refused_unread(tmp_path):
    fifo = tmp_path / "scenario.json"
    os.mkfifo(fifo)
    begin = time.perf_counter()
    refused(fifo, "cannot read file: it is a FIFO, not a regular file")
    with pytest.raises(MapError, match="a FIFO"):
        limits.read_bytes(fifo, MapError)
    assert time.perf_counter() - begin < 1


def test_devices_and_directories_are_refused(tmp_path):
    refused(Path("/dev/zero"), "a character device")  # an endless read, were it read
    refused(tmp_path, "a directory")
    refused(tmp_path / "absent.json", "cannot read file: No such file")


def test_not_utf8(tmp_path):
    file = tmp_path / "x.json"
    file.write_bytes(b'{"name": "\xff"}')
    refused(file, "not a UTF-8 text file")


def test_shown_is_bounded_even_for_shared_structure():
    bomb = ["x"] * 9
    for _ in range(9):
        bomb = [bomb] * 9  # 9^10 leaves: what a YAML alias bomb expands to
    begin = time.perf_counter()
    text = limits.shown(bomb)
    assert len(text) < 200 and time.perf_counter() - begin < 0.1
    assert len(limits.shown("y" * 10**6)) < 60


def test_shown_text_escapes_control_characters_and_cuts_the_middle():
    assert limits.shown_text("a\nb\x1b[31m") == "a\\nb\\x1b[31m"
    long = limits.shown_text("a" * 300 + "b" * 300)
    assert long.startswith("a" * 100) and long.endswith("b" * 100) and len(long) == 203


def test_every_limit_is_documented():
    docs = (Path(__file__).resolve().parents[1] / "docs" / "import.md").read_text()
    for limit in limits.ALL.values():
        assert limit.variable in docs and f"{limit.default:,}" in docs
