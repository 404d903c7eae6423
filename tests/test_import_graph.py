"""The engine's modules import one another one way only, and each imports without Blender.

A cycle between modules works until someone moves an import to the top of a file, and it
means neither side can be understood, tested or moved without the other. The graph counts
every relative import in ``mee_addon``, at module level and inside functions (a lazy import
still ties the two modules together), and the package ``__init__`` files each import runs.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest
from conftest import ROOT

PACKAGE = "mee_addon"
ENGINE = ROOT / PACKAGE

#: Cycles known when this test was written, each as its sorted module names, to be broken and
#: then removed from here (empty it, don't add to it); the test fails on any other cycle and
#: on a listed one that has gone. ``runner.py`` and ``stage.py`` look up ``STAGES`` in the
#: package ``__init__`` that imports them.
KNOWN_CYCLES: set[tuple[str, ...]] = set()


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(path): path for path in sorted(ENGINE.rglob("*.py"))}


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _under_type_checking(node: ast.AST, parents: dict[ast.AST, ast.AST]) -> bool:
    while node in parents:
        node = parents[node]
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            return True
    return False


def _imported(name: str) -> set[str]:
    """The engine modules ``name`` imports, directly or as the packages around them."""
    tree = ast.parse(MODULES[name].read_text(encoding="utf-8"))
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    here = name if _is_package(name) else name.rpartition(".")[0]
    targets: set[str] = set()
    for node in ast.walk(tree):
        if _under_type_checking(node, parents):
            continue
        if isinstance(node, ast.Import):
            targets |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.rsplit(".", node.level - 1)[0] if node.level > 1 else here
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            # ``from p import x``: the submodule p.x if there is one, else a name p defines.
            targets |= {f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names}
    found = set()
    for target in targets:
        parts = target.split(".")
        found |= {target} if target in MODULES and target != name else set()
        for end in range(1, len(parts)):  # importing a.b.c runs a and a.b first, unless they enclose us
            package = ".".join(parts[:end])
            if package in MODULES and not (name + ".").startswith(package + "."):
                found.add(package)
    return found


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return components


def _loop(graph: dict[str, set[str]], component: list[str]) -> str:
    """The shortest loop from the component's first module back to it, as ``a -> b -> a``."""
    start, members = component[0], set(component)
    came_from: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for nxt in sorted(graph[node] & members):
                if nxt == start:
                    trail = [node]
                    while trail[-1] != start:
                        trail.append(came_from[trail[-1]])
                    return " -> ".join([*reversed(trail), start])
                if nxt not in came_from:
                    came_from[nxt] = node
                    following.append(nxt)
        frontier = following
    raise AssertionError(f"{component} is not a cycle")


def test_the_engine_modules_import_one_another_without_cycles():
    graph = {name: _imported(name) for name in MODULES}
    found = _cycles(graph)
    new = [f"{', '.join(c)}: {_loop(graph, c)}" for c in found if tuple(c) not in KNOWN_CYCLES]
    assert not new, "import cycles in the engine:\n" + "\n".join(new)
    gone = KNOWN_CYCLES - {tuple(c) for c in found}
    assert not gone, f"these cycles are broken now: remove them from KNOWN_CYCLES: {sorted(gone)}"


def test_the_graph_sees_relative_imports_at_module_and_function_level():
    assert "mee_addon.data" in _imported("mee_addon.bench")  # module level
    assert "mee_addon.tracking.benchmark" in _imported("mee_addon.bench")  # inside a function
    from_tracking = _imported("mee_addon.tracking.benchmark")
    assert {"mee_addon.capture", "mee_addon.capture.video", "mee_addon.synth.demo_clip"} <= from_tracking
    assert "mee_addon.tracking" not in from_tracking  # its own package is imported before it, not by it


@pytest.mark.parametrize("name", sorted(set(MODULES) - {f"{PACKAGE}.__main__"}))  # that one runs the CLI
def test_every_engine_module_imports_without_blender(name):
    importlib.import_module(name)
