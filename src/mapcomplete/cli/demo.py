"""``mapcomplete demo``: simulate an exploration and show when the criterion would stop."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from mapcomplete.cli.common import ensure_output_dir, print_json, progress_enabled

ORDER = 1


def register(sub: Any) -> None:
    p = sub.add_parser(
        "demo",
        help="simulate an exploration and show when mapcomplete would stop it",
        description="Explore the built-in office (or --env) in the simulator, evaluate the map every "
                    "--every seconds with the model, and report when the stopping criterion fires against "
                    "the baseline end T and the ideal stop t_bar. Writes demo.png and demo.json to --out.",
    )
    p.add_argument("--env", default=None, metavar="ENV.yaml", help="environment (default: built-in office)")
    p.add_argument("--seed", type=int, default=0, help="simulation seed (default 0)")
    p.add_argument("--model", default=None, metavar="MODEL", help="model dir or file (default: shipped model)")
    p.add_argument("--threshold", type=float, default=0.5, metavar="THETA",
                   help="p_explored threshold of 'explored' and of a bare --criterion cnn / cnn-conservative "
                        "(0.5 default, 0.8 conservative)")
    p.add_argument("--criterion", default=None, metavar="SPEC",
                   help="stopping criterion NAME[:KEY=VALUE...] (default: mapcomplete.stopping."
                        "DEFAULT_ONLINE_CRITERION; 'cnn' is the per-map theta rule)")
    p.add_argument("--every", type=float, default=30.0, metavar="S",
                   help="seconds of simulated time between evaluations (default 30, the online protocol)")
    p.add_argument("--max-time", type=float, default=None, metavar="S", help="simulated time budget, s")
    p.add_argument("--out", default="demo_out", metavar="DIR", help="output folder (default demo_out)")
    p.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    p.set_defaults(func=run)


def _fmt_min(t: float | None) -> str:
    return "never" if t is None else f"{t / 60:.1f} min"


def run(args: argparse.Namespace) -> int:
    from mapcomplete.demo import run_demo

    ensure_output_dir(args.out)  # before the exploration, not after it
    bar: Any = None
    progress = None
    if progress_enabled(args):
        from tqdm import tqdm

        bar = tqdm(total=None, unit="sim-s", desc="exploring", file=sys.stderr, leave=False)

        def progress(t: float) -> None:
            bar.n = int(t)
            bar.refresh() if int(t) % 60 == 0 else None

    try:
        res = run_demo(env=args.env, seed=args.seed, model=args.model, threshold=args.threshold,
                       criterion=args.criterion, snapshot_every_s=args.every, max_time_s=args.max_time,
                       out_dir=args.out, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    if args.json:
        print_json(res.to_dict())
        return 0
    print(f"environment        {res.env} ({res.free_area_m2:.0f} m2 free), seed {res.seed}")
    print(f"criterion          {res.criterion}, {res.n_maps} maps evaluated (one every {args.every:g} s)")
    print(f"stop t_hat         {_fmt_min(res.t_hat_s)}")
    print(f"baseline end T     {_fmt_min(res.T_s)}   (map unchanged for 10 min)")
    print(f"ideal stop t_bar   {_fmt_min(res.t_bar_s)}   (first map explored by the ground truth)")
    print(f"no frontier left   {_fmt_min(res.T_frontiers_s)}")
    if res.time_saved_fraction is not None:
        print(f"time saved         {100 * res.time_saved_fraction:.1f} % of T")
    if res.area_at_stop_true is not None:
        est = "n/a" if res.area_at_stop_estimated is None else f"{100 * res.area_at_stop_estimated:.1f} %"
        print(f"area at the stop   {100 * res.area_at_stop_true:.1f} % true, {est} estimated")
    if res.remaining_at_stop_m2 is not None and res.remaining_at_stop_true_m2 is not None:
        lo, hi = res.remaining_at_stop_low_m2, res.remaining_at_stop_high_m2
        band = "" if lo is None else f" [{lo:.0f}, {'unbounded' if hi is None else f'{hi:.0f}'}]"
        print(f"left at the stop   {res.remaining_at_stop_m2:.0f} m2{band} estimated, "
              f"{res.remaining_at_stop_true_m2:.0f} m2 true")
    print(f"figure             {res.figure}")
    print(f"wall time          {res.wall_time_s:.1f} s")
    return 0
