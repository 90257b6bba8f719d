"""Type checks for algorithm options, shared by the built-in plugins and third-party ones.

Options arrive as keyword arguments from `navopt solve --option KEY=VALUE` (read as JSON, else
as a string) or from Python, so `pop_size=4.0` or `pop_size="abc"` reach a factory as they are.
A factory checks each option where it enters; each check raises `ValueError` with one line that
names the option and the type it expects, which navopt reports as bad input (exit status 2).
`options_text` is how reports and summaries show a set of options.
"""

from __future__ import annotations

from collections.abc import Mapping
from numbers import Integral, Real
from typing import Any

# The largest population an option may ask for: a generation evaluates every member, so a
# larger one would take hours per generation or run out of memory before the first.
MAX_POPULATION = 100_000
# The most Metropolis moves (or restarts) per individual and generation, for the same reason.
MAX_MOVES = 1_000


def integer(
    name: str, value, *, least: int | None = None, most: int | None = None, optional: bool = False
):
    """`value` if it is an integer (not a bool, not 4.0) of at least `least` and at most `most`
    (navopt's limit on a size); None passes when `optional`."""
    if optional and value is None:
        return value
    if (
        isinstance(value, bool)
        or not isinstance(value, Integral)
        or (least is not None and value < least)
    ):
        expected = "an integer" + (f" >= {least}" if least is not None else "")
        raise ValueError(f"{name} must be {_or_null(expected, optional)}, got {value!r}")
    if most is not None and value > most:
        raise ValueError(f"{name} must be at most {most} (navopt's limit), got {value!r}")
    return value


def number(name: str, value, *, optional: bool = False):
    """`value` if it is a real number (an int or a float, not a bool); None passes when
    `optional`. Ranges are the caller's to check, on a value now known to compare."""
    if optional and value is None:
        return value
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ValueError(f"{name} must be {_or_null('a number', optional)}, got {value!r}")
    return value


def text(name: str, value):
    """`value` if it is a string."""
    if not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {value!r}")
    return value


def _or_null(expected: str, optional: bool) -> str:
    return f"{expected} or null" if optional else expected


def options_text(options: Mapping[str, Any]) -> str:
    """Options as `key=value` pairs in key order, or "defaults" for none."""
    return ", ".join(f"{k}={v}" for k, v in sorted(options.items())) or "defaults"
