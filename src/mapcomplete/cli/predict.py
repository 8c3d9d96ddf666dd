"""``mapcomplete predict MAP...``: is each map explored enough, and how much of it is explored?"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from mapcomplete.cli.common import add_map_options, load_map_arg

ORDER = 54


def register(sub: Any) -> None:
    p = sub.add_parser(
        "predict", help="estimate p_explored and the explored-area fraction of map files",
        description="Run the completeness model on each map (ROS map YAML, image with --resolution, or .npz) "
                    "and print p_explored, explored (p_explored >= threshold), area_fraction, threshold, "
                    "model and latency_ms. Uses the shipped default model unless --model is given.",
    )
    p.add_argument("maps", nargs="+", metavar="MAP", help="map files")
    p.add_argument("--model", default=None, metavar="M",
                   help="model directory, model.onnx or model.pt (default: the shipped model)")
    p.add_argument("--threshold", type=float, default=0.5, metavar="T",
                   help="p_explored at or above which a map is explored (default 0.5; 0.8 is conservative)")
    p.add_argument("--backend", choices=("auto", "onnx", "torch"), default="auto",
                   help="inference backend (default auto: ONNX when available)")
    add_map_options(p)
    p.add_argument("--json", action="store_true", help="one JSON object per map, one per line")
    p.add_argument("--saliency", default=None, metavar="OUT.png",
                   help="also write a Grad-CAM saliency image (with several maps: OUT_<map name>.png)")
    p.set_defaults(func=run)


def _saliency_path(out: Path, map_path: Path, n_maps: int) -> Path:
    if n_maps == 1:
        return out
    return out.with_name(f"{out.stem}_{map_path.stem}{out.suffix or '.png'}")


def run(args: argparse.Namespace) -> int:
    from mapcomplete.errors import ModelError
    from mapcomplete.model.infer import CompletenessEstimator

    grids = []
    for name in args.maps:  # read and check every map first: a bad file stops before any output
        grid = load_map_arg(name, args)  # cli.main prints any error as one 'error:' line
        if not grid.known_mask.any():
            raise ModelError(f"{name}: the map has no known cell (all unknown); there is nothing to estimate")
        grids.append(grid)
    est = CompletenessEstimator.load(args.model, backend=args.backend, threshold=args.threshold)
    for name, grid in zip(args.maps, grids):
        pred = est.predict(grid)
        record: dict[str, Any] = {"file": name, **pred.to_dict(), "model": est.model_name}
        if args.saliency:
            from mapcomplete.model.saliency import compute_saliency, render_saliency

            out = _saliency_path(Path(args.saliency), Path(name), len(args.maps))
            result = compute_saliency(est, grid)
            record["saliency"] = str(render_saliency(grid, result, out))
        if args.json:
            sys.stdout.write(json.dumps(record, sort_keys=True) + "\n")
        else:
            area = "n/a" if pred.area_fraction is None else f"{pred.area_fraction:.3f}"
            verdict = "explored" if pred.explored else "not-explored"
            extra = f"  saliency {record['saliency']}" if "saliency" in record else ""
            sys.stdout.write(f"{name}: {verdict}  p_explored {pred.p_explored:.3f} (threshold {pred.threshold:g})  "
                             f"area_fraction {area}  {pred.latency_ms:.1f} ms{extra}\n")
    return 0
