"""The package layout: modeling/ is the robot's mathematics and imports only downward (no cycle, function-level
imports included), and the file-format readers live in importers/, which modeling/ never imports."""
from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _imports(package: str) -> dict[str, set[str]]:
    """module -> the modules of the same package it imports, anywhere in its body."""
    out: dict[str, set[str]] = {}
    for path in sorted((REPO / package).glob("*.py")):
        name = path.stem
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                if node.module:
                    deps.add(node.module.split(".")[0])
                else:
                    deps.update(alias.name for alias in node.names)
        out[name] = deps - {name}
    return out


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}

    def visit(node: str, path: list[str]) -> list[str] | None:
        state[node] = 1
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == 1:
                return path + [node, dep]
            if dep not in state:
                found = visit(dep, path + [node])
                if found:
                    return found
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node, [])
            if found:
                return found
    return None


def test_modeling_imports_only_downward():
    graph = _imports("modeling")
    assert {"spec", "fields", "variables", "interface", "ranges", "reader"} <= set(graph)
    assert _cycle(graph) is None, " -> ".join(_cycle(graph) or [])


def test_the_caspr_reader_is_not_part_of_modeling():
    assert not list((REPO / "modeling").glob("caspr*.py"))
    assert (REPO / "importers" / "caspr_xml.py").is_file()
    for path in (REPO / "modeling").glob("*.py"):
        assert "importers" not in path.read_text(encoding="utf-8"), path
