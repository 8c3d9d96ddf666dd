"""``mapcomplete dataset build|real|merge|cases|info``: build labelled data sets of partial maps (simulated
explorations of environments or of the real maps of a split), merge them, print a card."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from mapcomplete.cli.common import (
    ROOM_WALLS_CHOICES,
    SLAM_VOID_HELP,
    VOID_CHOICES,
    check_count,
    ensure_output_dir,
    ensure_output_file,
    print_json,
)

ORDER = 40


def register(sub: Any) -> None:
    p = sub.add_parser("dataset", help="build a labelled data set of partial maps, or describe one",
                       description="Build a labelled data set of partial maps from environments and "
                                   "simulated explorations, or print a data set's card.")
    dsub = p.add_subparsers(dest="dataset_command", metavar="SUBCOMMAND")
    p.set_defaults(func=lambda args: _usage(p))

    b = dsub.add_parser(
        "build",
        help="explore environments in simulation and label every snapshot",
        description="Explore every environment of --envs K times with the nearest-frontier simulator, "
                    "keep the snapshots up to the baseline end T, label them from the full map and write "
                    "DATA/{manifest.csv,metadata.json,runs/ENV/run_KKK.npz}. Interrupted builds resume "
                    "when the same command is run again.",
    )
    b.add_argument("--envs", required=True, metavar="DIR", help="directory of environments (NAME.yaml/.pgm/.json)")
    b.add_argument("--runs-per-env", required=True, type=int, metavar="K", help="exploration runs per environment")
    b.add_argument("--out", required=True, metavar="DATA", help="data set directory (created or resumed)")
    b.add_argument("--protocol", choices=("batch", "online"), default="batch",
                   help="batch: a snapshot every 600 s; online: every 30 s (default: batch)")
    b.add_argument("--snapshot-every", type=float, default=None, metavar="S",
                   help="seconds between snapshots (default: from --protocol)")
    b.add_argument("--workers", type=int, default=None, metavar="N", help="processes (default: all CPUs)")
    b.add_argument("--seed", type=int, default=0, metavar="S", help="base seed of the run seeds (default 0)")
    b.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler address (tcp://host:8786): run the build on that cluster")
    b.add_argument("--max-time", type=float, default=None, metavar="S",
                   help="simulated seconds at most per run (default: the simulator's max_time_s)")
    b.add_argument("--idle-snapshots", action="store_true",
                   help="also keep the maps of the idle period between the end of exploration and T "
                        "(for evaluating criteria such as 'frontiers' that fire there)")
    b.add_argument("--start", choices=("env", "random"), default="env",
                   help="each run's start pose: the environment's own (default), or drawn per run from "
                        "its seed among the robot centres reachable from it")
    b.add_argument("--sim-config", default=None, metavar="FILE",
                   help="YAML/JSON file of simulator parameters (SimConfig.to_dict() layout)")
    b.add_argument("--alpha", type=float, default=None, help="label rule: A_t threshold (default 0.7)")
    b.add_argument("--beta", type=float, default=None, metavar="M2",
                   help="label rule: largest unexplored cluster threshold, m² (default 1.0)")
    b.add_argument("--eps", type=float, default=None, metavar="M",
                   help="label rule: DBSCAN radius, metres (default 1.5 cells)")
    b.add_argument("--min-samples", type=int, default=None, metavar="N",
                   help="label rule: DBSCAN min_samples (default 5)")
    b.add_argument("--json", action="store_true", help="print the build report as one JSON object")
    b.set_defaults(func=run_build)

    m = dsub.add_parser("merge", help="merge data sets into one (environments renamed TAG.ENV)",
                        description="Merge data sets built by 'dataset build' (e.g. generated and real "
                                    "buildings, several robot set-ups) into one training set. Each keeps "
                                    "its own split; run files are hard-linked.")
    m.add_argument("sources", nargs="+", metavar="DATA", help="data set directories")
    m.add_argument("--out", required=True, metavar="DATA", help="merged data set directory (new)")
    m.add_argument("--tags", nargs="+", default=None, metavar="TAG",
                   help="one name per source, prefixed to its environments (default: the folder names)")
    m.add_argument("--json", action="store_true", help="print the merged metadata's counts as JSON")
    m.set_defaults(func=run_merge)

    c = dsub.add_parser("cases", help="training maps with one room missing or a few corners unseen, "
                                      "from the final maps of a data set on vector floor plans",
                        description="For every run of DATA whose environment has room polygons (imported "
                                    "vector floor plans), take its final map and write maps with one whole "
                                    "room blanked (rule label not-explored) and maps with a few sub-m² corners "
                                    "blanked (explored), one run file per source run, same split: a data set "
                                    "to merge into a training set. Resumable.")
    c.add_argument("--data", required=True, metavar="DATA", help="data set built on the environments of --envs")
    c.add_argument("--envs", required=True, metavar="DIR", help="the environments DATA explored (ENV.yaml)")
    c.add_argument("--out", required=True, metavar="DATA", help="case data set directory (new, or resumed)")
    c.add_argument("--rooms-per-map", type=int, default=4, metavar="N", help="rooms blanked per run (default 4)")
    c.add_argument("--corner-sets-per-map", type=int, default=4, metavar="N",
                   help="corner-patch maps per run (default 4)")
    c.add_argument("--room-walls", choices=ROOM_WALLS_CHOICES, default="kept",
                   help="what a blanked room keeps of its walls: every occupied cell (default), or only those "
                        "next to free space outside the room, as a robot that never looked in has mapped them")
    c.add_argument("--include-base", action="store_true", help="also write the complete final map")
    c.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the rooms and corners drawn (default 0)")
    c.add_argument("--json", action="store_true", help="print the counts as JSON")
    c.set_defaults(func=run_cases)

    r = dsub.add_parser(
        "real", help="explore the real maps of a split with robot set-ups and label every snapshot",
        description="Import the real maps of a split of the real-building split file (read from --realmaps, never "
                    "copied), explore each with the named robot set-ups (sensor, cell size, strategy, start; "
                    "'mapcomplete realbench --list-setups') and label the snapshots: OUT/envs/res-R/ and one data "
                    "set per set-up in OUT/data/SETUP/, each map keeping its building's split. Training data from "
                    "real buildings ('dataset merge' them into a training set). Resumable.")
    r.add_argument("--realmaps", required=True, metavar="DIR", help="the real-map folder (e.g. ../shared/realmaps)")
    r.add_argument("--split", default="train", metavar="S[,S...]",
                   help="split(s) to explore: train, val, test, comma-separated (default train)")
    r.add_argument("--split-file", default=None, metavar="FILE",
                   help="the split file (default configs/realmaps-split.yaml)")
    r.add_argument("--setups", default="reference", metavar="A,B,...",
                   help="robot set-ups, comma-separated (default reference)")
    r.add_argument("--exclude", default=None, metavar="BUILDING[,...]",
                   help="buildings of the split file to leave out (e.g. infinite-corridor)")
    r.add_argument("--slam-void", choices=VOID_CHOICES, default="unseen",
                   help=SLAM_VOID_HELP)
    r.add_argument("--runs-per-env", type=int, default=2, metavar="K", help="runs per map and set-up (default 2)")
    r.add_argument("--protocol", choices=("batch", "online"), default="batch",
                   help="batch: a snapshot every 600 s; online: every 30 s (default: batch)")
    r.add_argument("--snapshot-every", type=float, default=None, metavar="S",
                   help="seconds between snapshots (default: from --protocol)")
    r.add_argument("--idle-snapshots", action="store_true",
                   help="also keep the maps of the idle period between the end of exploration and T")
    r.add_argument("--seed", type=int, default=0, metavar="S", help="base seed of the run seeds (default 0)")
    r.add_argument("--workers", type=int, default=None, metavar="N", help="processes (default: all CPUs)")
    r.add_argument("--out", required=True, metavar="DIR", help="output folder (created or resumed)")
    r.add_argument("--json", action="store_true", help="print the data sets and their build reports as JSON")
    r.set_defaults(func=run_real)

    i = dsub.add_parser("info", help="print a data set's card (counts, A_t histogram, runs per environment)",
                        description="Print counts per class and split, the A_t histogram, runs per "
                                    "environment and discarded runs of a data set.")
    i.add_argument("data", metavar="DATA", help="data set directory")
    i.add_argument("--json", action="store_true", help="print one JSON object")
    i.add_argument("--samples", default=None, metavar="OUT.png",
                   help="also render example maps of both classes with their labels")
    i.add_argument("--per-class", type=int, default=4, metavar="N", help="examples per class (default 4)")
    i.add_argument("--seed", type=int, default=0, help="seed of the choice of examples (default 0)")
    i.set_defaults(func=run_info)


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


def _load_sim_config(path: str) -> dict[str, Any]:
    import json
    from pathlib import Path

    import yaml

    from mapcomplete.errors import ConfigError

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
        data = json.loads(text) if p.suffix.lower() == ".json" else yaml.safe_load(text)
    except FileNotFoundError:
        raise ConfigError(f"{p}: simulator config file not found") from None
    except (OSError, ValueError, yaml.YAMLError) as exc:
        raise ConfigError(f"{p}: cannot read simulator config: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a mapping of simulator parameters")
    return data


def run_build(args: argparse.Namespace) -> int:
    from mapcomplete.cli.common import progress_enabled
    from mapcomplete.dataset.build import build_dataset
    from mapcomplete.dataset.labels import LabelRule

    ensure_output_dir(args.out)  # before hours of simulation, not after them
    rule_kw = {k: v for k, v in (("alpha", args.alpha), ("beta_m2", args.beta), ("eps_m", args.eps),
                                 ("min_samples", args.min_samples)) if v is not None}
    report = build_dataset(
        args.envs,
        args.out,
        runs_per_env=args.runs_per_env,
        protocol=args.protocol,
        snapshot_every_s=args.snapshot_every,
        workers=args.workers,
        seed=args.seed,
        idle_snapshots=args.idle_snapshots,
        start=args.start,
        sim_config=_load_sim_config(args.sim_config) if args.sim_config else None,
        max_time_s=args.max_time,
        label_rule=LabelRule(**rule_kw),
        scheduler_address=args.scheduler,
        progress=progress_enabled(args),
    )
    if args.json:
        print_json(report.to_dict())
        return 0
    print(f"{report.out_dir}: {report.n_snapshots} snapshots from {report.n_runs} runs of {report.n_envs} "
          f"environments ({report.n_runs_built} built now, {report.n_runs_resumed} already there)")
    print(f"  explored {report.n_explored}, not-explored {report.n_not_explored}; "
          f"splits {', '.join(f'{k} {v}' for k, v in sorted(report.snapshots_per_split.items()))}")
    print(f"  discarded runs {report.n_discarded} (rejected {report.n_rejected}); "
          f"{report.wall_time_s:.1f} s, {report.runs_per_s:.2f} runs/s on {report.workers} worker(s) "
          f"[{report.executor}]")
    return 0


def run_merge(args: argparse.Namespace) -> int:
    from mapcomplete.dataset.merge import merge_datasets

    ensure_output_dir(args.out)
    meta = merge_datasets(args.sources, args.out, tags=args.tags)
    summary = {"out": args.out, "n_maps": meta["n_maps"], "sources": [m["tag"] for m in meta["sources"]]}
    if args.json:
        print_json(summary)
    elif not args.quiet:
        print(f"{args.out}: {meta['n_maps']} maps from {', '.join(summary['sources'])}")
    return 0


def run_cases(args: argparse.Namespace) -> int:
    from mapcomplete.evaluation.casedata import build_case_dataset
    from mapcomplete.evaluation.realcases import CaseOptions

    ensure_output_dir(args.out)
    opts = CaseOptions(rooms_per_map=args.rooms_per_map, corner_sets_per_map=args.corner_sets_per_map,
                       room_walls=args.room_walls)
    meta = build_case_dataset(args.data, args.envs, args.out, seed=args.seed, options=opts,
                              include_base=args.include_base)
    counts = meta["counts"]
    if args.json:
        print_json({"out": args.out, **counts})
    elif not args.quiet:
        print(f"{args.out}: {counts['maps']} maps ({counts['room_missing']} room missing, {counts['corners']} "
              f"corners) from {counts['runs']} runs; {counts['runs_without_rooms']} runs without room polygons")
    return 0


def run_real(args: argparse.Namespace) -> int:
    from mapcomplete.cli.common import parse_split, progress_enabled
    from mapcomplete.evaluation.realdata import build_real_data, get_setups

    ensure_output_dir(args.out)
    setups = get_setups(args.setups)  # unknown names fail before any map is read
    check_count("--runs-per-env", args.runs_per_env)
    check_count("--workers", args.workers)
    excluded = [b.strip() for b in (args.exclude or "").split(",") if b.strip()]
    data = build_real_data(args.realmaps, args.out, splits=parse_split(args.split), setups=setups,
                           runs_per_env=args.runs_per_env, seed=args.seed, workers=args.workers,
                           protocol=args.protocol, snapshot_every_s=args.snapshot_every,
                           idle_snapshots=args.idle_snapshots, split_file=args.split_file,
                           exclude_buildings=excluded, progress=progress_enabled(args), slam_void=args.slam_void)
    if args.json:
        print_json({"out": str(args.out), "maps": [m.map for m in data.maps],
                    "data": {k: str(v) for k, v in data.data_dirs.items()}, "builds": data.builds,
                    "timing_s": data.timing_s})
        return 0
    for name, d in data.data_dirs.items():
        b = data.builds[name]
        print(f"{d}: {b['n_snapshots']} snapshots from {b['n_runs']} runs of {b['n_envs']} environments "
              f"({b['n_runs_built']} built now; discarded {b['n_discarded']})")
    return 0


def run_info(args: argparse.Namespace) -> int:
    from mapcomplete.dataset.info import dataset_info, format_info
    from mapcomplete.dataset.store import DatasetStore

    if args.samples:
        ensure_output_file(args.samples)
    store = DatasetStore(args.data)
    info = dataset_info(store)
    if args.samples:
        from mapcomplete.dataset.render import render_samples

        info["samples_png"] = str(render_samples(store, args.samples, per_class=args.per_class, seed=args.seed))
    if args.json:
        print_json(info)
        return 0
    sys.stdout.write(format_info(info))
    if args.samples:
        print(f"  samples      {info['samples_png']}")
    return 0
