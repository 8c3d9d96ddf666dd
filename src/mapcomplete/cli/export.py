"""``mapcomplete export``: a trained model to ONNX for CPU inference."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

ORDER = 52


def register(sub: Any) -> None:
    p = sub.add_parser(
        "export", help="export a trained model to ONNX",
        description="Export MODEL_DIR (model.pt, or classifier/ and regressor/ sub-directories) or one "
                    "checkpoint file to ONNX: input 'image' [B,1,S,S], outputs p_explored [B] and "
                    "area_fraction [B], dynamic batch.",
    )
    p.add_argument("model", metavar="MODEL_DIR", help="model directory or checkpoint (.pt)")
    p.add_argument("--out", default=None, metavar="FILE", help="output .onnx (default: MODEL_DIR/model.onnx)")
    p.add_argument("--opset", type=int, default=17, help="ONNX opset (default 17)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mapcomplete.cli.common import ensure_output_file
    from mapcomplete.model.files import require_train_extra

    require_train_extra("mapcomplete export", ("torch", "onnx"))
    from mapcomplete.model.export import export_onnx

    src = Path(args.model)
    out = Path(args.out) if args.out else (src / "model.onnx" if src.is_dir() else src.with_suffix(".onnx"))
    ensure_output_file(out)
    path = export_onnx(src, out, opset=args.opset)
    print(path)
    return 0
