"""Grad-CAM saliency of the not-explored class, in the map's own cells and metres.

Grad-CAM (Selvaraju et al., 2017) weighs each channel of the backbone's last
feature map ``A`` ([C, h, w]) by the spatial mean of the gradient of a class
score with respect to it and keeps the positive part of the weighted sum:
``cam = ReLU(sum_k mean(d y / d A_k) * A_k)``. Here the class is
**not-explored** (index 0 of the classifier head) and ``y`` is, by default, its
logit (``target="class_logit"``, the original formulation); ``target="log_odds"``
uses ``logit_0 - logit_1`` instead, the quantity the softmax decision depends on.

The ``[h, w]`` map is upsampled bilinearly to the model image (``image_heat``,
``[S, S]``, scaled to [0, 1] by its maximum) and mapped back onto the grid's
cells with :func:`mapcomplete.grid.image.image_to_grid_cells`, which undoes the
crop to the known cells, the centring pad and the resize. In the grid's frame
(``heat``, ``[rows, cols]``) cells outside the model image get 0, obstacle cells
get 0 when ``mask_obstacles`` (default; an obstacle is never a place to explore),
and the result is scaled again so that its maximum is 1 (an all-zero map stays
all zero: the model found nothing that speaks for not-explored).

**CAM without torch.** The networks here end in global average pooling and a linear head
(:class:`~mapcomplete.model.nets.CompletenessNet`): ``y_c = w_c . mean_ij A[:, i, j] + b_c``. So
``d y_c / d A_k(i, j) = w_ck / (h w)`` at every cell, the Grad-CAM weights are ``w_ck / (h w)``
and Grad-CAM is ``ReLU(sum_k w_ck A_k) / (h w)``: the class activation map (CAM, Zhou et al.,
2016) up to a constant factor, which the scaling to [0, 1] removes. ``mapcomplete export`` adds
the per-class maps ``M_c = sum_k w_ck A_k`` (``class_maps`` ``[B, 2, h, w]``) to the ONNX graph,
and :func:`saliency_heat` computes ``ReLU(M_0)`` (``log_odds``: ``ReLU(M_0 - M_1)``) from one
onnxruntime run (``method="cam"``; ``"auto"``, the default, takes it whenever the estimator's
ONNX model has that output). ``method="grad-cam"`` (and a bare torch network) runs Grad-CAM in
PyTorch (the ``train`` extra). ``benchmarks/bench_cam.py`` measures the two against each other.

Implementation of Grad-CAM: a small forward hook on ``net.backbone`` captures the feature
map during the ordinary forward pass and ``torch.autograd.grad`` takes the
gradient; nothing is written to ``.grad`` of any parameter. The hook only
records calls made by the thread that registered it and is removed in a
``finally`` block, so concurrent calls on a shared model do not see each
other's tensors and no hook is left behind. The PyPI ``grad-cam`` package was
not used: it pulls opencv and torchvision in for ~30 lines of arithmetic, and
its hooks live on the wrapper object rather than per call.
"""

from __future__ import annotations

import io
import math
import os
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from mapcomplete._io import atomic_write_bytes
from mapcomplete._validation import check_int_at_least
from mapcomplete.errors import GridError, ModelError
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.grid.image import ImageTransform, image_to_grid_cells, map_to_model_image
from mapcomplete.grid.stats import side_input
from mapcomplete.model.regions import (
    FrontierLike,
    RankedFrontier,
    Region,
    extract_regions,
    rank_frontiers,
)

if TYPE_CHECKING:
    import torch

__all__ = [
    "NOT_EXPLORED_INDEX",
    "SaliencyTarget",
    "SALIENCY_TARGETS",
    "SaliencyMethod",
    "SALIENCY_METHODS",
    "class_activation_map",
    "has_class_maps",
    "upsample_bilinear",
    "SaliencyResult",
    "grad_cam",
    "saliency_heat",
    "compute_saliency",
    "render_saliency",
]

#: Index of the not-explored class in the classifier head's two logits.
NOT_EXPLORED_INDEX = 0
#: Index of the explored class.
EXPLORED_INDEX = 1

