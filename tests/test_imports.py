"""Imports flow one way: the package's module graph has no cycle.

Every ``import`` of a pymgran module in every module of the package counts,
including the ones inside functions (they hide a cycle from Python, not from a
reader). ``from .x import name`` counts as an import of ``x.name`` when that is
a module, else of ``x``; a package's ``__init__`` is a node of its own."""

import ast
from pathlib import Path

import pymgran

PACKAGE = Path(pymgran.__file__).parent


def modules(root: Path = PACKAGE) -> dict:
    """dotted name -> (path, is a package)."""
    out = {}
    for p in root.rglob("*.py"):
        parts = list(p.relative_to(root.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_pkg else parts)] = (p, is_pkg)
    return out


def import_graph(mods: dict) -> dict:
    """module -> the pymgran modules it imports anywhere in its source."""
    graph = {}
    for name, (path, is_pkg) in mods.items():
        here = name.split(".") if is_pkg else name.split(".")[:-1]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = here[: len(here) - node.level + 1] if node.level else []
                mod = ".".join(base + ([node.module] if node.module else []))
                for a in node.names:
                    deps.add(f"{mod}.{a.name}" if f"{mod}.{a.name}" in mods else mod)
        graph[name] = {d for d in deps if d in mods and d != name}
    return graph


def cycles(graph: dict) -> list[list[str]]:
    """One cycle (as a closed path) per strongly connected part of more than one module."""
    found, state, stack = [], {}, []

    def visit(v):
        state[v] = "open"
        stack.append(v)
        for w in sorted(graph[v]):
            if state.get(w) == "open":
                found.append(stack[stack.index(w) :] + [w])
            elif w not in state:
                visit(w)
        stack.pop()
        state[v] = "done"

    for v in sorted(graph):
        if v not in state:
            visit(v)
    return found


def test_the_graph_sees_function_level_imports():
    g = {"a": {"b"}, "b": {"a"}, "c": set()}
    assert cycles(g) == [["a", "b", "a"]]
    mods = modules()
    graph = import_graph(mods)
    assert "pymgran.run.simulate" in graph["pymgran.cli"]  # imported inside cmd_run only
    assert "pymgran.run.observers.base" in graph["pymgran.run.observers.rest"]  # relative import


def test_no_import_cycle_in_the_package():
    found = cycles(import_graph(modules()))
    assert not found, "import cycles: " + "; ".join(" -> ".join(c) for c in found)


def test_cli_imports_the_commands_never_the_reverse():
    graph = import_graph(modules())
    assert {"pymgran.study.sweep", "pymgran.study.bench"} <= graph["pymgran.cli"]
    importers = sorted(m for m, deps in graph.items() if "pymgran.cli" in deps)
    assert importers == [], importers
