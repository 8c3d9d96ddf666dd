"""The README's test command is the one CI runs; the package ships its type marker."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(r"^```(?:bash|sh)\n(.*?)^```", text, flags=re.M | re.S)


def test_ci_runs_the_readme_test_command() -> None:
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    blocks = [b.strip() for b in readme_commands()]
    test_blocks = [b for b in blocks if "pytest" in b]
    assert test_blocks, "README must show the test command in a ```bash block"
    test_cmd = test_blocks[0]
    assert test_cmd in ci, f".ci/run must run the README's test command exactly:\n{test_cmd}"


def test_readme_has_the_demo_command() -> None:
    blocks = [b.strip() for b in readme_commands()]
    assert any("mapcomplete demo" in b and "pip install" in b for b in blocks)


def test_py_typed_shipped() -> None:
    assert (ROOT / "src" / "mapcomplete" / "py.typed").exists()
