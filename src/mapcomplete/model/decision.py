"""Refit the statistics decision of a network on other labelled maps, keeping everything else.

A network with ``decision: stats`` (docs/model.md, "Doorway statistics") takes p_explored from a
linear classifier of its normalised map statistics alone: ``logits = cls_decide(norm(log1p(s)))``.
The image features, the area regressor and the batch-norm statistics of ``norm`` (shared with the
regressor's embedding) do not enter that classifier's fit, so it can be fitted again on other
maps, without images and in seconds: :func:`refit_decision` minimises the (weighted) cross-entropy
of ``cls_decide`` with an L2 penalty on its weights, by full-batch L-BFGS from the current weights
(deterministic: no sampling, no augmentation). Nothing but ``cls_decide`` changes, so the area
estimate Â, the saliency (the image classifier's CAM) and the ONNX interface stay the same.

:func:`extend_side_input` widens a network's side input to a newer statistics version (each
version's values begin with the previous version's): the new values get batch-norm statistics
from the given maps and zero weights everywhere, so the extended network gives the same Â and
the same p_explored until its decision is refitted on them.

Why: the decision is where a model learns what *our generator's* buildings look like (the
issue-15 gap); refitting it on maps of real buildings, or on the user's own buildings' maps,
costs one statistics pass over the maps instead of a training run.

:func:`collect_stats` computes the side input of every map of a data-set split (the maps the
training would have used: every snapshot with a known cell).
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from mapcomplete._io import atomic_open
from mapcomplete.errors import ConfigError, ModelError
from mapcomplete.grid import OccupancyGrid
from mapcomplete.grid.stats import STATS_VERSIONS, side_input
from mapcomplete.model.nets import CompletenessNet, model_from_config
from mapcomplete.model.side_input import stats_size

__all__ = ["StatsCache", "map_key", "StatsTable", "collect_stats", "DecisionFit", "decision_probabilities",
           "refit_decision", "extend_side_input", "newer_stats_versions"]

#: index of the class *explored* in the logits (softmax ``[:, 1]``)
_EXPLORED = 1


def map_key(grid: OccupancyGrid, stats: str) -> str:
    """A key of the map's content: SHA-1 of the side-input version, cell size, shape and cells."""
    h = hashlib.sha1(f"{stats}|{grid.resolution_m!r}|{grid.shape}|".encode())
    h.update(np.ascontiguousarray(grid.cells).tobytes())
    return h.hexdigest()


class StatsCache:
    """Side-input vectors by map content (:func:`map_key`), optionally kept in an ``.npz`` file.

    The statistics are the slow part of a refit (tens of ms per map); a cache lets several refits
    or evaluations of the same maps compute them once. :meth:`save` writes atomically."""

    def __init__(self, path: str | os.PathLike[str] | None = None) -> None:
        self.path = None if path is None else Path(path)
        self._values: dict[str, NDArray[np.float32]] = {}
        self._dirty = False
        if self.path is not None and self.path.exists():
            try:
                with np.load(self.path, allow_pickle=False) as z:
                    keys, vals = z["keys"], z["values"]
            except Exception as exc:  # numpy raises many types on a corrupt file
                raise ModelError(f"{self.path}: cannot read the statistics cache: {exc}") from None
            if vals.ndim != 2 or keys.shape != (vals.shape[0],):
                raise ModelError(f"{self.path}: not a statistics cache (keys {keys.shape}, values {vals.shape})")
            self._values = {str(k): v for k, v in zip(keys, vals.astype(np.float32))}

    def __len__(self) -> int:
        return len(self._values)

    def has(self, key: str) -> bool:
        """Whether the vector of the map with :func:`map_key` ``key`` is cached."""
        return key in self._values

    def get(self, grid: OccupancyGrid, stats: str) -> NDArray[np.float32]:
        """The ``stats`` side input of ``grid``, computed once."""
        key = map_key(grid, stats)
        v = self._values.get(key)
        if v is None:
            v = np.asarray(side_input(grid, stats), dtype=np.float32)
            self._values[key] = v
            self._dirty = True
        return v

    def items(self) -> dict[str, NDArray[np.float32]]:
        """A copy of the cached vectors by key (e.g. to send from a worker process)."""
        return dict(self._values)

    def update(self, items: dict[str, NDArray[np.float32]]) -> None:
        """Add precomputed vectors (e.g. from worker processes)."""
        for k, v in items.items():
            if k not in self._values:
                self._values[k] = np.asarray(v, dtype=np.float32)
                self._dirty = True

    def save(self) -> None:
        """Write the cache to its file (atomically), if it has one and anything new."""
        if self.path is None or not self._dirty:
            return
        widths = {v.shape for v in self._values.values()}
        if len(widths) > 1:
            raise ModelError(f"{self.path}: vectors of different lengths in one cache: {sorted(widths)}")
        keys = np.array(list(self._values), dtype="U40")
        vals = np.stack(list(self._values.values())) if self._values else np.zeros((0, 0), np.float32)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_open(self.path, "wb") as fh:
            np.savez(fh, keys=keys, values=vals)
        self._dirty = False


