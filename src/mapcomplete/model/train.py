"""Training of completeness networks: epochs, validation, checkpoints, early stopping, resume.

Output directory (``out_dir``)::

    config.yaml     the resolved TrainConfig (every value, defaults included)
    metadata.json   the data set's metadata.json, copied
    metrics.csv     one row per finished epoch (rewritten atomically)
    best.pt         the weights of the best epoch by ``monitor`` (self-contained checkpoint)
    last.pt         weights + optimizer + epoch + RNG state + history: what --resume reads
    model.pt        the final model (= best.pt) once training has finished
    metrics.json    validation (and test) metrics of model.pt, seed, epochs, timings

Determinism: with the same seed, data and thread count the same weights come out. The
sample order of epoch e is a permutation drawn from ``default_rng([seed, e])``, augmentation
from ``default_rng([seed, e, index])`` and the torch generator is re-seeded from
``(seed, e)`` at the start of each epoch, so a resumed run repeats an uninterrupted one.
"""

from __future__ import annotations

import csv
import io
import math
import os
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from torch import nn
from torch.utils.data import DataLoader, Sampler

from mapcomplete._io import atomic_write_json, atomic_write_text
from mapcomplete.dataset.store import DatasetStore
from mapcomplete.errors import ConfigError, ModelError
from mapcomplete.grid.image import RESIZE_RULES
from mapcomplete.model.checkpoint import read_checkpoint, save_checkpoint
from mapcomplete.model.data import MapImageDataset
from mapcomplete.model.nets import (
    EXPLORED_INDEX,
    MODELS,
    TASKS,
    CompletenessNet,
    check_decision,
    check_pretrained_spec,
    create_model,
    stats_size,
)

__all__ = [
    "MONITORS",
    "LR_SCHEDULES",
    "epoch_lr",
    "TrainConfig",
    "TrainResult",
    "load_config",
    "compute_loss",
    "train_one_epoch",
    "validate",
    "train",
]

#: Learning-rate schedules (set once per epoch; closed form, so a resumed run continues it).
LR_SCHEDULES = ("constant", "cosine")

#: Validation metrics that early stopping and best.pt can follow, with their direction.
MONITORS: dict[str, str] = {
    "val_loss": "min",
    "val_accuracy": "max",
    "val_balanced_accuracy": "max",
    "val_area_mae": "min",
}

METRIC_COLUMNS = (
    "epoch", "train_loss", "val_loss", "val_accuracy", "val_balanced_accuracy",
    "val_false_explored_rate", "val_area_mae", "lr", "train_images_per_s", "epoch_time_s",
)