SaliencyTarget = Literal["class_logit", "log_odds"]
SALIENCY_TARGETS = ("class_logit", "log_odds")
#: ``cam``: from the ONNX model's ``class_maps`` (no torch); ``grad-cam``: PyTorch Grad-CAM;
#: ``auto``: ``cam`` when the model has ``class_maps``, else ``grad-cam``.
SaliencyMethod = Literal["auto", "cam", "grad-cam"]
SALIENCY_METHODS = ("auto", "cam", "grad-cam")


@dataclass(frozen=True, eq=False)
class SaliencyResult:
    """Saliency of one map.

    ``heat`` is ``[rows, cols]`` float32 in [0, 1] in the grid's frame;
    ``image_heat`` ``[S, S]`` float32 in [0, 1] in the model image's frame
    (``transform`` relates the two). ``regions`` and ``frontier_ranking`` are
    sorted best first. ``p_explored`` is the classifier's softmax probability of
    the explored class for this map.
    """

    heat: NDArray[np.float32]
    image_heat: NDArray[np.float32]
    regions: list[Region]
    frontier_ranking: list[RankedFrontier]
    p_explored: float
    transform: ImageTransform
    target: str
    resolution_m: float
    peak_x_m: float | None = None
    peak_y_m: float | None = None
    settings: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary (no arrays): probabilities, peak, regions and frontiers in metres."""
        return {
            "p_explored": self.p_explored,
            "p_not_explored": 1.0 - self.p_explored,
            "target_class": "not-explored",
            "target": self.target,
            "image_size": self.transform.size,
            "resolution_m": self.resolution_m,
            "peak": None if self.peak_x_m is None else {"x_m": self.peak_x_m, "y_m": self.peak_y_m},
            "regions": [r.to_dict() for r in self.regions],
            "frontiers": [f.to_dict() for f in self.frontier_ranking],
            "settings": dict(self.settings),
        }


# ----------------------------------------------------------------- torch side
def _resolve(model: Any, image_size: int | None) -> tuple[Any, int]:
    """(net, image size) of a ``CompletenessEstimator``-like object or a bare network."""
    from mapcomplete.model.files import require_train_extra

    require_train_extra("Grad-CAM saliency in PyTorch (method 'grad-cam', or a model without the ONNX "
                        "class_maps output)")
    import torch

    net = getattr(model, "torch_model", model)
    if not isinstance(net, torch.nn.Module):
        raise ModelError(
            f"saliency: expected a CompletenessEstimator or a torch.nn.Module, got {type(model).__name__}"
        )
    if not isinstance(getattr(net, "backbone", None), torch.nn.Module):
        raise ModelError("saliency: the network has no 'backbone' module (Grad-CAM hooks there)")
    if not isinstance(getattr(net, "cls_head", None), torch.nn.Module):
        raise ModelError(
            "saliency: the network has no classifier head ('cls_head'); Grad-CAM needs a "
            "classifier or two-head model, not a regressor"
        )
    if net.training:
        raise ModelError("saliency: the network is in training mode; call .eval() on it first")
    size = image_size
    if size is None:
        size = getattr(model, "image_size", None) or getattr(net, "image_size", None)
    if size is None:
        raise ModelError("saliency: image_size is not known for this network; pass image_size=")
    return net, check_int_at_least("image_size", size, 8, exc=ModelError)


def _input_tensor(net: Any, image: NDArray[np.float32]) -> torch.Tensor:
    """The network input for one model image: [1, 1, S, S] on the network's device and dtype.

    A ``CompletenessNet`` maps the image to ``2x - 1`` and replicates channels itself.
    """
    import torch

    try:
        p = next(net.parameters())
        device, dtype = p.device, p.dtype
    except StopIteration:
        device, dtype = torch.device("cpu"), torch.float32
    return torch.from_numpy(np.ascontiguousarray(image, dtype=np.float32))[None, None].to(device, dtype)


def _logits(out: Any) -> torch.Tensor:
    import torch

    logits = out.get("logits") if isinstance(out, dict) else out
    if not isinstance(logits, torch.Tensor) or logits.ndim != 2 or logits.shape[1] != 2:
        raise ModelError("saliency: the network must return 2 class logits ([B, 2] or dict(logits=...))")
    return logits


def grad_cam(
    net: Any, x: torch.Tensor, *, target: SaliencyTarget = "class_logit", stats: torch.Tensor | None = None
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Grad-CAM of the not-explored class on ``net.backbone``'s last feature map.

    ``x`` is one input [1, C, S, S]; ``stats`` [1, K] the side input of a network that takes
    one (``net.n_stats > 0``). Returns ``(cam, logits)``: ``cam`` [h, w]
    float32 >= 0 (not normalised), ``logits`` [2] float32.
    """
    import torch

    if target not in SALIENCY_TARGETS:
        raise ModelError(f"target: expected one of {list(SALIENCY_TARGETS)}, got {target!r}")
    owner = threading.get_ident()
    captured: list[torch.Tensor] = []

    def hook(_module: Any, _inputs: Any, output: Any) -> None:
        if threading.get_ident() == owner:
            captured.append(output[-1] if isinstance(output, (list, tuple)) else output)

    handle = net.backbone.register_forward_hook(hook)
    try:
        with torch.inference_mode(False), torch.enable_grad():
            xin = x.detach().clone().requires_grad_(True)  # a graph exists even if weights are frozen
            out = net(xin) if stats is None else net(xin, stats)
            logits = _logits(out)
            # a network whose p comes from the statistics alone (decision "stats") keeps its image
            # classifier as image_logits: the heat is that classifier's, p stays the decision's
            scored = _logits({"logits": out["image_logits"]}) if isinstance(out, dict) and "image_logits" in out \
                else logits
            if not captured:
                raise ModelError("saliency: the network's forward pass did not call its backbone")
            feats = captured[-1]
            if not isinstance(feats, torch.Tensor) or feats.ndim != 4:
                raise ModelError("saliency: the backbone must return a [B, C, h, w] feature map")
            score = scored[0, NOT_EXPLORED_INDEX]
            if target == "log_odds":
                score = score - scored[0, EXPLORED_INDEX]
            (grads,) = torch.autograd.grad(score, feats, retain_graph=False, allow_unused=False)
    finally:
        handle.remove()
    with torch.no_grad():
        weights = grads[0].mean(dim=(1, 2))  # [C]
        cam = torch.relu((weights[:, None, None] * feats[0].detach()).sum(dim=0))
    return (
        cam.detach().to(torch.float32).cpu().numpy(),
        logits.detach()[0].to(torch.float32).cpu().numpy(),
    )


