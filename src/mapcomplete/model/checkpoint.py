"""Model files: self-contained checkpoints and model directories.

A checkpoint (``best.pt``, ``last.pt``, ``model.pt``) is a ``torch.save`` dict with
``format="mapcomplete-model"``, ``format_version``, ``model_config`` (a
:class:`~mapcomplete.model.nets.ModelConfig` as a dict) and ``state_dict``, plus training
state for ``last.pt``. It loads with ``torch.load(weights_only=True)``: no pickled code.

A *model directory* holds either one network (``model.pt``: two-head, or a single task) or two
networks trained separately, in sub-directories ``classifier/`` and ``regressor/`` (each with
its own ``model.pt``). :func:`load_networks` resolves both layouts.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from mapcomplete._io import atomic_open
from mapcomplete.errors import ModelError
from mapcomplete.model.files import resolve_checkpoints
from mapcomplete.model.nets import CompletenessNet, ModelConfig, model_from_config

__all__ = [
    "CHECKPOINT_FORMAT",
    "CHECKPOINT_VERSION",
    "save_checkpoint",
    "read_checkpoint",
    "load_checkpoint",
    "Networks",
    "load_networks",
    "resolve_checkpoints",
]

CHECKPOINT_FORMAT = "mapcomplete-model"
CHECKPOINT_VERSION = 1


def save_checkpoint(path: str | os.PathLike[str], net: CompletenessNet, **extra: Any) -> Path:
    """Write ``net`` (config + weights) and ``extra`` entries atomically to ``path``."""
    target = Path(path)
    obj = {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_VERSION,
        "model_config": net.config.to_dict(),
        "state_dict": {k: v.detach().cpu() for k, v in net.state_dict().items()},
        **extra,
    }
    with atomic_open(target, "wb") as fh:
        torch.save(obj, fh)
    return target


def read_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The raw checkpoint dict of ``path``, checked to be a mapcomplete model file."""
    p = Path(path)
    if not p.is_file():
        raise ModelError(f"{p}: model checkpoint not found")
    try:
        obj = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types on corrupt files
        raise ModelError(f"{p}: cannot read model checkpoint: {exc}") from None
    if not isinstance(obj, dict) or obj.get("format") != CHECKPOINT_FORMAT:
        raise ModelError(f"{p}: not a mapcomplete model checkpoint (written by 'mapcomplete train')")
    if int(obj.get("format_version", 0)) > CHECKPOINT_VERSION:
        raise ModelError(
            f"{p}: checkpoint format {obj.get('format_version')} is newer than this mapcomplete "
            f"reads ({CHECKPOINT_VERSION}); upgrade mapcomplete"
        )
    return obj


def load_checkpoint(path: str | os.PathLike[str]) -> tuple[CompletenessNet, dict[str, Any]]:
    """The network of a checkpoint (in eval mode, on the CPU) and the raw checkpoint dict."""
    obj = read_checkpoint(path)
    config = ModelConfig.from_dict(obj.get("model_config", {}), source=str(path))
    net = model_from_config(config)
    try:
        net.load_state_dict(obj["state_dict"], strict=True)
    except (RuntimeError, KeyError) as exc:
        raise ModelError(f"{path}: weights do not fit model {config.name!r}: {exc}") from None
    net.eval()
    return net, obj


@dataclass
class Networks:
    """The network(s) of a model: ``classifier`` gives p_explored, ``regressor`` gives A_t.

    For a two-head model both attributes are the same network.
    """

    classifier: CompletenessNet | None
    regressor: CompletenessNet | None
    paths: list[Path]

    @property
    def image_size(self) -> int:
        net = self.classifier or self.regressor
        if net is None:  # pragma: no cover - load_networks never builds this
            raise ModelError("model has no network")
        return net.config.image_size

    @property
    def resize(self) -> str:
        """The preprocessing's resize rule the networks were trained with."""
        net = self.classifier or self.regressor
        if net is None:  # pragma: no cover - load_networks never builds this
            raise ModelError("model has no network")
        return net.config.resize

    @property
    def stats(self) -> str:
        """The metric side input the networks take (``"none"``: image only)."""
        used = {n.config.stats for n in (self.classifier, self.regressor) if n is not None} - {"none"}
        return used.pop() if used else "none"

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.classifier is not None:
            out["classifier"] = self.classifier.config.to_dict()
        if self.regressor is not None:
            out["regressor"] = self.regressor.config.to_dict()
        return out


def load_networks(path: str | os.PathLike[str]) -> Networks:
    """The classifier and regressor networks of a model file or directory."""
    paths = resolve_checkpoints(path)
    classifier: CompletenessNet | None = None
    regressor: CompletenessNet | None = None
    for cp in paths:
        net, _ = load_checkpoint(cp)
        if net.cls_head is not None and classifier is None:
            classifier = net
        if net.reg_head is not None and regressor is None:
            regressor = net
    if classifier is None:
        raise ModelError(f"{path}: the model has no classifier network (p_explored)")
    if regressor is not None and regressor.config.resize != classifier.config.resize:
        raise ModelError(f"{path}: the classifier and the regressor were trained with different resize rules "
                         f"({classifier.config.resize} and {regressor.config.resize})")
    if regressor is not None and "none" not in (regressor.config.stats, classifier.config.stats) \
            and regressor.config.stats != classifier.config.stats:
        raise ModelError(f"{path}: the classifier and the regressor take different map statistics "
                         f"({classifier.config.stats} and {regressor.config.stats})")
    if regressor is not None and regressor.config.image_size != classifier.config.image_size:
        raise ModelError(
            f"{path}: classifier and regressor use different image sizes "
            f"({classifier.config.image_size} and {regressor.config.image_size})"
        )
    return Networks(classifier=classifier, regressor=regressor, paths=paths)
