"""``mapcomplete envs generate|import|show``: procedural and real floor plans."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from mapcomplete.cli.common import (
    VOID_CHOICES,
    check_count,
    ensure_output_dir,
    ensure_output_file,
    print_json,
)
from mapcomplete.errors import ConfigError

ORDER = 20


def register(sub: Any) -> None:
    p = sub.add_parser("envs", help="generate, import and show indoor environments",
                       description="Generate procedural floor plans, import real ones, render montages.")
    envs = p.add_subparsers(dest="envs_command", metavar="ACTION")
    p.set_defaults(func=lambda args: (p.print_help(sys.stderr), 2)[1])

    g = envs.add_parser("generate", help="write N generated environments (YAML + PGM + JSON each)",
                        description="Write COUNT procedural environments into OUT. Deterministic: the same "
                                    "seed gives byte-identical files.")
    g.add_argument("--count", type=int, required=True, metavar="N")
    g.add_argument("--seed", type=int, required=True, metavar="S")
    g.add_argument("--out", required=True, metavar="DIR")
    g.add_argument("--family", default=None, metavar="F",
                   help="office, house, institutional, hall, irregular (default: mixed)")
    g.add_argument("--size", default="mixed", choices=["small", "medium", "large", "mixed"])
    g.add_argument("--resolution", type=float, default=0.05, metavar="M", help="metres per cell (default 0.05)")
    g.add_argument("--robot-radius", type=float, default=0.2, metavar="M", help="robot radius, m (default 0.2)")
    g.add_argument("--no-clutter", action="store_true", help="no furniture or wall irregularities")
    g.add_argument("--json", action="store_true", help="print one JSON object describing the outputs")
    g.set_defaults(func=run_generate)

    i = envs.add_parser("import", help="import floor-plan images or ROS maps as environments",
                        description="Turn floor plans into environments: the ground truth is the free space "
                                    "reachable from the start by a disc robot.")
    i.add_argument("plans", nargs="*", metavar="PLAN", help="ROS map YAML, XML vector plan or image file")
    i.add_argument("--resolution", type=float, default=None, metavar="M",
                   help="metres per pixel (images; required), cell size of XML plans (default 0.05)")
    i.add_argument("--realmaps", default=None, metavar="DIR",
                   help="import the maps of one split of the real-building split file from this folder "
                        "(e.g. ../shared/realmaps); needs --split")
    i.add_argument("--split", choices=("train", "val", "test"), default=None,
                   help="which split of the real-building split file to import (with --realmaps)")
    i.add_argument("--split-file", default=None, metavar="YAML",
                   help="real-building split file (default configs/realmaps-split.yaml)")
    i.add_argument("--threshold", type=float, default=None, metavar="T",
                   help="images: darkness in [0,1] above which a pixel is a wall (default 0.5)")
    i.add_argument("--start", type=float, nargs=2, default=None, metavar=("X", "Y"),
                   help="start position, m (default: point of largest clearance in the largest region)")
    i.add_argument("--robot-radius", type=float, default=0.2, metavar="M", help="robot radius, m (default 0.2)")
    i.add_argument("--void", choices=VOID_CHOICES, default="outside",
                   help="what the PLAN files' unknown cells are: outside the walls (default; simulated beams "
                        "pass through) or, for a SLAM map, space its robot never saw (beams end there)")
    i.add_argument("--slam-void", choices=VOID_CHOICES, default="unseen",
                   help="the same for the SLAM maps of --realmaps (radish_slam, strands, domestic; default "
                        "unseen, 'outside' before 2026-12-24); the floor plans there are always 'outside'")
    i.add_argument("--out", required=True, metavar="DIR")
    i.add_argument("--json", action="store_true", help="print the import reports as JSON")
    i.set_defaults(func=run_import)

    s = envs.add_parser("show", help="render a montage PNG of the environments in a directory")
    s.add_argument("dir", metavar="DIR")
    s.add_argument("--out", required=True, metavar="PNG")
    s.add_argument("--max", type=int, default=64, metavar="N", help="show at most N environments (default 64)")
    s.add_argument("--tile", type=int, default=300, metavar="PX", help="tile size in pixels (default 300)")
    s.set_defaults(func=run_show)


def run_generate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from mapcomplete.cli.common import progress_enabled
    from mapcomplete.envs import generate_environments, save_environment

    check_count("--count", args.count)
    ensure_output_dir(args.out)
    written = []
    gen = generate_environments(args.count, seed=args.seed, family=args.family, size=args.size,
                                resolution_m=args.resolution, clutter=not args.no_clutter,
                                robot_radius_m=args.robot_radius)
    bar = tqdm(gen, total=args.count, desc="environments", unit="env", file=sys.stderr,
               disable=not progress_enabled(args))
    for env in bar:
        path = save_environment(env, args.out)
        written.append({"name": env.name, "yaml": str(path), "family": env.metadata["family"],
                        "size": env.metadata["size"], "free_area_m2": env.free_area_m2,
                        "n_rooms": env.metadata["n_rooms"]})
    if args.json:
        print_json({"out": args.out, "seed": args.seed, "environments": written})
    elif not args.quiet:
        for w in written:
            print(f"{w['yaml']}  {w['family']:<13} {w['size']:<6} {w['free_area_m2']:9.1f} m2 {w['n_rooms']:4d} rooms")
    return 0


def run_import(args: argparse.Namespace) -> int:
    from mapcomplete.envs import save_environment
    from mapcomplete.envs.floorplan import import_floor_plan
    from mapcomplete.envs.realmaps import select_real_maps

    if (args.realmaps is None) != (args.split is None):
        raise ConfigError("--realmaps and --split go together")
    ensure_output_dir(args.out)
    plans: list[tuple[str, dict[str, str] | None, str]] = [(p, None, args.void) for p in args.plans]
    if args.realmaps is not None:
        for m in select_real_maps(args.realmaps, args.split, split_file=args.split_file):
            plans.append((str(m.path(args.realmaps)), {"map": m.map, "source": m.source,
                                                       "building": m.building, "split": m.split},
                          m.void(args.slam_void)))
    if not plans:
        raise ConfigError("give PLAN files, or --realmaps DIR --split NAME")
    reports = []
    for plan, real, void in plans:
        env, rep = import_floor_plan(plan, resolution_m=args.resolution, threshold=args.threshold,
                                     start=tuple(args.start) if args.start else None,
                                     robot_radius_m=args.robot_radius, void=void)
        if real is not None:
            env.metadata["real_map"] = real
        path = save_environment(env, args.out)
        reports.append({**rep.as_dict(), "yaml": str(path)})
    if args.json:
        print_json({"out": args.out, "imports": reports})
    elif not args.quiet:
        for r in reports:
            print(f"{r['yaml']}  free {r['free_area_m2']:.2f} m2, {r['unreachable_pockets']} unreachable "
                  f"pockets ({r['unreachable_area_m2']:.2f} m2 not reachable), start "
                  f"({r['start'][0]:.2f}, {r['start'][1]:.2f})")
    return 0


def run_show(args: argparse.Namespace) -> int:
    from mapcomplete.envs import list_environments, load_environment
    from mapcomplete.envs.render import save_montage

    check_count("--max", args.max)
    ensure_output_file(args.out)
    paths = list_environments(args.dir)[: args.max]
    envs = [load_environment(p) for p in paths]
    out = save_montage(envs, args.out, tile_px=args.tile)
    if not args.quiet:
        print(f"{out}  ({len(envs)} environments)")
    return 0