def class_activation_map(class_maps: Any, *, target: SaliencyTarget = "class_logit") -> NDArray[np.float32]:
    """CAM of the not-explored class from the per-class maps ``[2, h, w]`` (``M_c = sum_k w_ck A_k``):
    ``ReLU(M_0)``, or ``ReLU(M_0 - M_1)`` for ``target="log_odds"`` (module docstring)."""
    if target not in SALIENCY_TARGETS:
        raise ModelError(f"target: expected one of {list(SALIENCY_TARGETS)}, got {target!r}")
    m = np.asarray(class_maps, dtype=np.float32)
    if m.ndim != 3 or m.shape[0] != 2:
        raise ModelError(f"class_maps: expected [2, h, w], got shape {m.shape}")
    score = m[NOT_EXPLORED_INDEX] - m[EXPLORED_INDEX] if target == "log_odds" else m[NOT_EXPLORED_INDEX]
    return np.maximum(score, 0.0).astype(np.float32)


def _bilinear_axis(n_in: int, n_out: int) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float32]]:
    """Source indices and weights along one axis, as PyTorch's bilinear ``align_corners=False``."""
    scale = n_in / n_out
    src = np.maximum((np.arange(n_out, dtype=np.float64) + 0.5) * scale - 0.5, 0.0)
    i0 = np.minimum(np.floor(src).astype(np.intp), n_in - 1)
    i1 = np.minimum(i0 + 1, n_in - 1)
    return i0, i1, (src - i0).astype(np.float32)


