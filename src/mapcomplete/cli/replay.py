"""``mapcomplete replay SOURCE``: completeness over time of a recorded run, and when it would stop.

SOURCE is a ROS 1 ``.bag``, a ROS 2 bag (directory, ``.db3`` or ``.mcap``) or a
directory of saved maps (map_saver YAML + PGM, or ``.npz``). Every
``nav_msgs/OccupancyGrid`` on ``--topic`` (or every saved map) is evaluated,
or one every ``--every-s`` seconds of recorded time, and the stopping
criterion runs over the results. A message or map file that cannot be read is
skipped, counted and reported (stderr warnings, ``n_bad`` / ``bad`` in the
summary); when none can be read it is an error. With ``--out`` writes
``OUT/timeseries.csv``, ``OUT/timeseries.png`` and ``OUT/replay.json`` and
prints the summary; without it prints one row per evaluated map and the
summary to stdout (JSON lines with ``--json``, a table otherwise).

Exit codes: 0 done (whether or not the criterion stopped: see ``stopped``), 2 user error.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
from pathlib import Path
from typing import Any

from mapcomplete.cli.common import ensure_output_dir, print_json, progress_enabled

ORDER = 60


def register(sub: Any) -> None:
    p = sub.add_parser(
        "replay", help="completeness over time of a rosbag or a directory of saved maps",
        description="Evaluate every map of a recorded run (ROS 1 .bag, ROS 2 bag directory / .db3 / .mcap, "
                    "or a directory of map_saver .yaml or .npz maps) and report when the stopping "
                    "criterion would have stopped. Maps that cannot be read are skipped and reported. "
                    "With --out writes timeseries.csv, timeseries.png and replay.json; without it prints "
                    "one row per map (JSON lines with --json).",
    )
    p.add_argument("source", metavar="SOURCE", help="bag file or directory, or a directory of saved maps")
    p.add_argument("--topic", default="/map", help="nav_msgs/OccupancyGrid topic in the bag (default /map)")
    p.add_argument("--model", default=None, metavar="M", help="model file or directory (default: the shipped model)")
    p.add_argument("--threshold", type=float, default=None, metavar="T",
                   help="theta: p_explored at or above which a map is explored (default 0.5); also the "
                        "theta of a bare --criterion cnn / cnn-conservative")
    p.add_argument("--min-known-m2", type=float, default=None, metavar="M2",
                   help="smallest known area (m2) of a map the model judges; no model criterion stops on a "
                        "smaller one (default 5)")
    p.add_argument("--criterion", default=None, metavar="SPEC",
                   help="stopping criterion NAME[:KEY=VALUE...], e.g. cnn, cnn-conservative:k=3, sprt, "
                        "frontiers, entropy:window_s=300 (default: the default online criterion, "
                        "mapcomplete.stopping.DEFAULT_ONLINE_CRITERION; --threshold then sets only 'explored')")
    p.add_argument("--frontier-count-topic", default=None, metavar="TOPIC",
                   help="bags only: std_msgs/Int32 topic with the explorer's number of reachable frontiers; "
                        "the latest count is the criterion's n_frontiers, as in the ROS 2 node (for "
                        "frontiers:source=explorer members)")
    p.add_argument("--frontier-count-max-age-s", type=float, default=None, metavar="S",
                   help="with --frontier-count-topic: a count recorded more than S seconds before a map is "
                        "not used (default 30, the node's)")
    p.add_argument("--every-s", type=float, default=None, metavar="S",
                   help="evaluate one map every S seconds of recorded time (default: every map)")
    p.add_argument("--period-s", type=float, default=None, metavar="S",
                   help="directories only: maps are S seconds apart (default: times from the file names "
                        "or modification times)")
    p.add_argument("--clock", choices=("header", "bag"), default="header",
                   help="bags only: time stamp of a map: its header stamp (default) or recording time")
    p.add_argument("--out", default=None, metavar="OUT_DIR",
                   help="folder for timeseries.csv/.png and replay.json (default: print the rows to stdout)")
    p.add_argument("--json", action="store_true",
                   help="with --out: print the summary as one JSON object; without: JSON lines, one per map "
                        "then the summary")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mapcomplete.errors import ConfigError
    from mapcomplete.ros2.core import DEFAULT_FRONTIER_COUNT_MAX_AGE_S, RateGate, make_criterion
    from mapcomplete.ros2.replay import check_frontier_count_max_age

    # Arguments and the output folder first: a typo must not cost a model load or a long replay.
    make_criterion(args.criterion, threshold=args.threshold)
    RateGate(args.every_s)
    if args.frontier_count_max_age_s is not None and not args.frontier_count_topic:
        raise ConfigError("--frontier-count-max-age-s applies only with --frontier-count-topic")
    max_age_s = check_frontier_count_max_age(DEFAULT_FRONTIER_COUNT_MAX_AGE_S if args.frontier_count_max_age_s
                                             is None else args.frontier_count_max_age_s)
    out = None if args.out is None else ensure_output_dir(args.out)

    from tqdm import tqdm

    from mapcomplete._io import atomic_write_json
    from mapcomplete.model.infer import CompletenessEstimator
    from mapcomplete.ros2.replay import open_source, replay, write_timeseries_csv

    kind, maps = open_source(args.source, topic=args.topic, period_s=args.period_s, clock=args.clock)
    counts = None
    if args.frontier_count_topic:
        if kind != "bag":
            raise ConfigError(f"{args.source}: --frontier-count-topic applies to bags, not to directories of maps")
        from mapcomplete.mapio.rosbag import read_counts

        counts = read_counts(args.source, topic=args.frontier_count_topic)
    load_kw: dict[str, Any] = {} if args.threshold is None else {"threshold": args.threshold}
    if args.min_known_m2 is not None:
        load_kw["min_known_m2"] = args.min_known_m2
    estimator = CompletenessEstimator.load(args.model, **load_kw)
    make_criterion(args.criterion, threshold=args.threshold, has_area=estimator.has_area)
    bar = tqdm(desc="replay", unit="map", file=sys.stderr, disable=not progress_enabled(args))

    def tick(_sample: Any) -> None:
        bar.update(1)

    try:
        result = replay(maps, estimator, criterion=args.criterion, threshold=args.threshold,
                        every_s=args.every_s, on_sample=tick, frontier_counts=counts,
                        frontier_count_max_age_s=max_age_s)
    finally:
        bar.close()
    _warn_bad(result)
    summary: dict[str, Any] = {
        "source": str(args.source),
        "source_kind": kind,
        "topic": args.topic if kind == "bag" else None,
        "model": estimator.describe(),
        "threshold": estimator.threshold,
        **result.summary(),
    }
    if out is None:
        if args.json:
            _print_json_rows(result, summary)
        else:
            _print_table(result)
            _print_summary(args.source, result)
        return 0
    csv_path = write_timeseries_csv(result, out / "timeseries.csv")
    png_path = out / "timeseries.png"
    plot_timeseries(result, png_path, title=Path(args.source).name)
    summary["files"] = {"csv": str(csv_path), "png": str(png_path), "json": str(out / "replay.json")}
    atomic_write_json(out / "replay.json", summary)
    if args.json:
        print_json(summary)
        return 0
    _print_summary(args.source, result)
    print(f"  wrote {csv_path}, {png_path}, {out / 'replay.json'}")
    return 0


def _warn_bad(result: Any) -> None:
    """The skipped maps as warnings on stderr: the count and the first reasons."""
    from mapcomplete.ros2.replay import MAX_BAD_LISTED

    if not result.bad:
        return
    sys.stderr.write(f"warning: skipped {result.n_bad} of {result.n_maps} maps that cannot be read\n")
    for b in result.bad[:MAX_BAD_LISTED]:
        sys.stderr.write(f"warning:   {' '.join(b.reason.split())}\n")
    if result.n_bad > MAX_BAD_LISTED:
        sys.stderr.write(f"warning:   ... and {result.n_bad - MAX_BAD_LISTED} more\n")


def _rows(result: Any) -> list[dict[str, Any]]:
    """One dict per evaluated map: the sample, its index, time since the first map and the (latched) stop."""
    t0 = result.start_s
    stop = result.stop_index
    return [{"type": "map", "index": i, **s.to_dict(), "t_rel_s": s.stamp_s - t0, "n_frontiers": n,
             "stop": stop is not None and i >= stop}
            for i, (s, n) in enumerate(zip(result.samples, result.sample_frontier_counts))]


def _print_json_rows(result: Any, summary: dict[str, Any]) -> None:
    for row in _rows(result):
        sys.stdout.write(json.dumps(row, sort_keys=True) + "\n")
    sys.stdout.write(json.dumps({"type": "summary", **summary}, sort_keys=True) + "\n")


def _print_table(result: Any) -> None:
    print(f"{'index':>5}  {'t_rel_s':>9}  {'p_explored':>10}  {'area_fraction':>13}  {'explored':>8}  "
          f"{'known_m2':>9}  {'latency_ms':>10}  source")
    small = False
    for row in _rows(result):
        area = "n/a" if row["area_fraction"] is None else f"{row['area_fraction']:.3f}"
        if row["judgeable"]:
            explored = "yes" if row["explored"] else "no"
        else:
            explored, small = "-", True
        mark = "  <- stop" if row["index"] == result.stop_index else ""
        print(f"{row['index']:>5}  {row['t_rel_s']:>9.1f}  {row['p_explored']:>10.3f}  {area:>13}  {explored:>8}  "
              f"{row['known_m2']:>9.2f}  {row['latency_ms']:>10.1f}  {row['source']}{mark}")
    if small:
        print("  explored '-': the map's known area is below min_known_m2; the model does not judge it")


def _print_summary(source: str, result: Any) -> None:
    bad = f", {result.n_bad} unreadable skipped" if result.n_bad else ""
    print(f"{source}: {result.n_maps} maps, {len(result.samples)} evaluated{bad} "
          f"({result.end_t_rel_s:.1f} s of recording), criterion {result.criterion}")
    stop = result.stop_sample
    if stop is None:
        print("  the criterion never stopped")
    else:
        area = "n/a" if stop.area_fraction is None else f"{stop.area_fraction:.3f}"
        print(f"  stop at t = {result.stop_t_rel_s:.1f} s (stamp {stop.stamp_s:.3f} s, map {stop.source}): "
              f"p_explored {stop.p_explored:.3f}, estimated area fraction {area}")
    last = result.samples[-1]
    last_area = "n/a" if last.area_fraction is None else f"{last.area_fraction:.3f}"
    print(f"  last map: p_explored {last.p_explored:.3f}, estimated area fraction {last_area}")
    if last.remaining_free_m2 is not None:
        lo, hi = last.remaining_free_m2_low, last.remaining_free_m2_high
        band = "" if lo is None and hi is None else \
            f" [{'?' if lo is None else f'{lo:.0f}'}, {'unbounded' if hi is None else f'{hi:.0f}'}]"
        eta = "" if last.eta_s is None else f", about {last.eta_s / 60:.1f} min at the recent coverage rate"
        print(f"  left: ~{last.remaining_free_m2:.0f} m2 of free area{band} of an estimated "
              f"{last.estimated_total_free_m2:.0f} m2{eta}")


def plot_timeseries(result: Any, path: Path, *, title: str = "") -> Path:
    """p_explored and Â over recorded time, theta and the stop time marked (PNG, written atomically)."""
    from matplotlib.figure import Figure

    from mapcomplete._io import atomic_write_bytes

    t0 = result.start_s
    minutes = result.end_t_rel_s > 600.0
    scale = 60.0 if minutes else 1.0
    t = [(s.stamp_s - t0) / scale for s in result.samples]
    fig = Figure(figsize=(8.0, 4.0), dpi=110)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(t, [s.p_explored for s in result.samples], "-o", ms=3, color="tab:blue", label="p_explored")
    if all(s.area_fraction is not None for s in result.samples):
        ax.plot(t, [s.area_fraction for s in result.samples], "-s", ms=3, color="tab:green",
                label="Â (estimated area fraction)")
    theta = result.samples[0].threshold
    ax.axhline(theta, color="tab:blue", ls=":", lw=1, label=f"θ = {theta:g}")
    stop = result.stop_t_rel_s
    if stop is not None:
        ax.axvline(stop / scale, color="tab:red", lw=1.5, label=f"stop ({result.criterion}) at {stop / scale:.1f} {'min' if minutes else 's'}")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("time since first map (min)" if minutes else "time since first map (s)")
    ax.set_ylabel("probability / fraction")
    ax.set_title(title or "replay")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    rem = [s.remaining_free_m2 for s in result.samples]
    if any(r is not None for r in rem):  # how much is left, on a second axis
        ax2 = ax.twinx()
        nan = float("nan")
        ax2.plot(t, [nan if r is None else r for r in rem], "-", color="tab:purple", lw=1.2,
                 label="remaining free m² (estimate)")
        lo = [s.remaining_free_m2_low for s in result.samples]
        hi = [s.remaining_free_m2_high for s in result.samples]
        if any(v is not None for v in lo):
            ax2.fill_between(t, [nan if v is None else v for v in lo], [nan if v is None else v for v in hi],
                             color="tab:purple", alpha=0.15, lw=0, label="90 % interval")
        ax2.set_ylim(bottom=0)
        ax2.set_ylabel("remaining free area (m²)")
        ax2.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(path, buf.getvalue())
    return path