@dataclass(frozen=True)
class TrainConfig:
    """Every training choice; a YAML config file holds any subset of these keys."""

    model: str = "tiny"
    task: str = "two-head"
    image_size: int = 128
    in_chans: int = 1
    pretrained: str | None = None  # local ImageNet state dict of the same timm architecture, or package:NAME
    freeze_blocks: int = 0
    dropout: float = 0.1
    lr: float = 1e-3
    lr_schedule: str = "constant"  # "constant" or "cosine" (per epoch, from lr down to lr * lr_min_fraction)
    lr_min_fraction: float = 0.02
    weight_decay: float = 0.0
    batch_size: int = 32
    epochs: int = 20
    patience: int = 4  # epochs without improvement before stopping; 0 disables early stopping
    monitor: str = "val_loss"
    area_loss_weight: float = 1.0
    explored_weight: float = 1.0  # class weight of 'explored' in the cross-entropy
    augment: bool = True
    zoom_max: float = 1.3
    rotate_prob: float = 0.0  # probability of an arbitrary-angle rotation (training augmentation)
    resize: str = "obstacle"  # how maps shrink to the model image (grid.image.RESIZE_RULES)
    stats: str = "none"  # metric side input of the network (model.nets.STATS_INPUTS): "none", "map-v1", "map-v2" or "map-v3"
    decision: str = "joint"  # where p_explored comes from (model.nets.DECISIONS): "joint" or "stats"
    threshold: float = 0.5  # for validation accuracy only
    seed: int = 0
    num_threads: int = 2
    num_workers: int = 0
    cache_images: bool = True
    train_split: str = "train"
    val_split: str = "val"
    test_split: str | None = "test"
    max_train_maps: int | None = None
    max_val_maps: int | None = None

    def __post_init__(self) -> None:
        MODELS.get(self.model)  # RegistryError listing the valid names
        check_pretrained_spec(self.pretrained, self.model)  # a path, or package:NAME that fits the model
        if self.task not in TASKS:
            raise ConfigError(f"task: expected one of {', '.join(TASKS)}, got {self.task!r}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ConfigError(f"lr_schedule: expected one of {', '.join(LR_SCHEDULES)}, got {self.lr_schedule!r}")
        if isinstance(self.lr_min_fraction, bool) or not isinstance(self.lr_min_fraction, (int, float)) \
                or not 0.0 <= self.lr_min_fraction <= 1.0:
            raise ConfigError(f"lr_min_fraction: expected a number in [0, 1], got {self.lr_min_fraction!r}")
        if self.monitor not in MONITORS:
            raise ConfigError(f"monitor: expected one of {', '.join(MONITORS)}, got {self.monitor!r}")
        if self.task == "regressor" and self.monitor in ("val_accuracy", "val_balanced_accuracy"):
            raise ConfigError(f"monitor: {self.monitor} needs a classifier; use val_loss or val_area_mae")
        if self.task == "classifier" and self.monitor == "val_area_mae":
            raise ConfigError("monitor: val_area_mae needs a regressor; use val_loss or val_accuracy")
        ints = {"image_size": 16, "in_chans": 1, "freeze_blocks": 0, "batch_size": 1, "epochs": 1,
                "patience": 0, "seed": 0, "num_threads": 1, "num_workers": 0}
        for name, lo in ints.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ConfigError(f"{name}: expected an integer >= {lo}, got {v!r}")
        for name in ("max_train_maps", "max_val_maps"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
                raise ConfigError(f"{name}: expected an integer >= 1 or null, got {v!r}")
        for name in ("lr", "area_loss_weight", "explored_weight"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ConfigError(f"{name}: expected a number > 0, got {v!r}")
        if isinstance(self.weight_decay, bool) or not isinstance(self.weight_decay, (int, float)) \
                or not self.weight_decay >= 0:
            raise ConfigError(f"weight_decay: expected a number >= 0, got {self.weight_decay!r}")
        if not isinstance(self.zoom_max, (int, float)) or not 1.0 <= self.zoom_max <= 4.0:
            raise ConfigError(f"zoom_max: expected a number in [1, 4], got {self.zoom_max!r}")
        if isinstance(self.rotate_prob, bool) or not isinstance(self.rotate_prob, (int, float)) \
                or not 0.0 <= self.rotate_prob <= 1.0:
            raise ConfigError(f"rotate_prob: expected a number in [0, 1], got {self.rotate_prob!r}")
        if not isinstance(self.threshold, (int, float)) or not 0.0 <= self.threshold <= 1.0:
            raise ConfigError(f"threshold: expected a number in [0, 1], got {self.threshold!r}")
        if not isinstance(self.dropout, (int, float)) or not 0.0 <= self.dropout < 1.0:
            raise ConfigError(f"dropout: expected a number in [0, 1), got {self.dropout!r}")
        if self.in_chans not in (1, 3):
            raise ConfigError(f"in_chans: expected 1 or 3, got {self.in_chans!r}")
        if self.resize not in RESIZE_RULES:
            raise ConfigError(f"resize: expected one of {', '.join(RESIZE_RULES)}, got {str(self.resize)[:40]!r}")
        stats_size(self.stats)  # ConfigError listing the valid names
        check_decision(self.decision, stats=self.stats, task=self.task)
        for name in ("augment", "cache_images"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name}: expected true or false, got {getattr(self, name)!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def replace(self, **changes: Any) -> TrainConfig:
        return TrainConfig.from_dict({**self.to_dict(), **changes})

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "config") -> TrainConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"{source}: unknown keys {unknown}; valid keys: {', '.join(sorted(known))}")
        try:
            return cls(**data)
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from None

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False)


def epoch_lr(config: TrainConfig, epoch: int) -> float:
    """The learning rate of (0-based) ``epoch``: ``lr``, or a cosine from ``lr`` at epoch 0 down to
    ``lr * lr_min_fraction`` at the last of ``epochs``."""
    if config.lr_schedule == "constant" or config.epochs <= 1:
        return float(config.lr)
    lo = float(config.lr) * float(config.lr_min_fraction)
    frac = min(max(epoch / (config.epochs - 1), 0.0), 1.0)
    return lo + 0.5 * (float(config.lr) - lo) * (1.0 + math.cos(math.pi * frac))


def load_config(path: str | os.PathLike[str]) -> TrainConfig:
    """Read a YAML training config; missing keys take the :class:`TrainConfig` defaults."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{p}: config file not found") from None
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{p}: cannot read YAML: {exc}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a mapping of config keys")
    return TrainConfig.from_dict(data, source=str(p))


@dataclass
class TrainResult:
    """What :func:`train` did."""

    out_dir: Path
    model_path: Path
    best_epoch: int
    best_metric: float
    monitor: str
    epochs_run: int
    stopped_early: bool
    history: list[dict[str, float]] = field(default_factory=list)
    val_metrics: dict[str, float] = field(default_factory=dict)
    test_metrics: dict[str, float] | None = None
    train_time_s: float = 0.0


def compute_loss(
    outputs: dict[str, torch.Tensor],
    labels: torch.Tensor,
    areas: torch.Tensor,
    *,
    area_loss_weight: float = 1.0,
    explored_weight: float = 1.0,
) -> torch.Tensor:
    """Cross-entropy on ``logits`` (classifier) + ``area_loss_weight`` x MSE on ``area`` (regressor).

    ``explored_weight`` weighs the explored class in the cross-entropy (not-explored has weight 1):
    explored maps are the minority of an exploration's snapshots.
    """
    loss = torch.zeros((), device=labels.device)
    if "logits" in outputs:
        weight = None
        if explored_weight != 1.0:
            weight = torch.ones(2, device=labels.device)
            weight[EXPLORED_INDEX] = explored_weight
        loss = loss + nn.functional.cross_entropy(outputs["logits"], labels, weight=weight)
        if "image_logits" in outputs:  # decision "stats": the image classifier is trained beside it
            loss = loss + nn.functional.cross_entropy(outputs["image_logits"], labels, weight=weight)
    if "area" in outputs:
        loss = loss + area_loss_weight * nn.functional.mse_loss(outputs["area"], areas)
    return loss


class _EpochSampler(Sampler[int]):
    """A permutation of the items drawn from ``default_rng([seed, epoch])``."""

    def __init__(self, n: int, seed: int) -> None:
        self.n = n
        self.seed = seed
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __iter__(self) -> Iterator[int]:
        perm = np.random.default_rng([self.seed, self.epoch]).permutation(self.n)
        return iter(perm.tolist())

    def __len__(self) -> int:
        return self.n


def _batches(loader: Iterable[Any], *, progress: bool, desc: str, total: int | None) -> Iterable[Any]:
    if not progress:
        return loader
    from tqdm.auto import tqdm

    return tqdm(loader, desc=desc, total=total, leave=False, unit="batch")


def _side_input(model: CompletenessNet, stats: torch.Tensor, device: str | torch.device) -> torch.Tensor | None:
    """The batch's side input for ``model`` (None for an image-only network)."""
    return stats.to(device, dtype=torch.float32) if model.n_stats else None


def train_one_epoch(
    model: CompletenessNet,
    loader: Iterable[tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]],
    optimizer: torch.optim.Optimizer,
    *,
    device: str | torch.device = "cpu",
    area_loss_weight: float = 1.0,
    explored_weight: float = 1.0,
    progress: bool = False,
    desc: str = "train",
) -> dict[str, float]:
    """One pass over ``loader``; returns ``{"loss": mean loss, "images": n, "time_s": s}``."""
    model.train()
    total, n = 0.0, 0
    t0 = time.perf_counter()
    size = len(loader) if hasattr(loader, "__len__") else None  # type: ignore[arg-type]
    for images, stats, labels, areas in _batches(loader, progress=progress, desc=desc, total=size):
        images = images.to(device)
        labels = labels.to(device, dtype=torch.long)
        areas = areas.to(device, dtype=torch.float32)
        optimizer.zero_grad(set_to_none=True)
        loss = compute_loss(model(images, _side_input(model, stats, device)), labels, areas, area_loss_weight=area_loss_weight,
                            explored_weight=explored_weight)
        if not torch.isfinite(loss):
            raise ModelError(f"training diverged: loss is {loss.item()} (lower lr?)")
        loss.backward()
        optimizer.step()
        total += float(loss.item()) * len(labels)
        n += len(labels)
    dt = time.perf_counter() - t0
    return {"loss": total / max(n, 1), "images": float(n), "time_s": dt}


