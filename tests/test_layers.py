"""Imports point one way: a layer imports only from itself and the layers below it."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "mapcomplete"

# lower number = lower layer
LAYERS: dict[str, int] = {
    "errors": 0,
    "_validation": 0,
    "_io": 0,
    "_registry": 0,
    "_version": 0,
    "grid": 1,
    "mapio": 2,
    "envs": 3,
    "sim": 4,
    "dataset": 5,
    "model": 6,
    "stopping": 7,
    "evaluation": 8,
    "ros2": 9,
    "demo": 9,
    "api": 9,
    "cli": 10,
    "__init__": 10,
    "__main__": 11,
}
TORCH_LIBS = {"torch", "timm", "onnxruntime", "onnx", "torchvision"}


def layer_of(module: str) -> str:
    return module.split(".")[1] if "." in module else "__init__"


def modules() -> list[tuple[str, Path]]:
    out = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__" and len(parts) > 2:
            parts = parts[:-1]
        out.append((".".join(parts), path))
    return out


def imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.extend(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append(node.module)
    return found


def test_every_top_level_module_has_a_layer() -> None:
    for name, _ in modules():
        if name == "mapcomplete":
            continue
        assert layer_of(name) in LAYERS, f"{name}: add its layer to tests/test_layers.py"


@pytest.mark.parametrize(("name", "path"), modules(), ids=[m for m, _ in modules()])
def test_imports_point_one_way(name: str, path: Path) -> None:
    own = LAYERS.get(layer_of(name), 10) if name != "mapcomplete" else 10
    for imp in imports(path):
        if imp.split(".")[0] in TORCH_LIBS:
            assert layer_of(name) in ("model",), f"{name} imports {imp}: torch belongs in mapcomplete.model only"
        if not imp.startswith("mapcomplete."):
            continue
        target = layer_of(imp)
        assert LAYERS[target] <= own, f"{name} (layer {own}) imports {imp} (layer {LAYERS[target]})"


def _internal_imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The mapcomplete modules ``name`` imports anywhere in its file (also inside functions and
    under ``TYPE_CHECKING``: a cycle there is still one design knot). ``from pkg import x``
    counts as importing ``pkg.x`` when that is a module, else ``pkg``."""
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name in known)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            for a in node.names:
                if f"{base}.{a.name}" in known:
                    found.add(f"{base}.{a.name}")
                elif base in known:
                    found.add(base)
    found.discard(name)
    return found


def import_cycles() -> list[list[str]]:
    """Every cycle of the import graph of mapcomplete's modules (one per strongly connected
    component), each as a path ``a -> b -> ... -> a``."""
    mods = dict(modules())
    graph = {n: sorted(_internal_imports(n, p, set(mods))) for n, p in mods.items()}
    cycles: list[list[str]] = []
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    stack: list[str] = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for m in graph[n]:
            if state.get(m) == 1:
                cycles.append([*stack[stack.index(m):], m])
            elif m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n)
    return cycles


def test_no_import_cycles() -> None:
    """No module imports, directly or through others, a module that imports it (e.g. the
    explorer and the strategies share :mod:`mapcomplete.sim.observation` instead of importing
    each other)."""
    cycles = import_cycles()
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_the_cycle_check_sees_a_cycle(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pkg = tmp_path / "mapcomplete" / "sim"
    pkg.mkdir(parents=True)
    (tmp_path / "mapcomplete" / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .b import B\n")
    (pkg / "b.py").write_text("from mapcomplete.sim import a\n")
    (pkg / "c.py").write_text("import mapcomplete.sim.a\n")
    monkeypatch.setattr(sys.modules[__name__], "SRC", tmp_path / "mapcomplete")
    assert import_cycles() == [["mapcomplete.sim.a", "mapcomplete.sim.b", "mapcomplete.sim.a"]]