def upsample_bilinear(image: Any, size: int) -> NDArray[np.float32]:
    """Bilinear resize of ``image`` [h, w] to [size, size] with pixel centres aligned
    (``torch.nn.functional.interpolate(..., mode="bilinear", align_corners=False)``), in numpy."""
    a = np.asarray(image, dtype=np.float32)
    if a.ndim != 2 or a.size == 0:
        raise ModelError(f"upsample: expected a non-empty [h, w] array, got shape {a.shape}")
    r0, r1, wr = _bilinear_axis(a.shape[0], size)
    c0, c1, wc = _bilinear_axis(a.shape[1], size)
    rows = a[r0] * (1.0 - wr)[:, None] + a[r1] * wr[:, None]
    out: NDArray[np.float32] = (rows[:, c0] * (1.0 - wc)[None, :] + rows[:, c1] * wc[None, :]).astype(np.float32)
    return out


def _upsample(cam: NDArray[np.float32], size: int) -> NDArray[np.float32]:
    """Bilinear upsampling (pixel centres aligned) of ``cam`` to [size, size], scaled to [0, 1]."""
    up: NDArray[np.float32] = np.maximum(upsample_bilinear(cam, size), 0.0).astype(np.float32)
    top = float(up.max())
    if top > 0.0 and math.isfinite(top):
        up /= top
    else:
        up[:] = 0.0
    return up


def _to_grid(
    image_heat: NDArray[np.float32], transform: ImageTransform, grid: OccupancyGrid, *, mask_obstacles: bool
) -> NDArray[np.float32]:
    heat = image_to_grid_cells(image_heat, transform, grid.shape, fill=0.0)
    if mask_obstacles:
        heat[grid.cells == int(Cell.OCCUPIED)] = 0.0
    top = float(heat.max())
    if top > 0.0:
        heat /= top
    return heat


def _check_grid(grid: Any) -> OccupancyGrid:
    if not isinstance(grid, OccupancyGrid):
        raise GridError(f"grid: expected an OccupancyGrid, got {type(grid).__name__}")
    if not bool(grid.known_mask.any()):
        raise GridError("saliency: the map has no known cell")
    return grid


def saliency_heat(
    model: Any,
    grid: OccupancyGrid,
    *,
    image_size: int | None = None,
    target: SaliencyTarget = "class_logit",
    mask_obstacles: bool = True,
    method: SaliencyMethod = "auto",
) -> tuple[NDArray[np.float32], NDArray[np.float32], ImageTransform, float]:
    """Only the heat maps: ``(heat [rows, cols], image_heat [S, S], transform, p_explored)``.

    The fast path for callers that need no regions or frontiers (the guided explorer).
    ``method``: :data:`SALIENCY_METHODS` (module docstring).
    """
    g = _check_grid(grid)
    if target not in SALIENCY_TARGETS:
        raise ModelError(f"target: expected one of {list(SALIENCY_TARGETS)}, got {target!r}")
    if method not in SALIENCY_METHODS:
        raise ModelError(f"method: expected one of {list(SALIENCY_METHODS)}, got {method!r}")
    if method == "cam" or (method == "auto" and has_class_maps(model)):
        if not has_class_maps(model):
            raise ModelError("saliency method 'cam' needs a CompletenessEstimator whose model.onnx has the "
                             "class_maps output; re-export the model with 'mapcomplete export'")
        size = int(model.image_size)
        image, transform = map_to_model_image(g, size=size, resize=model.resize)
        vec = model.side_input(g) if getattr(model, "n_stats", 0) else None
        maps, p_explored = model.class_maps(image, vec)
        cam = class_activation_map(maps, target=target)
    else:
        net, size = _resolve(model, image_size)
        cfg = getattr(net, "config", None)
        resize = getattr(model, "resize", None) or getattr(cfg, "resize", "obstacle")
        image, transform = map_to_model_image(g, size=size, resize=resize)
        x = _input_tensor(net, image)
        stats = None
        if getattr(net, "n_stats", 0):
            import torch

            # an estimator keeps the latest grid's values (computed once with its predict)
            vec = model.side_input(g) if callable(getattr(model, "side_input", None)) else side_input(g, net.config.stats)
            stats = torch.from_numpy(vec[None]).to(x.device, x.dtype)
        cam, logits = grad_cam(net, x, target=target, stats=stats)
        z = logits.astype(np.float64)
        z = z - z.max()
        p_explored = float((np.exp(z) / np.exp(z).sum())[EXPLORED_INDEX])
    image_heat = _upsample(cam, size)
    heat = _to_grid(image_heat, transform, g, mask_obstacles=bool(mask_obstacles))
    return heat, image_heat, transform, float(p_explored)