@torch.no_grad()
def validate(
    model: CompletenessNet,
    loader: Iterable[tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]],
    *,
    device: str | torch.device = "cpu",
    threshold: float = 0.5,
    area_loss_weight: float = 1.0,
    explored_weight: float = 1.0,
    progress: bool = False,
    desc: str = "val",
) -> dict[str, float]:
    """Loss and metrics of ``model`` on ``loader``.

    ``accuracy``, ``balanced_accuracy`` and ``false_explored_rate`` (share of all maps that are
    not-explored but predicted explored: the harmful error) at ``threshold`` when the model
    has a classifier; ``area_mae``/``area_rmse`` (A_t, predictions clamped to [0, 1]) when it
    has a regressor; NaN for a metric the model cannot give.
    """
    model.eval()
    total, n = 0.0, 0
    ps: list[torch.Tensor] = []
    ys: list[torch.Tensor] = []
    pa: list[torch.Tensor] = []
    ya: list[torch.Tensor] = []
    size = len(loader) if hasattr(loader, "__len__") else None  # type: ignore[arg-type]
    for images, stats, labels, areas in _batches(loader, progress=progress, desc=desc, total=size):
        images = images.to(device)
        labels = labels.to(device, dtype=torch.long)
        areas = areas.to(device, dtype=torch.float32)
        out = model(images, _side_input(model, stats, device))
        loss = compute_loss(out, labels, areas, area_loss_weight=area_loss_weight, explored_weight=explored_weight)
        total += float(loss.item()) * len(labels)
        n += len(labels)
        ys.append(labels.cpu())
        ya.append(areas.cpu())
        if "logits" in out:
            ps.append(torch.softmax(out["logits"], dim=1)[:, EXPLORED_INDEX].cpu())
        if "area" in out:
            pa.append(out["area"].clamp(0.0, 1.0).cpu())
    nan = float("nan")
    metrics = {"loss": total / max(n, 1), "n": float(n), "accuracy": nan, "balanced_accuracy": nan,
               "false_explored_rate": nan, "area_mae": nan, "area_rmse": nan}
    if n == 0:
        return metrics
    y = torch.cat(ys).numpy()
    if ps:
        pred = torch.cat(ps).numpy() >= threshold
        truth = y == EXPLORED_INDEX
        metrics["accuracy"] = float(np.mean(pred == truth))
        recalls = [float(np.mean(pred[truth == c] == c)) for c in (False, True) if np.any(truth == c)]
        metrics["balanced_accuracy"] = float(np.mean(recalls))
        metrics["false_explored_rate"] = float(np.mean(pred & ~truth))
    if pa:
        err = torch.cat(pa).numpy() - torch.cat(ya).numpy()
        metrics["area_mae"] = float(np.mean(np.abs(err)))
        metrics["area_rmse"] = float(np.sqrt(np.mean(err**2)))
    return metrics


