"""numba's on-disk cache of the simulator kernels: used, and thrown away when any kernel file changes.

numba stamps a cached kernel with its own file only, so a kernel that calls (or inlines) one
from another file would keep stale machine code after that file changed;
``mapcomplete.sim.kernels._cache.share_source_stamp`` keys every kernel on all the files of
the package instead.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from mapcomplete.sim.kernels import _cache

KERNEL_MODULES = ("raycast", "mapping", "frontiers", "planning", "mapdiff", "packing")
ROOT = Path(__file__).resolve().parents[1]


def _kernels(module: object) -> list[object]:
    return [v for v in vars(module).values()
            if getattr(getattr(v, "py_func", None), "__module__", None) == module.__name__]  # type: ignore[attr-defined]


def test_every_kernel_is_cached_under_the_package_stamp() -> None:
    assert {p.name for p in _cache.KERNEL_SOURCES} >= {f"{m}.py" for m in KERNEL_MODULES} | {"common.py"}
    stamp = _cache.source_stamp(_cache.KERNEL_SOURCES)
    n = 0
    for name in KERNEL_MODULES:
        mod = importlib.import_module(f"mapcomplete.sim.kernels.{name}")
        kernels = _kernels(mod)
        assert kernels, name
        for k in kernels:
            assert k._cache._cache_file._source_stamp == stamp, f"{name}.{k.py_func.__name__}"  # type: ignore[attr-defined]
            n += 1
    assert n == sum(p.read_text().count("@numba.njit(cache=True") for p in _cache.KERNEL_SOURCES)


def _python(code: str, cwd: Path, env_extra: dict[str, str] | None = None) -> dict[str, object]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(cwd), str(ROOT / "src")]), **(env_extra or {})}
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_a_change_in_another_file_recompiles_the_kernels_that_use_it(tmp_path: Path) -> None:
    pkg = tmp_path / "demo_kernels"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "callee.py").write_text(textwrap.dedent("""
        import numba
        from pathlib import Path
        from mapcomplete.sim.kernels._cache import share_source_stamp

        @numba.njit(cache=True, inline="always")
        def f():
            return 1

        share_source_stamp(globals(), sorted(Path(__file__).parent.glob("*.py")))
    """))
    (pkg / "caller.py").write_text(textwrap.dedent("""
        import numba
        from pathlib import Path
        from mapcomplete.sim.kernels._cache import share_source_stamp
        from demo_kernels.callee import f

        @numba.njit(cache=True)
        def g():
            return f() + 10

        share_source_stamp(globals(), sorted(Path(__file__).parent.glob("*.py")))
    """))
    code = """
        import json
        from demo_kernels.caller import g
        v = g()
        print(json.dumps({"value": v, "hits": sum(g.stats.cache_hits.values()),
                          "misses": sum(g.stats.cache_misses.values())}))
    """
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    assert _python(code, tmp_path, env) == {"value": 11, "hits": 0, "misses": 1}
    assert _python(code, tmp_path, env) == {"value": 11, "hits": 1, "misses": 0}
    callee = pkg / "callee.py"
    callee.write_text(callee.read_text().replace("return 1", "return 2"))
    assert _python(code, tmp_path, env) == {"value": 12, "hits": 0, "misses": 1}


def test_the_kernels_load_from_the_cache_in_a_new_process(tmp_path: Path) -> None:
    """Two new processes: the second one (at the latest) compiles nothing."""
    code = """
        import json
        import numpy as np
        from mapcomplete.sim.kernels.frontiers import frontier_mask
        from mapcomplete.sim.kernels.mapdiff import image_difference_counts
        from mapcomplete.sim.kernels.planning import leg_lengths
        cells = np.zeros((5, 6), np.uint8)
        cells[2, 2] = 1
        frontier_mask(cells)
        image_difference_counts(cells, cells)
        leg_lengths(np.zeros((3, 2)))
        ks = (frontier_mask, image_difference_counts, leg_lengths)
        print(json.dumps({"hits": sum(sum(k.stats.cache_hits.values()) for k in ks),
                          "misses": sum(sum(k.stats.cache_misses.values()) for k in ks)}))
    """
    first = _python(code, tmp_path)
    assert first["hits"] + first["misses"] == 3  # type: ignore[operator]
    assert _python(code, tmp_path) == {"hits": 3, "misses": 0}
