"""``mapcomplete predict MAP...``: is each map explored enough, and how much of it is explored?"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any

from mapcomplete.cli.common import add_map_options, ensure_output_file, load_map_arg

ORDER = 54


def register(sub: Any) -> None:
    p = sub.add_parser(
        "predict", help="estimate p_explored and the explored-area fraction of map files",
        description="Run the completeness model on each map (ROS map YAML, image with --resolution, or .npz) "
                    "and print p_explored, explored (judgeable and p_explored >= threshold), area_fraction, "
                    "judgeable (known area >= --min-known-m2), known_m2, threshold, model and latency_ms; "
                    "p_calibrated (with the model's calibration.json) and how much is left: known_free_m2, "
                    "estimated_total_free_m2 (known free / area_fraction), remaining_free_m2 and its interval "
                    "remaining_free_m2_low / _high. "
                    "Uses the shipped default model unless --model is given.",
    )
    p.add_argument("maps", nargs="+", metavar="MAP", help="map files")
    p.add_argument("--model", default=None, metavar="M",
                   help="model directory, model.onnx or model.pt (default: the shipped model)")
    p.add_argument("--threshold", type=float, default=0.5, metavar="T",
                   help="p_explored at or above which a map is explored (default 0.5; 0.8 is conservative)")
    p.add_argument("--min-known-m2", type=float, default=None, metavar="M2",
                   help="smallest known area (m2) of a map the model judges; smaller maps are reported "
                        "judgeable: false, explored: false (default 5)")
    p.add_argument("--backend", choices=("auto", "onnx", "torch"), default="auto",
                   help="inference backend (default auto: ONNX when available)")
    add_map_options(p)
    p.add_argument("--json", action="store_true", help="one JSON object per map, one per line")
    p.add_argument("--saliency", default=None, metavar="OUT.png",
                   help="also write a Grad-CAM saliency image and report its regions of interest and ranked "
                        "frontiers (with several maps: OUT_<map name>.png, OUT_<folder>_<map name>.png when "
                        "two maps share a name)")
    p.set_defaults(func=run)


def saliency_paths(out: Path, maps: list[str]) -> list[Path]:
    """One saliency PNG per map, never two maps on one file.

    One map: ``out`` itself. Several: ``OUT_<stem>.png``; maps whose stems collide get their
    folder's name too (``OUT_<folder>_<stem>.png``), and any name still shared (the same file
    given twice) the map's position in the list (``..._<i>.png``, from 1).
    """
    suffix = out.suffix or ".png"
    if len(maps) == 1:
        return [out]
    stems = [Path(m).stem for m in maps]
    stem_count = Counter(stems)
    tags = [f"{Path(m).resolve().parent.name}_{s}" if stem_count[s] > 1 else s for m, s in zip(maps, stems)]
    tag_count = Counter(tags)
    tags = [f"{t}_{i}" if tag_count[t] > 1 else t for i, t in enumerate(tags, start=1)]
    names = [f"{out.stem}_{t}{suffix}" for t in tags]
    while len(set(names)) < len(names):  # 'A_map' given as a stem and as folder_stem: add the position
        dup = {n for n in names if names.count(n) > 1}
        names = [f"{Path(n).stem}_{i}{suffix}" if n in dup else n for i, n in enumerate(names, start=1)]
    return [out.with_name(n) for n in names]


def run(args: argparse.Namespace) -> int:
    from mapcomplete.errors import ModelError
    from mapcomplete.model.infer import CompletenessEstimator

    outs: list[Path | None] = [None] * len(args.maps)
    if args.saliency:  # check where the images go before any map is predicted, not after
        outs = list(saliency_paths(ensure_output_file(args.saliency, suffix=".png"), args.maps))
        for out in outs:
            ensure_output_file(out, suffix=".png")
    grids = []
    for name in args.maps:  # read and check every map first: a bad file stops before any output
        grid = load_map_arg(name, args)  # cli.main prints any error as one 'error:' line
        if not grid.known_mask.any():
            raise ModelError(f"{name}: the map has no known cell (all unknown); there is nothing to estimate")
        grids.append(grid)
    load_kw: dict[str, Any] = {} if args.min_known_m2 is None else {"min_known_m2": args.min_known_m2}
    est = CompletenessEstimator.load(args.model, backend=args.backend, threshold=args.threshold, **load_kw)
    for name, grid, out in zip(args.maps, grids, outs):
        pred = est.predict(grid)
        record: dict[str, Any] = {"file": name, **pred.to_dict(), "model": est.model_name}
        regions: list[dict[str, Any]] = []
        if out is not None:
            from mapcomplete.model.saliency import compute_saliency, render_saliency

            result = compute_saliency(est, grid)
            record["saliency"] = str(render_saliency(grid, result, out))
            summary = result.to_dict()
            regions = summary["regions"]
            record["regions"] = regions
            record["frontiers"] = summary["frontiers"]
        if args.json:
            sys.stdout.write(json.dumps(record, sort_keys=True) + "\n")
        else:
            sys.stdout.write(_text(name, pred, record, regions))
        sys.stdout.flush()
    return 0


def _text(name: str, pred: Any, record: dict[str, Any], regions: list[dict[str, Any]]) -> str:
    area = "n/a" if pred.area_fraction is None else f"{pred.area_fraction:.3f}"
    if not pred.judgeable:
        verdict = f"not-judgeable ({pred.known_m2:.2f} m2 known < min_known_m2 {pred.min_known_m2:g} m2)"
    else:
        verdict = "explored" if pred.explored else "not-explored"
    extra = f"  saliency {record['saliency']}" if "saliency" in record else ""
    lines = [f"{name}: {verdict}  p_explored {pred.p_explored:.3f} (threshold {pred.threshold:g})  "
             f"area_fraction {area}  {pred.latency_ms:.1f} ms{extra}"]
    lines += _left_lines(pred)  # issue 16: calibrated p and how much is left
    for rank, r in enumerate(regions[:3], start=1):
        lines.append(f"  region {rank}: ({r['centroid_x_m']:.2f}, {r['centroid_y_m']:.2f}) m, "
                     f"{r['area_m2']:.2f} m2, score {r['score']:.2f}")
    if "frontiers" in record:
        lines.append(f"  frontiers: {len(record['frontiers'])}")
    return "\n".join(lines) + "\n"


def _left_lines(pred: Any) -> list[str]:
    """The calibrated p (with a calibration.json) and the estimated free area still unseen."""
    out = []
    if getattr(pred, "p_calibrated", None) is not None:
        out.append(f"  p_calibrated {pred.p_calibrated:.3f}")
    if getattr(pred, "remaining_free_m2", None) is not None:
        lo, hi = pred.remaining_free_m2_low, pred.remaining_free_m2_high
        band = "" if lo is None else f" (90 % interval {lo:.0f} to {'unbounded' if hi is None else f'{hi:.0f}'} m2)"
        out.append(f"  left: ~{pred.remaining_free_m2:.0f} m2 of free area{band} of an estimated "
                   f"{pred.estimated_total_free_m2:.0f} m2 ({pred.known_free_m2:.0f} m2 known free)")
    return out