def _loader(dataset: MapImageDataset, config: TrainConfig, *, sampler: Sampler[int] | None) -> DataLoader[Any]:
    return DataLoader(
        dataset,
        batch_size=config.batch_size,
        sampler=sampler,
        shuffle=False,
        num_workers=config.num_workers,
        persistent_workers=config.num_workers > 0,
        drop_last=False,
    )


def _write_metrics_csv(path: Path, history: Sequence[dict[str, float]]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(METRIC_COLUMNS), lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    for row in history:
        w.writerow({k: (int(row[k]) if k == "epoch" else repr(float(row[k]))) for k in METRIC_COLUMNS})
    atomic_write_text(path, buf.getvalue())


def _better(value: float, best: float, mode: str) -> bool:
    if math.isnan(value):
        return False
    if math.isnan(best):
        return True
    return value < best if mode == "min" else value > best


def _seed_all(seed: int, epoch: int) -> None:
    torch.manual_seed(int(np.random.default_rng([seed, epoch, 99]).integers(2**62)))


def _configure_torch(config: TrainConfig) -> None:
    torch.set_num_threads(config.num_threads)
    torch.use_deterministic_algorithms(True, warn_only=True)
    if torch.backends.cudnn.is_available():
        torch.backends.cudnn.benchmark = False
        torch.backends.cudnn.deterministic = True


def train(
    config: TrainConfig,
    *,
    data_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    device: str = "cpu",
    resume: bool = False,
    progress: bool = True,
) -> TrainResult:
    """Train a network as ``config`` says on the data set ``data_dir``; write ``out_dir``.

    ``resume=True`` continues from ``out_dir/last.pt`` (with the same config, except
    ``epochs``, which may grow); without ``last.pt`` it starts afresh. Without ``resume`` an
    ``out_dir`` that already holds a run is refused.
    """
    if device not in ("cpu", "cuda") and not str(device).startswith("cuda:"):
        raise ConfigError(f"device: expected cpu or cuda, got {device!r}")
    if str(device).startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError("device: cuda requested but no CUDA device is available")
    out = Path(out_dir)
    last_path = out / "last.pt"
    if not resume and last_path.exists():
        raise ModelError(f"{out}: already holds a training run (last.pt); pass --resume or choose another --out")
    _configure_torch(config)
    store = DatasetStore(data_dir)
    zoom = (1.0, float(config.zoom_max))
    train_ds = MapImageDataset(store, config.train_split, image_size=config.image_size, augment=config.augment,
                               seed=config.seed, in_chans=config.in_chans, zoom_range=zoom,
                               rotate_prob=config.rotate_prob, resize=config.resize, stats=config.stats,
                               cache=config.cache_images, max_maps=config.max_train_maps)
    val_ds = MapImageDataset(store, config.val_split, image_size=config.image_size, augment=False,
                             seed=config.seed, in_chans=config.in_chans, cache=config.cache_images,
                             resize=config.resize, stats=config.stats,
                             max_maps=config.max_val_maps)
    sampler = _EpochSampler(len(train_ds), config.seed)
    train_loader = _loader(train_ds, config, sampler=sampler)
    val_loader = _loader(val_ds, config, sampler=None)

    _seed_all(config.seed, 10**6)  # model initialisation
    model = create_model(config.model, task=config.task, image_size=config.image_size, in_chans=config.in_chans,
                         pretrained_path=config.pretrained, freeze_blocks=config.freeze_blocks,
                         dropout=config.dropout, resize=config.resize, stats=config.stats,
                         decision=config.decision).to(device)
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(params, lr=config.lr, weight_decay=config.weight_decay)
    mode = MONITORS[config.monitor]
    history: list[dict[str, float]] = []
    best, best_epoch, stale, start_epoch, stopped = float("nan"), 0, 0, 0, False
    elapsed_s = 0.0

    if resume and last_path.exists():
        state = read_checkpoint(last_path)
        saved = dict(state.get("train_config", {}))
        mine = config.to_dict()
        defaults = TrainConfig().to_dict()  # keys added since the run was saved hold their default
        diff = sorted(k for k in mine if k != "epochs" and saved.get(k, defaults[k]) != mine[k])
        if diff:
            raise ConfigError(
                f"{last_path}: cannot resume with a different config; changed keys: {diff} "
                f"(saved: {[saved.get(k) for k in diff]}, now: {[mine[k] for k in diff]})"
            )
        model.load_state_dict(state["state_dict"])
        optimizer.load_state_dict(state["optimizer"])
        history = [dict(r) for r in state.get("history", [])]
        start_epoch = int(state["epoch"])
        best, best_epoch, stale = float(state["best_metric"]), int(state["best_epoch"]), int(state["stale_epochs"])
        stopped = bool(state.get("stopped_early", False))
        elapsed_s = float(state.get("elapsed_s", 0.0))
        torch.set_rng_state(state["torch_rng"])

    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "config.yaml", config.to_yaml())
    atomic_write_json(out / "metadata.json", store.metadata)

    epoch = start_epoch
    while epoch < config.epochs and not stopped:
        t0 = time.perf_counter()
        _seed_all(config.seed, epoch)
        train_ds.set_epoch(epoch)
        sampler.set_epoch(epoch)
        desc = f"epoch {epoch + 1}/{config.epochs}"
        lr_now = epoch_lr(config, epoch)
        for group in optimizer.param_groups:
            group["lr"] = lr_now
        tr = train_one_epoch(model, train_loader, optimizer, device=device, area_loss_weight=config.area_loss_weight,
                             explored_weight=config.explored_weight,
                             progress=progress, desc=desc)
        va = validate(model, val_loader, device=device, threshold=config.threshold,
                      area_loss_weight=config.area_loss_weight,
                             explored_weight=config.explored_weight, progress=progress, desc=f"{desc} val")
        epoch += 1
        dt = time.perf_counter() - t0
        elapsed_s += dt
        row = {"epoch": float(epoch), "train_loss": tr["loss"], "val_loss": va["loss"],
               "val_accuracy": va["accuracy"], "val_balanced_accuracy": va["balanced_accuracy"],
               "val_false_explored_rate": va["false_explored_rate"], "val_area_mae": va["area_mae"],
               "lr": lr_now, "train_images_per_s": tr["images"] / max(tr["time_s"], 1e-9),
               "epoch_time_s": dt}
        history.append(row)
        value = row[config.monitor]
        if _better(value, best, mode):
            best, best_epoch, stale = value, epoch, 0
            save_checkpoint(out / "best.pt", model, epoch=epoch, val_metrics=va, train_config=config.to_dict())
        else:
            stale += 1
        if config.patience and stale >= config.patience:
            stopped = True
        _write_metrics_csv(out / "metrics.csv", history)
        save_checkpoint(last_path, model, epoch=epoch, optimizer=optimizer.state_dict(), history=history,
                        best_metric=best, best_epoch=best_epoch, stale_epochs=stale, stopped_early=stopped,
                        torch_rng=torch.get_rng_state(), train_config=config.to_dict(), elapsed_s=elapsed_s)
        if progress:
            _report_epoch(row, config.monitor)

    if best_epoch == 0:
        if not history:
            raise ModelError(f"{out}: no epoch was trained (epochs={config.epochs})")
        save_checkpoint(out / "best.pt", model, epoch=epoch, val_metrics={}, train_config=config.to_dict())
        best_epoch = epoch
    best_state = read_checkpoint(out / "best.pt")
    model.load_state_dict(best_state["state_dict"])
    val_metrics = validate(model, val_loader, device=device, threshold=config.threshold,
                           area_loss_weight=config.area_loss_weight,
                             explored_weight=config.explored_weight)
    test_metrics = None
    if config.test_split and config.test_split in store.splits():
        test_ds = MapImageDataset(store, config.test_split, image_size=config.image_size, augment=False,
                                  seed=config.seed, in_chans=config.in_chans, cache=False,
                                  resize=config.resize, stats=config.stats)
        test_metrics = validate(model, _loader(test_ds, config, sampler=None), device=device,
                                threshold=config.threshold, area_loss_weight=config.area_loss_weight,
                             explored_weight=config.explored_weight)
    model_path = save_checkpoint(out / "model.pt", model.cpu(), epoch=best_epoch, val_metrics=val_metrics,
                                 test_metrics=test_metrics, train_config=config.to_dict(),
                                 threshold=config.threshold)
    summary = {
        "model": model.config.to_dict(), "seed": config.seed, "best_epoch": best_epoch,
        "monitor": config.monitor, "best_metric": best, "epochs_run": len(history), "stopped_early": stopped,
        "threshold": config.threshold, "val": val_metrics, "test": test_metrics,
        "train_maps": len(train_ds), "val_maps": len(val_ds), "train_time_s": elapsed_s,
        "data_set": str(Path(data_dir)), "device": str(device), "num_threads": config.num_threads,
    }
    atomic_write_json(out / "metrics.json", summary)
    return TrainResult(out_dir=out, model_path=model_path, best_epoch=best_epoch, best_metric=best,
                       monitor=config.monitor, epochs_run=len(history), stopped_early=stopped, history=history,
                       val_metrics=val_metrics, test_metrics=test_metrics, train_time_s=elapsed_s)


def _report_epoch(row: dict[str, float], monitor: str) -> None:
    import sys

    parts = [f"epoch {int(row['epoch'])}", f"train_loss {row['train_loss']:.4f}", f"val_loss {row['val_loss']:.4f}"]
    for k in ("val_accuracy", "val_area_mae"):
        if not math.isnan(row[k]):
            parts.append(f"{k} {row[k]:.4f}")
    parts.append(f"{row['train_images_per_s']:.1f} img/s")
    sys.stderr.write("  ".join(parts) + f"  (monitor {monitor})\n")
