"""The package's layout: no import circle between navopt's modules (every import counts, the
lazy ones inside functions too; only `if TYPE_CHECKING:` blocks, which never run, are left out),
and no module but the model's own and the registry names a model.

Run `python tests/test_layout.py` to print the module graph."""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "navopt"


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _runtime_nodes(tree: ast.AST):
    """Every node but those under `if TYPE_CHECKING:`."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            stack.extend(node.orelse)
            continue
        yield node
        stack.extend(ast.iter_child_nodes(node))


def import_graph() -> dict[str, set[str]]:
    """navopt module -> the navopt modules it imports. `from a import b` imports a.b when that is a
    module, else a; a package's own __init__ is not counted as imported by its submodules."""
    files = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {name: set() for name in files}
    for name, path in files.items():
        for node in _runtime_nodes(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [
                    f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in files else node.module
                    for a in node.names
                ]
            else:
                continue
            graph[name] |= {t for t in targets if t in files and t != name}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle as a list of modules, or None."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_there_is_no_import_circle():
    assert find_cycle(import_graph()) is None, " -> ".join(find_cycle(import_graph()))


def test_the_cycle_finder_finds_a_circle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_only_the_models_and_their_registry_name_a_model():
    """No module branches on a model's name: they ask the scenario's model (navopt.models)."""
    allowed = {PACKAGE / "models" / "__init__.py", PACKAGE / "models" / "guided.py",
               PACKAGE / "models" / "paper.py"}  # fmt: skip
    named = re.compile(r"""["'](paper|guided)["']""")
    offenders = [
        f"{path.relative_to(PACKAGE.parent)}:{k}"
        for path in PACKAGE.rglob("*.py")
        if path not in allowed
        for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if named.search(line)
    ]
    assert offenders == []


if __name__ == "__main__":
    for name, targets in sorted(import_graph().items()):
        print(name, "->", ", ".join(sorted(targets)) or "-")
    cycle = find_cycle(import_graph())
    print("import circle:", " -> ".join(cycle) if cycle else "none")
    sys.exit(1 if cycle else 0)


def test_every_subpackage_is_installed():
    """pyproject lists the packages setuptools installs by name: a subpackage missing there is
    absent from a plain `pip install .` (the README's first command) though the tests, run from
    the source tree, pass."""
    pyproject = (PACKAGE.parent / "pyproject.toml").read_text(encoding="utf-8")
    listed = set(
        re.findall(r'"(navopt(?:\.\w+)*)"', pyproject.split("packages = [", 1)[1].split("]")[0])
    )
    found = {module_name(p) for p in PACKAGE.rglob("__init__.py")}
    assert found <= listed, sorted(found - listed)
