"""Run Python in a subprocess with some top-level packages made unimportable (a meta-path hook),
as in an install without them: ``run_without(("torch",), code)``."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Sequence

_PRELUDE = """
import importlib.abc, sys
class _Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r} (blocked by the test)", name=name)
        return None
sys.meta_path.insert(0, _Block())
"""


def prelude(blocked: Sequence[str]) -> str:
    """Python source that makes ``blocked`` unimportable for the rest of the program."""
    return f"BLOCKED = {tuple(blocked)!r}\n" + _PRELUDE


def run_without(blocked: Sequence[str], code: str, *, timeout_s: float = 300.0,
                cwd: str | None = None) -> subprocess.CompletedProcess[str]:
    """``python -c PRELUDE + code`` with ``blocked`` unimportable; stdout / stderr captured."""
    return subprocess.run([sys.executable, "-c", prelude(blocked) + code], capture_output=True, text=True,
                          timeout=timeout_s, cwd=cwd)
