"""``mapcomplete train``: train a completeness network on a data set."""

from __future__ import annotations

import argparse
from typing import Any

from mapcomplete.cli.common import ensure_output_dir, print_json, progress_enabled

ORDER = 50


def register(sub: Any) -> None:
    p = sub.add_parser(
        "train", help="train a completeness model (classifier, regressor or two-head)",
        description="Train a completeness network on a data set built by 'mapcomplete dataset build'. "
                    "Writes best.pt, last.pt, model.pt, metrics.csv, metrics.json, config.yaml and the data "
                    "set's metadata.json into MODEL_DIR. Deterministic for a given config seed.",
    )
    p.add_argument("--config", required=True, metavar="CONFIG", help="YAML config (configs/default.yaml, "
                   "configs/reference.yaml); missing keys take the defaults")
    p.add_argument("--data", required=True, metavar="DATA", help="data set directory")
    p.add_argument("--out", required=True, metavar="MODEL_DIR", help="output directory")
    p.add_argument("--device", default="cpu", help="cpu (default), cuda or cuda:N")
    p.add_argument("--resume", action="store_true", help="continue from MODEL_DIR/last.pt")
    p.add_argument("--epochs", type=int, default=None, metavar="N", help="override the config's epochs")
    p.add_argument("--pretrained", default=None, metavar="FILE",
                   help="local ImageNet state dict of the backbone (overrides the config's 'pretrained')")
    p.add_argument("--seed", type=int, default=None, help="override the config's seed")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mapcomplete.model.files import require_train_extra

    require_train_extra("mapcomplete train", ("torch", "timm"))
    from mapcomplete.model.train import load_config, train

    ensure_output_dir(args.out)
    config = load_config(args.config)
    changes: dict[str, Any] = {}
    if args.epochs is not None:
        changes["epochs"] = args.epochs
    if args.pretrained is not None:
        changes["pretrained"] = args.pretrained
    if args.seed is not None:
        changes["seed"] = args.seed
    if changes:
        config = config.replace(**changes)
    result = train(config, data_dir=args.data, out_dir=args.out, device=args.device, resume=args.resume,
                   progress=progress_enabled(args))
    summary = {
        "out_dir": str(result.out_dir), "model": str(result.model_path), "best_epoch": result.best_epoch,
        "monitor": result.monitor, "best_metric": result.best_metric, "epochs_run": result.epochs_run,
        "stopped_early": result.stopped_early, "val": result.val_metrics, "test": result.test_metrics,
        "train_time_s": result.train_time_s,
    }
    if args.json:
        print_json(summary)
    else:
        print(f"trained {config.model} ({config.task}) -> {result.model_path}")
        print(f"  best epoch {result.best_epoch} of {result.epochs_run} by {result.monitor} = {result.best_metric:.4f}")
        for name, m in (("val", result.val_metrics), ("test", result.test_metrics)):
            if m:
                print(f"  {name:4s}  accuracy {m['accuracy']:.4f}  false-explored {m['false_explored_rate']:.4f}  "
                      f"area MAE {m['area_mae']:.4f}  ({int(m['n'])} maps)")
        print(f"  next: mapcomplete export {result.out_dir} --out {result.out_dir}/model.onnx")
    return 0
