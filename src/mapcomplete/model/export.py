"""Export a trained model to ONNX for CPU inference through onnxruntime.

The ONNX graph takes ``image`` ``[B, 1, S, S]`` float32 (the model image, dynamic batch), for a
model with a metric side input also ``stats`` ``[B, K]`` float32 (:mod:`mapcomplete.grid.stats`,
the version in the metadata key ``stats``), and returns ``p_explored`` ``[B]`` (softmax probability of the explored class), when the model
has a regressor ``area_fraction`` ``[B]`` (clamped to [0, 1]), and ``class_maps`` ``[B, 2, h, w]``:
the classifier head's weights applied at every cell of the backbone's last feature map
(``M_c = sum_k w_ck A_k``, no bias; their spatial mean plus the bias -- plus, for a model with
a side input, its map-wide term -- is the two logits), from
which :mod:`mapcomplete.model.saliency` computes CAM -- equal to Grad-CAM for this
global-pool + linear head -- without torch. A model directory with separate
``classifier/`` and ``regressor/`` networks becomes one graph with both outputs. The graph's
metadata (``metadata_props``) records the image size, the networks and the format version, so
a lone ``.onnx`` file is enough for :class:`~mapcomplete.model.infer.CompletenessEstimator`.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import torch
from torch import nn

from mapcomplete._io import atomic_write_bytes
from mapcomplete.errors import ModelError
from mapcomplete.grid.stats import STATS_INPUTS
from mapcomplete.model.checkpoint import Networks, load_networks
from mapcomplete.model.nets import EXPLORED_INDEX, CompletenessNet

__all__ = ["ONNX_FORMAT", "ONNX_VERSION", "ExportModule", "export_onnx", "DEFAULT_OPSET"]

ONNX_FORMAT = "mapcomplete-onnx"
ONNX_VERSION = 1
DEFAULT_OPSET = 17


class ExportModule(nn.Module):
    """``image -> (p_explored, area_fraction)``: the graph that is exported (and parity-tested)."""

    def __init__(self, classifier: CompletenessNet, regressor: CompletenessNet | None, *,
                 class_maps: bool = False) -> None:
        super().__init__()
        self.classifier = classifier
        self.shared = regressor is classifier
        self.regressor = None if self.shared else regressor
        self.has_area = regressor is not None
        self.class_maps = class_maps

    def forward(self, image: torch.Tensor, stats: torch.Tensor | None = None) -> tuple[torch.Tensor, ...]:
        feats = self.classifier.features(image)
        cls_stats = stats if self.classifier.n_stats else None
        out = self.classifier.head(feats, cls_stats)
        p = torch.softmax(out["logits"], dim=1)[:, EXPLORED_INDEX]
        outs: list[torch.Tensor] = [p]
        if self.has_area:
            if self.shared:
                area = out["area"]
            else:
                reg = self.regressor
                area = reg(image, stats if reg.n_stats else None)["area"]  # type: ignore[union-attr]
            outs.append(area.clamp(0.0, 1.0))
        if self.class_maps:
            head = self.classifier.cls_head
            if head is None:  # pragma: no cover - load_networks refuses a model without one
                raise ModelError("model has no classifier head")
            # the image term only: the side input shifts a class score by the same amount
            # everywhere, which is not "where" (Grad-CAM's gradients do not see it either)
            outs.append(torch.nn.functional.conv2d(feats, head.weight[:, :, None, None]))
        return tuple(outs)


def export_onnx(
    model_dir_or_checkpoint: str | os.PathLike[str],
    out_path: str | os.PathLike[str],
    *,
    opset: int = DEFAULT_OPSET,
) -> Path:
    """Export the model at ``model_dir_or_checkpoint`` to ``out_path`` (written atomically)."""
    import onnx

    nets = load_networks(model_dir_or_checkpoint)
    module = _export_module(nets)
    module.class_maps = True
    size = nets.image_size
    dummy = torch.full((2, 1, size, size), 0.5)
    n_stats = STATS_INPUTS[nets.stats]
    inputs: tuple[torch.Tensor, ...] = (dummy,)
    input_names = ["image"]
    if n_stats:
        inputs = (dummy, torch.ones((2, n_stats)))
        input_names.append("stats")
    names = ["p_explored"] + (["area_fraction"] if module.has_area else []) + ["class_maps"]
    tmp = Path(out_path).with_name(f".{Path(out_path).name}.export.tmp")
    tmp.parent.mkdir(parents=True, exist_ok=True)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the TorchScript exporter announces its deprecation
            torch.onnx.export(
                module, inputs, str(tmp), dynamo=False, input_names=input_names, output_names=names,
                dynamic_axes={**{n: {0: "batch"} for n in input_names}, **{n: {0: "batch"} for n in names}},
                opset_version=opset, do_constant_folding=True,
            )
        proto = onnx.load(str(tmp))
    except Exception as exc:  # the exporter raises many types
        raise ModelError(f"{model_dir_or_checkpoint}: ONNX export failed: {exc}") from None
    finally:
        tmp.unlink(missing_ok=True)
    meta = {
        "format": ONNX_FORMAT,
        "format_version": str(ONNX_VERSION),
        "image_size": str(size),
        "resize": nets.resize,
        "stats": nets.stats,
        "outputs": ",".join(names),
        "networks": json.dumps(nets.describe(), sort_keys=True),
        "source": str(Path(model_dir_or_checkpoint)),
    }
    for key, value in meta.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(proto)
    atomic_write_bytes(out_path, proto.SerializeToString())
    return Path(out_path)


def _export_module(nets: Networks) -> ExportModule:
    if nets.classifier is None:  # pragma: no cover - load_networks refuses this
        raise ModelError("model has no classifier")
    module = ExportModule(nets.classifier, nets.regressor)
    module.eval()
    return module
