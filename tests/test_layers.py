"""The layer order of CONTRIBUTING.md: no module imports from a layer above its own, and no package's modules
import each other in a circle. Read with ``ast`` from the source (nothing is imported)."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "viden"

LAYERS = [  # bottom first; a module may import its own layer and the ones below
    {"geometry", "camera", "keys", "detection", "scan", "scanmemory", "demofile", "trusted", "video", "viewer"}
    | {"runfolder", "errors"},
    {"sim"},
    {"demos"},
    {"data"},
    {"models"},
    {"deploy", "training"},
    {"evaluation"},
    {"cli", "apps"},
]
LAYER = {part: i for i, parts in enumerate(LAYERS) for part in parts}


def _module(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _imports(path: Path, module: str) -> set[str]:
    """Every viden module ``path`` imports, anywhere in it (also inside functions and TYPE_CHECKING blocks)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("viden")}
        elif isinstance(node, ast.ImportFrom):
            assert not node.level, f"{module}: relative import (the project imports absolutely)"
            base = node.module or ""
            if base.startswith("viden"):
                out |= {base} | {f"{base}.{a.name}" for a in node.names}
    return out


def _graph() -> dict[str, set[str]]:
    files = {_module(p): p for p in SRC.rglob("*.py")}
    return {m: {i for i in _imports(p, m) if i in files} for m, p in files.items()}


def _layer(module: str) -> int | None:
    parts = module.split(".")
    return LAYER.get(parts[1]) if len(parts) > 1 else None


def test_every_module_has_a_layer():
    assert {m for m in _graph() if m != "viden" and _layer(m) is None} == set()


def test_no_module_imports_from_a_layer_above_it():
    bad = sorted(
        f"{m} (layer {_layer(m)}) imports {i} (layer {_layer(i)})"
        for m, imports in _graph().items()
        for i in imports
        if m != "viden" and _layer(i) is not None and _layer(i) > _layer(m)
    )
    assert bad == []


def test_no_circle_of_imports_inside_a_package():
    graph = _graph()
    circles = []

    def visit(node: str, path: list[str]) -> None:
        for nxt in graph[node]:
            same_package = nxt.rsplit(".", 1)[0] == node.rsplit(".", 1)[0]
            if not same_package:
                continue
            if nxt in path:
                circles.append(" -> ".join([*path[path.index(nxt) :], nxt]))
            elif len(path) < 12:
                visit(nxt, [*path, nxt])

    for m in graph:
        visit(m, [m])
    assert sorted(set(circles)) == []


def test_the_checker_sees_a_violation(tmp_path):
    """A known answer: the checker finds the imports of a module written to break the order."""
    module = "viden.sim.example"
    path = tmp_path / "example.py"
    path.write_text("def f():\n    from viden.data.windows import WindowConfig\nfrom viden.geometry import to_body\n")
    found = _imports(path, module)
    assert {"viden.data.windows", "viden.geometry"} <= found
    assert _layer("viden.data.windows") > _layer(module)