@dataclass(frozen=True)
class StatsTable:
    """The side input of a set of labelled maps: ``stats [N, K]``, ``explored [N]``, ``env [N]``."""

    stats: NDArray[np.float32]
    explored: NDArray[np.bool_]
    env: list[str]
    n_skipped: int = 0

    def __len__(self) -> int:
        return int(self.explored.shape[0])


def collect_stats(store: Any, split: str | Sequence[str] | None, *, stats: str, every: int = 1,
                  cache: StatsCache | None = None) -> StatsTable:
    """The ``stats`` side input (``"map-v1"``/``"map-v2"``) of every map of ``split`` of ``store``
    (a :class:`~mapcomplete.dataset.store.DatasetStore`); maps without a known cell are skipped
    and counted. ``every``: only every k-th map of each run, from its first (consecutive online
    maps 30 s apart are near copies); ``cache``: reuse and keep the vectors there."""
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ConfigError(f"every: expected an integer >= 1, got {every!r}")
    memo = cache if cache is not None else StatsCache()
    files = store.snapshots_by_file(split)
    values: list[NDArray[np.float32]] = []
    explored: list[bool] = []
    env: list[str] = []
    skipped = 0
    for file, snaps in files.items():
        rec = store.run(file)
        for i in snaps[::every]:
            g = rec.grid(i)
            if not g.known_mask.any():
                skipped += 1
                continue
            values.append(memo.get(g, stats))
            explored.append(bool(rec.explored[i]))
            env.append(rec.env)
    k = len(values[0]) if values else 0
    arr = np.stack(values).astype(np.float32) if values else np.zeros((0, k), np.float32)
    return StatsTable(stats=arr, explored=np.array(explored, dtype=np.bool_), env=env, n_skipped=skipped)


@dataclass(frozen=True)
class DecisionFit:
    """What :func:`refit_decision` did: maps, loss and accuracy (θ 0.5) before and after, on the
    fitting maps (in-sample figures: judge the refitted model on a validation split)."""

    n_maps: int
    n_explored: int
    l2: float
    iterations: int
    loss_before: float
    loss_after: float
    accuracy_before: float
    accuracy_after: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _check_net(net: CompletenessNet) -> None:
    if not isinstance(net, CompletenessNet):
        raise ModelError(f"expected a CompletenessNet, got {type(net).__name__}")
    if net.config.decision != "stats" or net.cls_decide is None or net.stats_embed is None:
        raise ModelError(f"the network's decision is {net.config.decision!r}: only a network with decision 'stats' "
                         "(p_explored from its map statistics alone) can have its decision refitted")


