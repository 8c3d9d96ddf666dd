"""``mapcomplete refit-decision``: fit a model's statistics decision again on other labelled maps.

Reads the maps of ``--split`` of every ``--data`` set, computes their map statistics, fits the
model's ``cls_decide`` (:func:`mapcomplete.model.decision.refit_decision`; nothing else changes;
``--stats`` first widens the side input to a newer statistics version,
:func:`mapcomplete.model.decision.extend_side_input`)
and writes a new model directory: ``model.pt``, ``model.onnx``, the base model's ``config.yaml``
and ``refit.json`` (the resolved options, the data sets and their map counts, the fit's figures
and the base model's fingerprint). The base model's calibration no longer applies: calibrate the
new model on a validation split (``mapcomplete calibrate``).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from mapcomplete.cli.common import ensure_output_dir, ensure_output_file, parse_split, print_json
from mapcomplete.errors import ConfigError

ORDER = 58


def register(sub: Any) -> None:
    p = sub.add_parser(
        "refit-decision",
        help="refit a model's statistics decision (p_explored) on other labelled maps",
        description="Fit the statistics decision of a model with 'decision: stats' again on the maps of one or "
                    "more data sets (e.g. explorations of your own buildings), keeping the image network, the "
                    "area regressor and the saliency. Writes model.pt, model.onnx, config.yaml and refit.json "
                    "to --out; calibrate the result afterwards.",
    )
    p.add_argument("--model", default=None, metavar="M", help="base model directory or model.pt (default: the shipped model)")
    p.add_argument("--data", required=True, nargs="+", metavar="DATA", help="data set directories")
    p.add_argument("--weights", nargs="+", type=float, default=None, metavar="W",
                   help="one weight per data set for its maps in the loss (default 1 each)")
    p.add_argument("--split", default="train", help="split(s) to fit on, comma-separated (default train)")
    p.add_argument("--every", type=int, nargs="+", default=[1], metavar="K",
                   help="use every K-th map of each run (default 1: all; online maps 30 s apart are near copies); "
                        "one value for all data sets or one per data set (e.g. 4 for runs, 1 for case maps)")
    p.add_argument("--stats-cache", default=None, metavar="FILE.npz",
                   help="reuse and keep the maps' statistics in this file (repeated refits compute them once)")
    p.add_argument("--stats", default=None, metavar="VERSION",
                   help="widen the side input to this newer statistics version first (e.g. map-v3; the new values "
                        "enter the decision only, so the area estimate stays the same)")
    p.add_argument("--l2", type=float, default=1e-4, help="L2 penalty on the decision's weights (default 1e-4)")
    p.add_argument("--out", required=True, metavar="DIR", help="new model directory (must not hold a model)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mapcomplete.model.files import require_train_extra

    require_train_extra("mapcomplete refit-decision", ("torch", "onnx"))
    import numpy as np

    from mapcomplete._io import atomic_write_bytes, atomic_write_json
    from mapcomplete.dataset.store import DatasetStore
    from mapcomplete.model.calibration import model_fingerprint
    from mapcomplete.model.checkpoint import load_checkpoint, save_checkpoint
    from mapcomplete.model.decision import (
        StatsCache,
        collect_stats,
        extend_side_input,
        newer_stats_versions,
        refit_decision,
    )
    from mapcomplete.model.export import export_onnx
    from mapcomplete.model.files import resolve_checkpoints
    from mapcomplete.model.infer import DEFAULT_MODEL_DIR

    base = Path(args.model) if args.model else DEFAULT_MODEL_DIR
    weights = args.weights if args.weights is not None else [1.0] * len(args.data)
    if len(weights) != len(args.data):
        raise ConfigError(f"--weights: expected one weight per data set ({len(args.data)}), got {len(weights)}")
    if any(not np.isfinite(w) or w < 0 for w in weights) or not any(w > 0 for w in weights):
        raise ConfigError(f"--weights: expected weights >= 0, not all 0, got {weights}")
    out = ensure_output_dir(args.out)
    if args.stats_cache:
        ensure_output_file(args.stats_cache)
    if (out / "model.pt").exists() or (out / "model.onnx").exists():
        raise ConfigError(f"--out {out}: already holds a model; choose a new directory")
    paths = resolve_checkpoints(base)
    if len(paths) != 1:
        raise ConfigError(f"--model {base}: a model of {len(paths)} networks; refit-decision needs one two-head "
                          "network with decision 'stats'")
    net, ckpt = load_checkpoint(paths[0])
    base_stats = net.config.stats
    stats = args.stats if args.stats is not None else base_stats
    newer = newer_stats_versions(base_stats)
    if stats != base_stats and stats not in newer:
        raise ConfigError(f"--stats: expected a newer version than the model's {base_stats!r} "
                          f"({', '.join(newer) or 'none'}), got {str(stats)[:40]!r}")
    split = parse_split(args.split)
    every = args.every * len(args.data) if len(args.every) == 1 else args.every
    if len(every) != len(args.data):
        raise ConfigError(f"--every: expected one value or one per data set ({len(args.data)}), got {len(every)}")
    if any(k < 1 for k in every):
        raise ConfigError(f"--every: expected integers >= 1, got {every}")
    cache = StatsCache(args.stats_cache) if args.stats_cache else None
    tables, sources = [], []
    for d, w, k in zip(args.data, weights, every):
        store = DatasetStore(d)
        try:
            t = collect_stats(store, split, stats=stats, every=k, cache=cache)
        finally:
            if cache is not None:
                cache.save()
        if len(t) == 0:
            have = ", ".join(store.splits()) or "(none)"
            raise ConfigError(f"{store.path}: no map in split {args.split!r}; splits in the data set: {have}")
        tables.append((t, w))
        sources.append({"data": str(store.path), "weight": float(w), "every": int(k), "n_maps": len(t),
                        "n_explored": int(t.explored.sum()), "n_envs": len(set(t.env)), "n_skipped_maps": t.n_skipped})
    x = np.concatenate([t.stats for t, _ in tables])
    y = np.concatenate([t.explored for t, _ in tables])
    sw = np.concatenate([np.full(len(t), w, dtype=np.float64) for t, w in tables])
    if stats != base_stats:
        net = extend_side_input(net, stats, x)
    new, fit = refit_decision(net, x, y, sample_weight=sw, l2=args.l2)
    out.mkdir(parents=True, exist_ok=True)
    record = {"base_model": str(base), "base_model_sha256": model_fingerprint(base), "split": args.split,
              "l2": float(args.l2), "stats": stats, "base_stats": base_stats, "sources": sources,
              "fit": fit.to_dict()}
    # the base's training record stays; its metrics no longer describe this decision
    keep = {k: v for k, v in ckpt.items() if k in ("train_config", "epoch", "threshold")}
    save_checkpoint(out / "model.pt", new, **keep, decision_refit=record)
    cfg = (base if base.is_dir() else base.parent) / "config.yaml"
    if cfg.is_file():
        text = cfg.read_text(encoding="utf-8")
        if stats != base_stats:  # the side input is the new version's now
            import re

            text = re.sub(r"(?m)^stats: .*$", f"stats: {stats}", text)
        atomic_write_bytes(out / "config.yaml", text.encode("utf-8"))
    onnx = export_onnx(out, out / "model.onnx")
    atomic_write_json(out / "refit.json", record)
    summary = {"model": str(out), "onnx": str(onnx), **record}
    if args.json:
        print_json(summary)
        return 0
    print(f"{out}: decision refitted on {fit.n_maps} maps ({fit.n_explored} explored) of {len(sources)} data set(s); "
          f"loss {fit.loss_before:.4f} -> {fit.loss_after:.4f}, accuracy {100 * fit.accuracy_before:.1f}% -> "
          f"{100 * fit.accuracy_after:.1f}% (in-sample); calibrate it next: mapcomplete calibrate --model {out} "
          "--data VAL_DATA")
    return 0
