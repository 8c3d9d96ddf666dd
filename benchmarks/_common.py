"""Shared helpers for benchmark scripts: every benchmark prints one JSON object."""

from __future__ import annotations

import json
import os
import platform
import sys
from importlib import metadata
from typing import Any

__all__ = ["machine_info", "emit", "realbench_case_inputs", "Despeckled"]

_LIBS = ("numpy", "numba", "scipy", "scikit-learn", "torch", "timm", "onnxruntime", "mapcomplete")


def machine_info() -> dict[str, Any]:
    versions = {}
    for lib in _LIBS:
        try:
            versions[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            versions[lib] = None
    return {
        "cpu_count": os.cpu_count(),
        "affinity_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "processor": platform.processor() or platform.machine(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "versions": versions,
    }


def emit(name: str, figures: dict[str, Any], *, out: str | None = None) -> None:
    """Print ``{"benchmark": name, "machine": ..., **figures}`` as one JSON object; with ``out``,
    also write the same object to that file (atomically)."""
    record = {"benchmark": name, "machine": machine_info(), **figures}
    if out:
        from mapcomplete._io import atomic_write_json

        atomic_write_json(out, record)
    print(json.dumps(record, indent=2, sort_keys=True))


def realbench_case_inputs(bench: Any, split: str, setups: str) -> dict[str, Any]:
    """What the room-missing / corner cases of a ``mapcomplete realbench`` folder need, read from
    its ``config.json``: ``data`` (RealData of ``split``'s maps, comma-separated splits allowed,
    and of ``setups``), ``stores`` per set-up, ``seed`` and ``options`` (the benchmark's own)."""
    from pathlib import Path

    from mapcomplete.dataset.store import DatasetStore
    from mapcomplete.envs.realmaps import select_real_maps
    from mapcomplete.evaluation.realcases import CaseOptions
    from mapcomplete.evaluation.realdata import RealData, get_setups

    bench = Path(bench)
    config = json.loads((bench / "config.json").read_text(encoding="utf-8"))
    options = CaseOptions(**{k: tuple(v) if isinstance(v, list) else v for k, v in config["case_options"].items()})
    split_file = config.get("split_file")
    maps = [m for s in split.split(",") for m in select_real_maps(Path(config["realmaps"]), s, split_file=split_file)]
    sets = get_setups(setups)
    data = RealData(maps=maps, setups=sets,
                    envs_dirs={s.resolution_m: bench / "envs" / f"res-{s.resolution_m:g}" for s in sets},
                    data_dirs={s.name: bench / "data" / s.name for s in sets})
    stores = {s.name: DatasetStore(data.data_dirs[s.name], cache_runs=2) for s in sets}
    return {"data": data, "stores": stores, "seed": int(config["selection"]["seed"]), "options": options}


class Despeckled:
    """An estimator whose input maps are first despeckled
    (:func:`mapcomplete.grid.despeckle.fill_enclosed_unknown` with ``max_area_m2``): the
    question-H candidate of docs/model-experiments.md, measured without changing the model."""

    def __init__(self, estimator: Any, max_area_m2: float) -> None:
        self.estimator = estimator
        self.max_area_m2 = float(max_area_m2)

    def _fill(self, grid: Any) -> Any:
        from mapcomplete.grid.despeckle import fill_enclosed_unknown

        return fill_enclosed_unknown(grid, max_area_m2=self.max_area_m2)

    def predict(self, grid: Any) -> Any:
        return self.estimator.predict(self._fill(grid))

    def predict_many(self, grids: Any, *, batch_size: int = 16) -> Any:
        return self.estimator.predict_many([self._fill(g) for g in grids], batch_size=batch_size)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.estimator, name)
