"""Plugins: entry points in the groups `navopt.algorithms` (the default) and `navopt.planners`.

One mechanism serves both groups; every function takes the group as its last argument.
Finding and loading are separate steps. `find_plugins` reads installed packages' metadata only
(no plugin is imported) and is cached; `load_plugin` imports one plugin when it is used. A
plugin that fails to import or is not callable is reported as broken with its reason and never
stops the others. Two entry points with one name are resolved: navopt's own wins, otherwise
the first distribution by name. Loading a name that shadows others gives one
`ShadowedPluginWarning` (`shadow_note`: which package wins), and `navopt algos` shows the note.

An algorithm plugin is a callable that, called with keyword options, returns a pymoo
`Algorithm`. It may carry two attributes (set by the `plugin` decorator): `multi_objective`
(default False) and `description` (default: the first line of its docstring). A planner plugin
is a callable that, called with keyword options, returns a planner (navopt.planners).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from importlib.metadata import EntryPoint, entry_points

from navopt import limits

GROUP = "navopt.algorithms"
PLANNERS = "navopt.planners"
# What a plugin of each group is called in messages.
KINDS = {GROUP: "algorithm", PLANNERS: "planner"}


class PluginError(ValueError):
    """A plugin name that is unknown, or whose plugin cannot be loaded or called."""


class ShadowedPluginWarning(UserWarning):
    """A plugin is used whose name other packages also register (`shadow_note` says which)."""


def plugin(*, multi_objective: bool = False, description: str | None = None):
    """Mark an algorithm factory with what navopt needs to know about it."""

    def mark(factory: Callable) -> Callable:
        factory.multi_objective = multi_objective
        if description is not None:
            factory.description = description
        return factory

    return mark


@dataclass(frozen=True)
class FoundPlugin:
    """An entry point that has been found but not imported."""

    name: str
    target: str  # "module:attribute"
    package: str
    version: str
    shadows: tuple[str, ...] = ()  # packages whose entry point of this name was shadowed
    group: str = GROUP

    @property
    def kind(self) -> str:
        return KINDS[self.group]

    def entry_point(self) -> EntryPoint:
        return EntryPoint(self.name, self.target, self.group)


@dataclass(frozen=True)
class LoadedPlugin:
    found: FoundPlugin
    factory: Callable
    multi_objective: bool
    description: str

    @property
    def name(self) -> str:
        return self.found.name

    def build(self, options: dict):
        """The plugin's algorithm (or planner) for `options`; raises PluginError if it rejects
        them."""
        try:
            return self.factory(**options)
        except (TypeError, ValueError) as exc:
            # Bounded: a user's value (or a plugin's message quoting it) may be any length.
            raise PluginError(
                f"{self.found.kind} {self.name!r} rejected its options {limits.shown(options)}: "
                f"{limits.shown_text(str(exc))}"
            ) from exc


# (group, name) of the shadowed names warned about since their group's last discovery
_warned: set[tuple[str, str]] = set()


@cache
def find_plugins(group: str = GROUP) -> dict[str, FoundPlugin]:
    """Every plugin registered in `group` by name, from metadata alone."""
    _warned.difference_update({w for w in _warned if w[0] == group})
    by_name: dict[str, list[FoundPlugin]] = {}
    seen = set()
    for ep in entry_points(group=group):
        dist = ep.dist
        package = dist.metadata["Name"] if dist is not None else "?"
        key = (ep.name, ep.value, package)
        if key in seen:  # the same distribution seen twice on sys.path
            continue
        seen.add(key)
        version = dist.version if dist is not None else "?"
        by_name.setdefault(ep.name, []).append(
            FoundPlugin(ep.name, ep.value, package, version, group=group)
        )
    found = {}
    for name, candidates in sorted(by_name.items()):
        candidates.sort(key=lambda f: (f.package != "navopt", f.package))
        winner, *others = candidates
        if others:
            shadowed = tuple(f"{f.package} ({f.target})" for f in others)
            winner = FoundPlugin(**{**winner.__dict__, "shadows": shadowed})
        found[name] = winner
    return found


def load_plugin(name: str, group: str = GROUP) -> LoadedPlugin:
    """Import and check one plugin; raises PluginError if it is unknown or broken."""
    kind = KINDS[group]
    found = find_plugins(group)
    if name not in found:
        known = ", ".join(sorted(found)) or "none"
        raise PluginError(f"unknown {kind} {name!r} (registered: {known})")
    spec = found[name]
    if spec.shadows and (group, name) not in _warned:  # once per name and discovery
        _warned.add((group, name))
        warnings.warn(shadow_note(spec), ShadowedPluginWarning, stacklevel=2)
    try:
        factory = spec.entry_point().load()
    except Exception as exc:  # a plugin may fail in any way; report it, never crash
        raise PluginError(
            f"{kind} {name!r} from {spec.package} is broken: cannot load {spec.target}: "
            f"{type(exc).__name__}: {exc}"
        ) from exc
    if not callable(factory):
        raise PluginError(
            f"{kind} {name!r} from {spec.package} is broken: {spec.target} is not callable"
        )
    doc = (getattr(factory, "__doc__", None) or "").strip()
    description = getattr(factory, "description", None) or (doc.splitlines()[0] if doc else "")
    return LoadedPlugin(
        found=spec,
        factory=factory,
        multi_objective=bool(getattr(factory, "multi_objective", False)),
        description=description,
    )


def shadow_note(spec: FoundPlugin) -> str:
    """One line saying which package's entry point a shadowed name resolves to."""
    return (
        f"{spec.kind} {spec.name!r} is registered by {spec.package} and by "
        f"{', '.join(spec.shadows)}; navopt uses {spec.package}'s ({spec.target})"
    )


def survey(group: str = GROUP) -> list[LoadedPlugin | tuple[FoundPlugin, str]]:
    """Every plugin of `group` loaded, or (found, reason) for a broken one; for `navopt algos`."""
    out: list[LoadedPlugin | tuple[FoundPlugin, str]] = []
    for name, spec in find_plugins(group).items():
        try:
            out.append(load_plugin(name, group))
        except PluginError as exc:
            out.append((spec, str(exc)))
    return out
