"""Field models by name: the registry every part of navopt asks for a scenario's model.

Built in: `paper` (navopt.models.paper, eqs. 1-8) and `guided` (navopt.models.guided, a guide
free of local minima). More come from the entry-point group `navopt.models` (the object an entry
point names is a `FieldModel` instance, or a class or callable that makes one with no argument),
or from `register(model)` in the running process. Entry points are found from metadata alone and
imported only when their model is asked for; a broken one is reported, not fatal.
"""

from __future__ import annotations

import importlib
from functools import cache
from importlib.metadata import entry_points

from navopt.models.base import FieldModel

GROUP = "navopt.models"
DEFAULT = "paper"  # a scenario's model when it names none
FOR_MAPS = (
    "guided"  # the model `navopt import` writes: real maps have traps the paper's cannot leave
)
# The built-in models: name -> "module:attribute" of their FieldModel instance.
BUILTIN = {"paper": "navopt.models.paper:MODEL", "guided": "navopt.models.guided:MODEL"}

_registered: dict[str, FieldModel] = {}  # by register(), and every model loaded so far


class ModelError(ValueError):
    """A model name that is unknown, or whose model cannot be loaded."""


@cache
def _entry_points() -> dict[str, str]:
    found = {}
    for ep in entry_points(group=GROUP):
        found.setdefault(ep.name, ep.value)
    return found


def names() -> tuple[str, ...]:
    """Every model name navopt knows, without importing any model."""
    return tuple(dict.fromkeys([*BUILTIN, *_entry_points(), *_registered]))


def register(model: FieldModel) -> FieldModel:
    """Make `model` available by its name in this process (a test's or a script's own model)."""
    if not isinstance(model, FieldModel):
        raise ModelError(f"{model!r} is not a navopt.models.FieldModel")
    _registered[model.name] = model
    return model


def get(name: str) -> FieldModel:
    """The model registered as `name`; raises ModelError if it is unknown or broken."""
    if name in _registered:
        return _registered[name]
    target = BUILTIN.get(name) or _entry_points().get(name)
    if target is None:
        raise ModelError(f"unknown model {name!r} (registered: {', '.join(names())})")
    module, _, attribute = target.partition(":")
    try:
        made = getattr(importlib.import_module(module), attribute)
        model = made if isinstance(made, FieldModel) else made()
    except Exception as exc:  # a plugin may fail in any way; report it, never crash
        raise ModelError(
            f"model {name!r} is broken: cannot load {target}: {type(exc).__name__}: {exc}"
        ) from exc
    if not isinstance(model, FieldModel) or model.name != name:
        raise ModelError(f"model {name!r} is broken: {target} is not a FieldModel named {name!r}")
    _registered[name] = model
    return model


__all__ = ["DEFAULT", "FOR_MAPS", "GROUP", "FieldModel", "ModelError", "get", "names", "register"]
