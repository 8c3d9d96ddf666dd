"""Model files and the ``train`` extra, without torch.

:func:`resolve_checkpoints` finds the checkpoint file(s) of a model file or directory by their
names alone, so :class:`~mapcomplete.model.infer.CompletenessEstimator` can locate a model in a
light install (numpy + onnxruntime, no torch). :func:`require_train_extra` is the one check for
the things that need PyTorch (training, ONNX export, the ``torch`` backend, PyTorch Grad-CAM): in
a light install it raises :class:`TrainExtraMissingError`, whose message says to install
``mapcomplete[train]``.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

from mapcomplete.errors import ModelError

__all__ = ["TRAIN_EXTRA_MODULES", "TrainExtraMissingError", "train_extra_message", "require_train_extra",
           "train_extra_available", "resolve_checkpoints"]

#: Top-level modules of the ``train`` extra (pyproject.toml): torch, torchvision, timm, onnx.
TRAIN_EXTRA_MODULES = ("torch", "torchvision", "timm", "onnx")


class TrainExtraMissingError(ModelError, ImportError):
    """A module of the ``train`` extra (torch, timm, onnx) is not installed."""


def train_extra_message(what: str, module: str = "torch") -> str:
    """``WHAT needs MODULE, which the light install leaves out: pip install 'mapcomplete[train]'``."""
    return (f"{what} needs {module}, which the light install (requirements/main.lock) leaves out: "
            "install the train extra, pip install 'mapcomplete[train]' (or requirements/test.lock)")


def train_extra_available(modules: tuple[str, ...] = ("torch",)) -> bool:
    """Whether ``modules`` can be imported (without importing them)."""
    try:
        return all(importlib.util.find_spec(m) is not None for m in modules)
    except (ImportError, ValueError):
        return False


def require_train_extra(what: str, modules: tuple[str, ...] = ("torch",)) -> None:
    """Raise :class:`TrainExtraMissingError` naming ``what`` when one of ``modules`` is missing."""
    for m in modules:
        if not train_extra_available((m,)):
            raise TrainExtraMissingError(train_extra_message(what, m))


def resolve_checkpoints(path: str | os.PathLike[str]) -> list[Path]:
    """The checkpoint file(s) of a model file or directory (see :mod:`mapcomplete.model.checkpoint`)."""
    p = Path(path)
    if p.is_file():
        return [p]
    if not p.is_dir():
        raise ModelError(f"{p}: model file or directory not found")
    if (p / "model.pt").is_file():
        return [p / "model.pt"]
    subs = [p / sub / "model.pt" for sub in ("classifier", "regressor", "two-head")]
    found = [s for s in subs if s.is_file()]
    if found:
        return found
    if (p / "best.pt").is_file():
        return [p / "best.pt"]
    raise ModelError(
        f"{p}: no model.pt (nor classifier/model.pt, regressor/model.pt, best.pt); "
        f"train one with 'mapcomplete train --config CONFIG --data DATA --out {p}'"
    )
