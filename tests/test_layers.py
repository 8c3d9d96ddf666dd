"""Imports point one way: a layer imports only from itself and the layers below it."""

from __future__ import annotations

import ast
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
