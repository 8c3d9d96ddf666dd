"""Backbones x input sizes: training speed, inference latency, size (and accuracy with a data set).

    python benchmarks/bench_backbones.py                       # speed part only
    python benchmarks/bench_backbones.py --data DATA --epochs 6  # + val accuracy / area MAE

Speed: training images/s of a two-head model (batch 32, Adam, forward + backward) on 2
threads, and images per CPU second on 1 thread (process time: what an unshared core gives, for a
machine busy with other jobs); inference ms/map (batch 1, PyTorch, no preprocessing) on 1
thread; parameters. ``--freeze-blocks N`` times training with the stem and N blocks frozen.
``est_train_h_8k_x12`` extrapolates the time to train 12 epochs on 8,000 maps.
With ``--data``: each combination is trained with ``mapcomplete.model.train.train``
(the config's other values from configs/default.yaml) and its validation metrics reported.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402

DEFAULT_GRID = [
    ("tiny", 128), ("mobilenetv3_small_050", 128), ("mobilenetv3_small_100", 96),
    ("mobilenetv3_small_100", 128), ("mobilenetv3_small_100", 160), ("mobilenetv3_small_100", 224),
    ("mobilenetv3_large_100", 128), ("efficientnet_b0", 128), ("efficientnet_lite0", 128),
    ("tf_efficientnet_lite0", 128), ("resnet10t", 128), ("resnet18", 128),
    ("efficientnet_b1", 224), ("efficientnet_b1", 500),
]


def _images(batch: int, size: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 3, (batch, 1, size, size), generator=g).float() * 0.5


def train_speed(name: str, size: int, *, batch: int, steps: int, threads: int, freeze_blocks: int = 0) -> float:
    """Training images/s (forward + backward + Adam step) on random images, ``threads`` threads."""
    from mapcomplete.model.nets import create_model
    from mapcomplete.model.train import compute_loss

    torch.set_num_threads(threads)
    net = create_model(name, task="two-head", image_size=size, freeze_blocks=freeze_blocks)
    opt = torch.optim.Adam([p for p in net.parameters() if p.requires_grad], lr=1e-4)
    x = _images(batch, size, 0)
    y = torch.randint(0, 2, (batch,))
    a = torch.rand(batch)
    net.train()
    times = []
    for i in range(steps + 1):
        t0 = time.perf_counter()
        opt.zero_grad()
        compute_loss(net(x), y, a).backward()
        opt.step()
        if i:  # the first step warms up
            times.append(time.perf_counter() - t0)
    return batch / (sum(times) / len(times))


def train_cpu_rate(name: str, size: int, *, batch: int, steps: int, freeze_blocks: int = 0) -> float:
    """Training images per CPU second on one thread (``time.process_time``): what an unshared
    core gives, nearly independent of other jobs on a shared machine (unlike :func:`train_speed`)."""
    from mapcomplete.model.nets import create_model
    from mapcomplete.model.train import compute_loss

    torch.set_num_threads(1)
    net = create_model(name, task="two-head", image_size=size, freeze_blocks=freeze_blocks)
    opt = torch.optim.Adam([p for p in net.parameters() if p.requires_grad], lr=1e-4)
    x = _images(batch, size, 0)
    y = torch.randint(0, 2, (batch,))
    a = torch.rand(batch)
    net.train()
    cpu = []
    for i in range(steps + 1):
        t0 = time.process_time()
        opt.zero_grad()
        compute_loss(net(x), y, a).backward()
        opt.step()
        if i:
            cpu.append(time.process_time() - t0)
    cpu.sort()
    return batch / cpu[len(cpu) // 2]


@torch.inference_mode()
def infer_ms(name: str, size: int, *, reps: int) -> float:
    from mapcomplete.model.nets import create_model

    torch.set_num_threads(1)
    net = create_model(name, task="two-head", image_size=size).eval()
    x = _images(1, size, 1)
    net(x)
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        net(x)
        times.append(time.perf_counter() - t0)
    times.sort()
    return 1e3 * times[len(times) // 2]


def accuracy(name: str, size: int, data: Path, *, epochs: int, max_train: int | None) -> dict[str, Any]:
    from mapcomplete.model.train import load_config, train

    base = load_config(Path(__file__).resolve().parent.parent / "configs" / "default.yaml")
    cfg = base.replace(model=name, image_size=size, epochs=epochs, max_train_maps=max_train, test_split=None)
    with tempfile.TemporaryDirectory() as tmp:
        res = train(cfg, data_dir=data, out_dir=Path(tmp) / "m", progress=False)
    v = res.val_metrics
    return {"val_accuracy": v["accuracy"], "val_false_explored_rate": v["false_explored_rate"],
            "val_area_mae": v["area_mae"], "train_time_s": res.train_time_s, "best_epoch": res.best_epoch}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=None, help="data set: also train and report accuracy")
    ap.add_argument("--epochs", type=int, default=6)
    ap.add_argument("--max-train-maps", type=int, default=None)
    ap.add_argument("--only", nargs="*", default=None, metavar="NAME@SIZE", help="e.g. mobilenetv3_small_100@128")
    ap.add_argument("--steps", type=int, default=3, help="timed training steps per combination")
    ap.add_argument("--reps", type=int, default=15, help="timed inference calls per combination")
    ap.add_argument("--freeze-blocks", type=int, default=0,
                    help="train speed with the stem and the first N blocks frozen (as a fine-tuning config does)")
    args = ap.parse_args()
    grid = DEFAULT_GRID
    if args.only:
        grid = [(s.split("@")[0], int(s.split("@")[1])) for s in args.only]
    from mapcomplete.model.nets import create_model

    rows = []
    for name, size in grid:
        params = sum(p.numel() for p in create_model(name, task="two-head", image_size=size).parameters())
        big = size >= 400
        ips = train_speed(name, size, batch=8 if big else 32, steps=1 if big else args.steps, threads=2,
                          freeze_blocks=args.freeze_blocks)
        row: dict[str, Any] = {
            "model": name, "image_size": size, "params": params, "freeze_blocks": args.freeze_blocks,
            "train_images_per_s_2threads": round(ips, 2),
            "train_images_per_cpu_s_1thread": round(train_cpu_rate(
                name, size, batch=8 if big else 32, steps=1 if big else args.steps,
                freeze_blocks=args.freeze_blocks), 2),
            "infer_ms_per_map_1thread": round(infer_ms(name, size, reps=3 if big else args.reps), 2),
            "est_train_h_8k_x12": round(8000 * 12 / ips / 3600, 2),
        }
        if args.data is not None:
            row.update(accuracy(name, size, args.data, epochs=args.epochs, max_train=args.max_train_maps))
        rows.append(row)
        print(row, file=sys.stderr)
    emit("bench_backbones", {"rows": rows, "data": str(args.data) if args.data else None,
                             "epochs": args.epochs if args.data else None})


if __name__ == "__main__":
    main()
