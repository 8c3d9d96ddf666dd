"""Shared helpers for benchmark scripts: every benchmark prints one JSON object."""

from __future__ import annotations

import json
import os
import platform
import sys
from importlib import metadata
from typing import Any

__all__ = ["machine_info", "emit"]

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


def emit(name: str, figures: dict[str, Any]) -> None:
    """Print ``{"benchmark": name, "machine": ..., **figures}`` as one JSON object."""
    print(json.dumps({"benchmark": name, "machine": machine_info(), **figures}, indent=2, sort_keys=True))