def has_class_maps(model: Any) -> bool:
    """Whether ``model`` is an estimator that gives CAM without torch (ONNX ``class_maps`` output)."""
    return bool(getattr(model, "has_class_maps", False)) and callable(getattr(model, "class_maps", None))


def compute_saliency(
    model: Any,
    grid: OccupancyGrid,
    *,
    image_size: int | None = None,
    target: SaliencyTarget = "class_logit",
    mask_obstacles: bool = True,
    region_threshold: float = 0.5,
    min_region_m2: float = 0.25,
    frontiers: Sequence[FrontierLike] | None = None,
    frontier_radius_m: float = 1.0,
    frontier_min_size_m: float | None = None,
    method: SaliencyMethod = "auto",
) -> SaliencyResult:
    """Grad-CAM saliency of the not-explored class for ``grid``, with regions and ranked frontiers.

    ``model`` is a ``CompletenessEstimator`` (its ``torch_model`` and ``image_size``
    are used) or a bare network in eval mode with ``backbone`` and ``cls_head``
    (then pass ``image_size`` unless the network has that attribute).
    ``method``: ``auto`` (CAM from the ONNX ``class_maps`` when the estimator has them, else
    Grad-CAM in PyTorch), ``cam`` or ``grad-cam``; ``settings["method"]`` says which ran.
    ``region_threshold`` (fraction of the maximum heat) and ``min_region_m2`` (m²)
    go to :func:`extract_regions`; ``frontiers`` (default: the grid's frontiers
    found by ``mapcomplete.sim.find_frontiers``, at least ``frontier_min_size_m``
    long when given) are ranked by :func:`rank_frontiers` within
    ``frontier_radius_m`` (m).
    """
    g = _check_grid(grid)
    used = "cam" if method == "cam" or (method == "auto" and has_class_maps(model)) else "grad-cam"
    heat, image_heat, transform, p_explored = saliency_heat(
        model, g, image_size=image_size, target=target, mask_obstacles=mask_obstacles, method=method
    )
    regions = extract_regions(heat, g, threshold=region_threshold, min_area_m2=min_region_m2)
    if frontiers is None:
        from mapcomplete.sim.frontiers import find_frontiers

        kwargs: dict[str, Any] = {"resolution_m": g.resolution_m}
        if frontier_min_size_m is not None:
            kwargs["min_size_m"] = frontier_min_size_m
        frontiers = list(find_frontiers(g.cells, **kwargs))
    ranking = rank_frontiers(heat, frontiers, g, radius_m=frontier_radius_m)
    peak_x: float | None = None
    peak_y: float | None = None
    if float(heat.max()) > 0.0:
        r, c = np.unravel_index(int(np.argmax(heat)), heat.shape)
        px, py = g.cell_to_world(r, c)
        peak_x, peak_y = float(px), float(py)
    return SaliencyResult(
        heat=heat,
        image_heat=image_heat,
        regions=regions,
        frontier_ranking=ranking,
        p_explored=p_explored,
        transform=transform,
        target=target,
        resolution_m=g.resolution_m,
        peak_x_m=peak_x,
        peak_y_m=peak_y,
        settings={
            "mask_obstacles": bool(mask_obstacles),
            "region_threshold": float(region_threshold),
            "min_region_m2": float(min_region_m2),
            "frontier_radius_m": float(frontier_radius_m),
            "method": used,
        },
    )


