"""``mapcomplete simulate ENV.yaml --seed S --out RUN_DIR``: one simulated exploration run.

Runs frontier exploration of the environment until no reachable frontier is left
(or ``--max-time``), writes ``RUN_DIR/snapshots.npz`` and ``RUN_DIR/summary.json``,
and with ``--render`` also ``RUN_DIR/run_strip.png`` and ``RUN_DIR/run.gif``.

Exit codes: 0 done, 2 user error (bad file or option).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from mapcomplete.cli.common import ensure_output_dir, print_json, progress_enabled

ORDER = 30


def register(sub: Any) -> None:
    p = sub.add_parser(
        "simulate", help="simulate one frontier-exploration run of an environment",
        description="Explore an environment (NAME.yaml with NAME.json beside it) with a simulated robot "
                    "(lidar, log-odds mapping, frontier exploration) and write every snapshot of the "
                    "partial map plus summary.json (sim_time_s, distance_m, final_area_fraction, "
                    "T_frontiers_s, T_baseline_s, ...).",
    )
    p.add_argument("env", metavar="ENV.yaml", help="environment file written by 'mapcomplete envs'")
    p.add_argument("--seed", type=int, required=True, metavar="S", help="random seed of the run (>= 0)")
    p.add_argument("--out", required=True, metavar="RUN_DIR", help="output folder")
    p.add_argument("--snapshot-every", type=float, default=600.0, metavar="SECONDS",
                   help="simulated seconds between snapshots (default 600; the online protocol uses 30)")
    p.add_argument("--max-time", type=float, default=None, metavar="SECONDS",
                   help="simulated time budget (default: the configuration's, 21600 s = 6 h)")
    p.add_argument("--strategy", default="nearest", metavar="NAME",
                   help="exploration strategy: nearest (default) or utility")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="JSON or YAML file with SimConfig values (nested keys lidar, mapping, motion, ...)")
    p.add_argument("--render", action="store_true", help="also write run_strip.png and run.gif")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=run)


def _load_config(path: str | None, max_time_s: float | None) -> Any:
    from mapcomplete.errors import ConfigError
    from mapcomplete.sim import SimConfig

    if path is None:
        cfg = SimConfig()
    else:
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"{p}: cannot read configuration: {exc}") from None
        import yaml

        try:
            data = yaml.safe_load(text) if p.suffix.lower() in (".yaml", ".yml") else json.loads(text)
        except (ValueError, yaml.YAMLError) as exc:
            raise ConfigError(f"{p}: cannot parse configuration: {exc}") from None
        try:
            cfg = SimConfig.from_dict(data or {})
        except ConfigError as exc:
            raise ConfigError(f"{p}: {exc}") from None
    if max_time_s is not None:
        cfg = cfg.replace(max_time_s=max_time_s)
    return cfg


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from mapcomplete.envs import load_environment
    from mapcomplete.sim import STRATEGIES, run_exploration, save_run

    ensure_output_dir(args.out)  # before the run, not after it
    env = load_environment(args.env)
    cfg = _load_config(args.config, args.max_time)
    STRATEGIES.get(args.strategy)
    if args.strategy == "saliency":
        from mapcomplete.errors import ConfigError

        raise ConfigError("--strategy saliency needs a score function from a model; use the Python API")
    bar = tqdm(total=int(cfg.max_time_s), unit="sim s", disable=not progress_enabled(args), file=sys.stderr,
               desc=f"{env.name} seed {args.seed}")
    last = [0]

    def progress(t_s: float) -> None:
        now = min(int(t_s), int(cfg.max_time_s))
        if now > last[0]:
            bar.update(now - last[0])
            last[0] = now

    try:
        result = run_exploration(env, cfg, seed=args.seed, snapshot_every_s=args.snapshot_every,
                                 strategy=args.strategy, progress=progress)
    finally:
        bar.close()
    out = save_run(result, args.out, env=env)
    files = {"snapshots": str(out / "snapshots.npz"), "summary": str(out / "summary.json")}
    if args.render:
        from mapcomplete.sim.render import render_run

        files.update({k: str(v) for k, v in render_run(result, out).items()})
    s = result.summary
    if args.json:
        print_json({"out": str(out), "files": files, **{k: v for k, v in s.items() if k != "config"}})
        return 0

    def minutes(v: float | None) -> str:
        return "-" if v is None else f"{v:.0f} s ({v / 60:.1f} min)"

    print(f"{env.name} seed {args.seed}: {s['end_reason']}")
    print(f"  simulated     {minutes(s['sim_time_s'])} in {s['wall_time_s']:.2f} s wall "
          f"({s['speedup']:.0f}x real time)")
    print(f"  distance      {s['distance_m']:.1f} m")
    print(f"  area          {s['final_area_fraction']:.4f} of {s['free_area_m2']:.0f} m2 free space")
    print(f"  T_frontiers   {minutes(s['T_frontiers_s'])}")
    print(f"  T_baseline    {minutes(s['T_baseline_s'])}")
    print(f"  snapshots     {s['snapshots']} -> {out}")
    for name, path in files.items():
        if name not in ("snapshots", "summary"):
            print(f"  {name:<13} {path}")
    return 0