def _check_inputs(net: CompletenessNet, stats: Any, explored: Any, sample_weight: Any
                  ) -> tuple[NDArray[np.float32], NDArray[np.bool_], NDArray[np.float64]]:
    x = np.asarray(stats, dtype=np.float32)
    if x.ndim != 2 or x.shape[1] != net.n_stats:
        raise ModelError(f"stats: expected a [N, {net.n_stats}] array ({net.config.stats}), got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ModelError("stats: expected finite values, got NaN or infinity")
    y = np.asarray(explored)
    if y.ndim != 1 or y.shape[0] != x.shape[0]:
        raise ModelError(f"explored: expected {x.shape[0]} labels, got shape {y.shape}")
    y = y.astype(np.bool_)
    if x.shape[0] == 0:
        raise ModelError("no map to fit the decision on")
    if y.all() or not y.any():
        raise ModelError(f"the decision needs maps of both labels; all {x.shape[0]} maps are "
                         f"{'explored' if y.all() else 'not-explored'}")
    if sample_weight is None:
        w = np.ones(x.shape[0], dtype=np.float64)
    else:
        w = np.asarray(sample_weight, dtype=np.float64)
        if w.shape != (x.shape[0],) or not np.isfinite(w).all() or (w < 0).any() or w.sum() <= 0:
            raise ModelError(f"sample_weight: expected {x.shape[0]} finite weights >= 0 with a positive sum")
    return x, y, w


def _normalised(net: CompletenessNet, x: NDArray[np.float32]) -> torch.Tensor:
    assert net.stats_embed is not None  # checked by _check_net
    was = net.stats_embed.training
    net.stats_embed.eval()  # the running statistics, never this batch's: they also feed the regressor
    try:
        with torch.no_grad():
            z: torch.Tensor = net.stats_embed.normalised(torch.from_numpy(x))
    finally:
        net.stats_embed.train(was)
    return z


def decision_probabilities(net: CompletenessNet, stats: Any) -> NDArray[np.float64]:
    """p_explored of the network's statistics decision for ``stats [N, K]`` (no image needed)."""
    _check_net(net)
    x = np.asarray(stats, dtype=np.float32)
    if x.ndim != 2 or x.shape[1] != net.n_stats:
        raise ModelError(f"stats: expected a [N, {net.n_stats}] array ({net.config.stats}), got shape {x.shape}")
    assert net.cls_decide is not None
    with torch.no_grad():
        p = torch.softmax(net.cls_decide(_normalised(net, x)), dim=1)[:, _EXPLORED]
    return p.double().numpy()


def _loss_acc(logits: torch.Tensor, y: torch.Tensor, w: torch.Tensor) -> tuple[float, float]:
    ce = torch.nn.functional.cross_entropy(logits, y, reduction="none")
    loss = float((ce * w).sum() / w.sum())
    acc = float(((logits.argmax(1) == y).double() * w).sum() / w.sum())
    return loss, acc


def refit_decision(
    net: CompletenessNet,
    stats: Any,
    explored: Any,
    *,
    sample_weight: Any = None,
    l2: float = 1e-4,
    max_iter: int = 500,
) -> tuple[CompletenessNet, DecisionFit]:
    """A copy of ``net`` whose ``cls_decide`` is fitted to ``stats [N, K]`` / ``explored [N]``.

    Minimises the ``sample_weight``-weighted mean cross-entropy plus ``l2 * ||W||²`` (the bias is
    not penalised) by full-batch L-BFGS, starting from the network's current decision. ``net``
    itself is not changed. Returns the new network (eval mode) and a :class:`DecisionFit`.
    """
    _check_net(net)
    if isinstance(l2, bool) or not isinstance(l2, (int, float)) or not math.isfinite(l2) or l2 < 0:
        raise ConfigError(f"l2: expected a number >= 0, got {l2!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
        raise ConfigError(f"max_iter: expected an integer >= 1, got {max_iter!r}")
    x, y_np, w_np = _check_inputs(net, stats, explored, sample_weight)
    out = copy.deepcopy(net).eval()
    assert out.cls_decide is not None
    z = _normalised(out, x)
    y = torch.from_numpy(y_np.astype(np.int64))
    w = torch.from_numpy(w_np)
    layer = out.cls_decide
    for p in out.parameters():
        p.requires_grad_(False)
    params = [layer.weight, layer.bias]
    for p in params:
        p.requires_grad_(True)
    with torch.no_grad():
        loss_before, acc_before = _loss_acc(layer(z).double(), y, w)
    opt = torch.optim.LBFGS(params, lr=1.0, max_iter=max_iter, tolerance_grad=1e-9, tolerance_change=1e-12,
                            history_size=20, line_search_fn="strong_wolfe")
    w_sum = w.sum()

    def closure() -> torch.Tensor:
        opt.zero_grad()
        ce = torch.nn.functional.cross_entropy(layer(z).double(), y, reduction="none")
        loss = (ce * w).sum() / w_sum + float(l2) * (layer.weight.double() ** 2).sum()
        loss.backward()  # type: ignore[no-untyped-call]
        return loss

    opt.step(closure)
    iterations = int(opt.state[params[0]].get("n_iter", 0))
    for p in params:
        p.requires_grad_(False)
    with torch.no_grad():
        loss_after, acc_after = _loss_acc(layer(z).double(), y, w)
    for p in out.parameters():
        p.requires_grad_(True)
    fit = DecisionFit(n_maps=int(x.shape[0]), n_explored=int(y_np.sum()), l2=float(l2), iterations=iterations,
                      loss_before=loss_before, loss_after=loss_after, accuracy_before=acc_before,
                      accuracy_after=acc_after)
    return out.eval(), fit


def newer_stats_versions(stats: str) -> tuple[str, ...]:
    """The statistics versions that extend side input ``stats`` (its values first, then more)."""
    if stats not in STATS_VERSIONS:
        return ()
    return STATS_VERSIONS[STATS_VERSIONS.index(stats) + 1:]


def extend_side_input(net: CompletenessNet, stats: str, values: Any) -> CompletenessNet:
    """A copy of ``net`` whose side input is the newer statistics version ``stats``.

    ``values [N, K_new]`` are the new version's statistics of the maps the decision will be fitted
    on; the batch normalisation of the values the old version lacks takes their mean and variance
    (of ``log1p``), the embedding (the regressor's side input) and ``cls_decide`` take them with
    weight 0. So Â, the saliency and p_explored of the copy are those of ``net`` until
    :func:`refit_decision` fits the decision on all values. Raises ModelError unless ``stats``
    extends the network's own version.
    """
    _check_net(net)
    old = net.config.stats
    if stats not in STATS_VERSIONS:
        raise ConfigError(f"stats: expected one of {', '.join(STATS_VERSIONS)}, got {str(stats)[:40]!r}")
    if stats not in newer_stats_versions(old):
        raise ModelError(f"stats: {stats!r} does not extend the network's side input {old!r} "
                         f"(newer versions: {', '.join(newer_stats_versions(old)) or 'none'})")
    k_old, k_new = stats_size(old), stats_size(stats)
    x = np.asarray(values, dtype=np.float32)
    if x.ndim != 2 or x.shape[1] != k_new or x.shape[0] < 2:
        raise ModelError(f"values: expected a [N >= 2, {k_new}] array ({stats}), got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ModelError("values: expected finite values, got NaN or infinity")
    out = model_from_config(dataclasses.replace(net.config, stats=stats))
    src = net.state_dict()
    dst = out.state_dict()
    z = np.log1p(np.clip(x[:, k_old:], 0.0, None)).astype(np.float64)
    with torch.no_grad():
        for name, tensor in src.items():
            target = dst[name]
            if target.shape == tensor.shape:
                target.copy_(tensor)
                continue
            if name.endswith("norm.running_mean"):
                target[:k_old] = tensor
                target[k_old:] = torch.from_numpy(z.mean(axis=0)).to(target.dtype)
            elif name.endswith("norm.running_var"):
                target[:k_old] = tensor
                target[k_old:] = torch.from_numpy(np.maximum(z.var(axis=0, ddof=1), 1e-6)).to(target.dtype)
            elif name.endswith("norm.weight"):
                target[:k_old] = tensor
                target[k_old:] = 1.0
            elif name.endswith("norm.bias"):
                target[:k_old] = tensor
                target[k_old:] = 0.0
            elif target.ndim == 2 and tensor.ndim == 2 and target.shape[1] == k_new and tensor.shape[1] == k_old:
                target.zero_()
                target[:, :k_old] = tensor
            else:
                raise ModelError(f"extend_side_input: cannot widen {name} from {tuple(tensor.shape)} "
                                 f"to {tuple(target.shape)}")
    out.load_state_dict(dst)
    return out.eval()
