"""No import cycle inside ``addon/``: every relative import, at module level or inside a
function, read from the source (no bpy needed), forms a graph without cycles.

A cycle means two modules each need the other: the layers are the UI (panels, operators,
properties) on top of the services, and the services never reach back up.
"""
from __future__ import annotations

import ast
from pathlib import Path

ADDON = Path(__file__).resolve().parents[1] / "addon"


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(root: Path = ADDON) -> dict[str, set[str]]:
    """``{module: the add-on modules it imports}`` from every ``from .x import y`` in ``root``."""
    modules = {_module_name(path, root): path for path in root.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        found = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if not isinstance(node, ast.ImportFrom) or not node.level:
                continue
            base = package[: len(package) - (node.level - 1)]
            target = ".".join(base + ([node.module] if node.module else []))
            for alias in node.names:
                child = f"{target}.{alias.name}"
                found.add(child if child in modules else target)
        graph[name] = {target for target in found if target in modules and target != name}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a path ``[a, b, ..., a]``, or None."""
    state: dict[str, int] = {}          # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for target in sorted(graph[node]):
            if state.get(target) == 1:
                return path[path.index(target):] + [target]
            if target not in state and (cycle := visit(target)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_the_walk_finds_a_cycle_when_there_is_one(tmp_path):
    package = tmp_path / "addon"
    (package / "services").mkdir(parents=True)
    (package / "__init__.py").write_text("", encoding="utf-8")
    (package / "properties.py").write_text("from .services import character\n", encoding="utf-8")
    (package / "services" / "__init__.py").write_text("", encoding="utf-8")
    (package / "services" / "character.py").write_text("def f():\n    from ..properties import X\n",
                                                        encoding="utf-8")
    cycle = find_cycle(import_graph(package))
    assert cycle == ["addon.properties", "addon.services.character", "addon.properties"]


def test_no_import_cycle_inside_the_add_on():
    graph = import_graph()
    assert len(graph) > 20 and "addon.services.character" in graph["addon.services.panel"]
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)
