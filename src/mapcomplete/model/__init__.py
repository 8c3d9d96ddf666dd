"""Completeness models: the only layer that imports torch, timm and onnxruntime.

Inference needs only numpy and onnxruntime (the light install, ``requirements/main.lock``):
:mod:`.infer`, :mod:`.saliency` (CAM from the ONNX model's ``class_maps``), :mod:`.calibration`,
:mod:`.remaining`, :mod:`.regions`, :mod:`.files` import no torch at import time. Training, export
and the PyTorch paths (:mod:`.nets`, :mod:`.checkpoint`, :mod:`.data`, :mod:`.train`,
:mod:`.export`) need the ``train`` extra (torch, torchvision, timm, onnx);
:func:`.files.require_train_extra` says so in one error.

Main entry points (imported lazily, so ``import mapcomplete.model`` stays cheap):
``CompletenessEstimator`` / ``Prediction`` (inference, :mod:`.infer`), ``create_model`` /
``MODELS`` (:mod:`.nets`), ``TrainConfig`` (:mod:`.train`, with ``train()``), ``MapImageDataset``
(:mod:`.data`), ``export_onnx`` (:mod:`.export`).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "CompletenessEstimator",
    "Prediction",
    "create_model",
    "MODELS",
    "CompletenessNet",
    "TrainConfig",
    "MapImageDataset",
    "export_onnx",
]

_WHERE = {
    "CompletenessEstimator": "infer",
    "Prediction": "infer",
    "create_model": "nets",
    "MODELS": "nets",
    "CompletenessNet": "nets",
    "TrainConfig": "train",
    "MapImageDataset": "data",
    "export_onnx": "export",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f"mapcomplete.model.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'mapcomplete.model' has no attribute {name!r}")
