"""``mapcomplete realbench``: the model on real buildings (floor plans and SLAM maps).

Imports the maps of a split of ``configs/realmaps-split.yaml`` from the real-map folder,
explores each with several robot set-ups, and writes ``results.json``, ``report.md``,
``cases.csv``, ``config.json`` and one evaluation report per set-up into ``--out``
(:mod:`mapcomplete.evaluation.realbench`).
"""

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
    print_json,
    progress_enabled,
)
from mapcomplete.errors import ConfigError

ORDER = 65


def register(sub: Any) -> None:
    p = sub.add_parser(
        "realbench",
        help="benchmark a model on real buildings (floor plans, SLAM maps) with several robot set-ups",
        description="Import the real maps of a split, explore each with several robot set-ups (sensor range, "
                    "field of view, cell size, strategy), and report accuracy, FE, err_A, the stopping figures, "
                    "the room-missing / corners case set and the monotonicity of the area estimate, per source.",
    )
    p.add_argument("--realmaps", metavar="DIR", default=None,
                   help="the real-map folder (e.g. ../shared/realmaps); never copied")
    p.add_argument("--split", default="test", metavar="S[,S...]",
                   help="split(s) of the real-building split to run: train, val, test, comma-separated (default test)")
    p.add_argument("--split-file", default=None, metavar="FILE",
                   help="the split file (default configs/realmaps-split.yaml)")
    p.add_argument("--model", metavar="M", default=None,
                   help="model file (.onnx/.pt) or directory (default: the shipped model)")
    p.add_argument("--out", metavar="DIR", default=None, help="output folder (resumable)")
    p.add_argument("--setups", default=None, metavar="A,B,...",
                   help="robot set-ups, comma-separated (default: six set-ups, every registered one but random-start and front-180 (run as front-180-footprint); --list-setups shows them)")
    p.add_argument("--runs-per-env", type=int, default=2, metavar="K", help="runs per map and set-up (default 2)")
    p.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    p.add_argument("--workers", type=int, default=None, help="simulation processes, and evaluation processes over the set-ups (default: all CPUs)")
    p.add_argument("--protocol", choices=("online", "batch"), default="online",
                   help="snapshot period of the runs: online 30 s (default), batch 600 s")
    p.add_argument("--room-walls", choices=ROOM_WALLS_CHOICES, default="kept",
                   help="the room-missing cases: keep every wall cell of the blanked room (default), or only "
                        "those next to free space outside it, as a robot that never looked in has mapped them")
    p.add_argument("--slam-void", choices=VOID_CHOICES, default="unseen",
                   help=SLAM_VOID_HELP)
    p.add_argument("--plots", action="store_true", help="also write the evaluation's PNG plots per set-up")
    p.add_argument("--list-setups", action="store_true", help="list the robot set-ups and exit")
    p.add_argument("--json", action="store_true", help="print the headline figures as one JSON object")
    p.set_defaults(func=run)


def _headline(result: dict[str, Any]) -> dict[str, Any]:
    def fig(f: dict[str, Any] | None) -> dict[str, Any] | None:
        if not f:
            return None
        c = f["classification"].get("0.5") or {}
        st = f["stopping"]
        return {
            "n_envs": f["n_envs"], "n_runs": f["n_runs"], "n_maps": f["n_maps"],
            "accuracy": c.get("accuracy"), "fe_pct": c.get("fe_pct"), "precision": c.get("precision"),
            "recall": c.get("recall"), "err_A": f["err_A"],
            "stopping": {k: None if v is None else {x: v[x] for x in ("delta_t_hat", "delta_t_bar", "area_missed",
                                                                       "n_early", "n_runs")}
                         for k, v in st.items()},
            "spearman_mean": (f.get("monotonicity") or {}).get("mean"),
        }

    return {
        "out": result["config"].get("out"),
        "by_group": {g: fig(f) for g, f in result["by_group"].items()},
        "overall": fig(result["overall"]),
        "setups": {k: fig(v.get("overall")) for k, v in result["setups"].items()},
        "cases": {g: {k: v["fraction"] for k, v in f.items()} for g, f in
                  list(result["cases"]["by_group"].items()) + [("overall", result["cases"]["overall"])]},
        "timing_s": result["timing_s"],
    }


def run(args: argparse.Namespace) -> int:
    from mapcomplete.evaluation.realbench import (
        DEFAULT_SETUPS,
        SETUPS,
        get_setups,
        run_real_benchmark,
    )
    from mapcomplete.evaluation.realcases import CaseOptions

    if args.list_setups:
        for name in SETUPS.names():
            s = SETUPS.get(name)
            extra = (", start footprint known" if s.known_start_footprint else "") + (
                ", start anywhere" if s.start == "random" else "")
            print(f"{name}{' (default)' if name in DEFAULT_SETUPS else ''}: {s.description} [{s.fov_deg:g} deg, "
                  f"{s.n_beams} beams, {s.max_range_m:g} m, {s.resolution_m:g} m cells, {s.strategy}{extra}]")
        return 0
    if args.realmaps is None:
        raise ConfigError("realbench: give --realmaps DIR (the real-map folder, e.g. ../shared/realmaps)")
    if args.out is None:
        raise ConfigError("realbench: give --out DIR")
    ensure_output_dir(args.out)  # an unwritable output is the one error, before any work
    splits = [s.strip() for s in args.split.split(",") if s.strip()]
    setups = get_setups(args.setups)  # unknown names fail before anything is loaded
    check_count("--runs-per-env", args.runs_per_env)
    check_count("--workers", args.workers)
    quiet = getattr(args, "quiet", False)

    def stage(msg: str) -> None:
        if not quiet:
            sys.stderr.write(f"realbench: {msg}\n")

    result = run_real_benchmark(args.model, args.realmaps, setups, args.out, args.seed, splits=splits,
                                split_file=args.split_file, runs_per_env=args.runs_per_env, workers=args.workers,
                                protocol=args.protocol, plots=args.plots, progress=progress_enabled(args),
                                case_options=CaseOptions(room_walls=args.room_walls),
                                on_stage=stage, slam_void=args.slam_void)
    if args.json:
        head = _headline(result)
        head["out"] = str(args.out)
        print_json(head)
        return 0
    print(f"{args.out}/report.md: {len(result['config']['selection']['maps'])} maps, "
          f"{len(result['setups'])} set-up(s), {result['timing_s']['wall_s']:.0f} s")
    for g in [*result["groups"], "overall"]:
        f = result["overall"] if g == "overall" else result["by_group"].get(g)
        if not f:
            continue
        c = f["classification"].get("0.5") or {}
        acc = "n/a" if c.get("accuracy") is None else f"{100 * c['accuracy']:.1f}%"
        fe = "n/a" if c.get("fe_pct") is None else f"{c['fe_pct']:.2f}%"
        err = "n/a" if f["err_A"] is None else f"{100 * f['err_A']:.1f}%"
        print(f"  {g}: {f['n_runs']} runs, {f['n_maps']} maps, accuracy {acc}, FE {fe}, err_A {err}")
    cases = result["cases"]["overall"]
    r, k = cases["room_missing_called_not_explored"], cases["corners_called_explored"]
    if r["n"] or k["n"]:
        print(f"  cases: room missing called not-explored {r['n_right']}/{r['n']}, "
              f"corners called explored {k['n_right']}/{k['n']}")
    return 0