# ------------------------------------------------------------------ rendering
def render_saliency(
    grid: OccupancyGrid,
    result: SaliencyResult,
    out_png: str | os.PathLike[str],
    *,
    title: str | None = None,
    alpha: float = 0.6,
    cmap: str = "inferno",
    max_frontiers: int = 5,
    dpi: int = 120,
) -> Path:
    """Write a PNG of the map with the heat map over it; returns the path.

    Obstacles are dark, unknown grey, free white; the heat is a colormap whose
    opacity grows with the heat (0 = transparent, 1 = ``alpha``); regions are
    numbered circles at their centroids (1 = best) and the ``max_frontiers`` best
    frontiers' goals are cyan triangles. Axes are in metres in the map frame
    (the grid's local frame when its origin is rotated). Written atomically.
    """
    from matplotlib import colormaps
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    g = _check_grid(grid)
    if result.heat.shape != g.shape:
        raise GridError(f"render_saliency: the result's heat has shape {result.heat.shape}, the grid {g.shape}")
    if not (0.0 < alpha <= 1.0):
        raise GridError(f"alpha: expected a number in (0, 1], got {alpha!r}")
    try:
        colormap = colormaps[cmap]
    except KeyError:
        raise GridError(f"cmap: unknown matplotlib colormap {cmap!r}") from None
    out = Path(out_png)
    if out.suffix.lower() != ".png":
        raise GridError(f"{out}: the saliency image must be a .png file")

    base = np.empty(g.shape + (3,), np.float32)
    base[g.cells == int(Cell.UNKNOWN)] = 0.62
    base[g.cells == int(Cell.FREE)] = 1.0
    base[g.cells == int(Cell.OCCUPIED)] = 0.08
    heat = np.clip(result.heat, 0.0, 1.0)
    overlay = colormap(heat).astype(np.float32)
    overlay[..., 3] = alpha * heat

    rotated = abs(g.origin.yaw) > 1e-12
    x0, y0 = (0.0, 0.0) if rotated else (g.origin.x, g.origin.y)
    w_m, h_m = g.extent_m
    extent = (x0, x0 + w_m, y0, y0 + h_m)

    def local(xw: float, yw: float) -> tuple[float, float]:
        if not rotated:
            return xw, yw
        dx, dy = xw - g.origin.x, yw - g.origin.y
        cy, sy = math.cos(g.origin.yaw), math.sin(g.origin.yaw)
        return cy * dx + sy * dy, -sy * dx + cy * dy

    aspect = g.height / max(1, g.width)
    fig = Figure(figsize=(7.0, max(3.0, min(12.0, 6.0 * aspect + 1.0))), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.imshow(base, origin="lower", extent=extent, interpolation="nearest")
    ax.imshow(overlay, origin="lower", extent=extent, interpolation="nearest")
    for rank, reg in enumerate(result.regions, start=1):
        lx, ly = local(reg.centroid_x_m, reg.centroid_y_m)
        ax.plot(lx, ly, "o", ms=14, mfc="none", mec="#00c000", mew=2.0)
        ax.annotate(str(rank), (lx, ly), color="#00a000", fontsize=9, fontweight="bold",
                    ha="center", va="center")
    for fr in result.frontier_ranking[: max(0, int(max_frontiers))]:
        lx, ly = local(fr.goal_x_m, fr.goal_y_m)
        ax.plot(lx, ly, "^", ms=7, mfc="#00d0ff", mec="black", mew=0.6)
    sm = fig.colorbar(
        _scalar_mappable(colormap), ax=ax, fraction=0.046, pad=0.04, label="not-explored saliency"
    )
    sm.ax.tick_params(labelsize=8)
    frame = "grid frame" if rotated else "map frame"
    ax.set_xlabel(f"x (m, {frame})")
    ax.set_ylabel(f"y (m, {frame})")
    head = title if title is not None else "Grad-CAM: not-explored"
    ax.set_title(f"{head}  (p_explored = {result.p_explored:.2f})", fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    atomic_write_bytes(out, buf.getvalue())
    return out


def _scalar_mappable(colormap: Any) -> Any:
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    return ScalarMappable(norm=Normalize(0.0, 1.0), cmap=colormap)
