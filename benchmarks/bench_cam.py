"""CAM from the ONNX model's ``class_maps`` (no torch) against PyTorch Grad-CAM, on real partial maps.

    python benchmarks/bench_cam.py [--model DIR] [--maps 60] [--envs 6] [--seed 2030]
                                   [--compare-onnx OLD.onnx]

The maps are snapshots (every 60 s of simulated time) of explorations of ``--envs`` generated
medium buildings (seed ``--seed``), ``--maps`` of them spread evenly over the runs. For each map
and both targets (``class_logit``, ``log_odds``) the heat in the model image (``image_heat``,
[S, S] in [0, 1]) and in the grid (``heat``) of ``method="cam"`` (onnxruntime) and
``method="grad-cam"`` (PyTorch, from ``model.pt``) are compared: max absolute difference,
Pearson correlation (over maps where either is non-zero), whether the peak cell is the same (and, where not, whether
it is a tie: CAM's peak cell holds Grad-CAM's maximum to 1e-5), and
p_explored of the two. Timing: median ms per map of ``saliency_heat`` (preprocessing included),
one thread each. With ``--compare-onnx``, p_explored and area_fraction of another ONNX file (e.g.
the model before it was re-exported with ``class_maps``) on the same maps: max absolute difference.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402


def exploration_maps(n_maps: int, n_envs: int, seed: int) -> list[Any]:
    """``n_maps`` partial maps from explorations of ``n_envs`` generated medium buildings."""
    from mapcomplete.envs.generate import generate_environments
    from mapcomplete.sim import SimConfig, run_exploration

    per_run: list[list[Any]] = []
    for i, env in enumerate(generate_environments(n_envs, seed=seed, size="medium")):
        grids: list[Any] = []
        run_exploration(env, SimConfig(), seed=seed + i, snapshot_every_s=60.0,
                        observer=lambda s, g=grids: g.append(s.grid) if s.grid.known_mask.any() else None)
        per_run.append(grids)
    want = max(1, n_maps // max(1, len(per_run)))
    out: list[Any] = []
    for grids in per_run:
        idx = np.unique(np.linspace(0, len(grids) - 1, min(want, len(grids))).round().astype(int))
        out.extend(grids[i] for i in idx)
    return out[:n_maps]


def _corr(a: np.ndarray, b: np.ndarray) -> float | None:
    a, b = a.ravel().astype(np.float64), b.ravel().astype(np.float64)
    if a.std() == 0.0 or b.std() == 0.0:
        return None
    return float(np.corrcoef(a, b)[0, 1])


def _median_ms(fn: Any, items: list[Any]) -> float:
    fn(items[0])
    times = []
    for it in items:
        t0 = time.perf_counter()
        fn(it)
        times.append((time.perf_counter() - t0) * 1e3)
    return float(statistics.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=None, help="model directory (default: the shipped model)")
    ap.add_argument("--maps", type=int, default=60)
    ap.add_argument("--envs", type=int, default=6)
    ap.add_argument("--seed", type=int, default=2030)
    ap.add_argument("--compare-onnx", default=None, metavar="OLD.onnx")
    args = ap.parse_args()

    import torch

    from mapcomplete.model.infer import CompletenessEstimator
    from mapcomplete.model.saliency import saliency_heat

    torch.set_num_threads(1)
    est = CompletenessEstimator.load(args.model, backend="onnx", num_threads=1)
    if not est.has_class_maps:
        raise SystemExit(f"error: {est.model_name} has no class_maps output; re-export it with mapcomplete export")
    t0 = time.perf_counter()
    maps = exploration_maps(args.maps, args.envs, args.seed)
    maps_s = time.perf_counter() - t0
    _ = est.torch_model  # load the PyTorch network once, outside the timing

    figures: dict[str, Any] = {"n_maps": len(maps), "n_envs": args.envs, "seed": args.seed,
                               "maps_build_s": round(maps_s, 1), "model": est.model_name,
                               "image_size": est.image_size}
    for target in ("class_logit", "log_odds"):
        img_diff, grid_diff, corrs, peaks_same, peaks_tied, p_diff, n_zero = [], [], [], 0, 0, [], 0
        for g in maps:
            hc, ic, _, pc = saliency_heat(est, g, target=target, method="cam")
            hg, ig, _, pg = saliency_heat(est, g, target=target, method="grad-cam")
            img_diff.append(float(np.abs(ic - ig).max()))
            grid_diff.append(float(np.abs(hc - hg).max()))
            p_diff.append(abs(pc - pg))
            if ic.max() == 0.0 and ig.max() == 0.0:
                n_zero += 1
                peaks_same += 1
                peaks_tied += 1
                continue
            c = _corr(ic, ig)
            if c is not None:
                corrs.append(c)
            peaks_same += int(np.argmax(hc) == np.argmax(hg))
            # another argmax is a tie: Grad-CAM's heat at CAM's peak cell is its maximum to 1e-5
            peaks_tied += int(float(hg.flat[int(np.argmax(hc))]) >= float(hg.max()) - 1e-5)
        figures[target] = {
            "image_heat_max_abs_diff": max(img_diff),
            "image_heat_mean_of_max_abs_diff": float(np.mean(img_diff)),
            "grid_heat_max_abs_diff": max(grid_diff),
            "correlation_min": min(corrs) if corrs else None,
            "correlation_mean": float(np.mean(corrs)) if corrs else None,
            "same_peak_cell": f"{peaks_same}/{len(maps)}",
            "peak_cell_of_cam_is_a_grad_cam_peak_to_1e-5": f"{peaks_tied}/{len(maps)}",
            "maps_with_no_heat_in_both": n_zero,
            "p_explored_max_abs_diff": max(p_diff),
        }
    figures["ms_per_map"] = {
        "cam_onnx": round(_median_ms(lambda g: saliency_heat(est, g, method="cam"), maps), 2),
        "grad_cam_torch": round(_median_ms(lambda g: saliency_heat(est, g, method="grad-cam"), maps), 2),
        "predict_onnx": round(_median_ms(est.predict, maps), 2),
    }
    if args.compare_onnx:
        old = CompletenessEstimator.load(args.compare_onnx, backend="onnx", num_threads=1, calibration=False)
        new, prev = est.predict_many(maps), old.predict_many(maps)
        figures["compare_onnx"] = {
            "other": str(args.compare_onnx),
            "p_explored_max_abs_diff": max(abs(a.p_explored - b.p_explored) for a, b in zip(new, prev)),
            "area_fraction_max_abs_diff": max(abs((a.area_fraction or 0.0) - (b.area_fraction or 0.0))
                                              for a, b in zip(new, prev)),
            "explored_calls_differ": sum(a.explored != b.explored for a, b in zip(new, prev)),
        }
    emit("cam", figures)


if __name__ == "__main__":
    main()
