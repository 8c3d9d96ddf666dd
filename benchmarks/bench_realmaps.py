"""The model on real buildings: ``mapcomplete.evaluation.realbench.run_real_benchmark``.

Imports the real maps of the chosen splits (``configs/realmaps-split.yaml``) from the real-map
folder, explores each with the robot set-ups, and prints one JSON object: per source group
(school, office, kth, slam), per set-up and overall — accuracy, FE, precision / recall, err_A,
the stopping figures of ``cnn`` θ = 0.5 and of the recommended online setting, the batch view,
the room-missing / corners case set, Spearman's ρ of Â against t — with the wall and CPU time
and the machine. Everything the run writes (resumable) goes to ``--out``.

Usage::

    nice -n 10 python benchmarks/bench_realmaps.py --realmaps ../shared/realmaps --split val,test \\
        [--model M] [--setups a,b,...] [--runs-per-env 2] [--workers 2] [--seed 0] [--out DIR]
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402
from mapcomplete.evaluation.realbench import run_real_benchmark  # noqa: E402


def _brief(f: dict[str, Any] | None) -> dict[str, Any] | None:
    if not f:
        return None
    c5 = f["classification"].get("0.5") or {}
    c8 = f["classification"].get("0.8") or {}
    bv = f.get("batch_view") or {}
    bvc = (bv.get("classification") or {}).get("0.5") or {}
    return {
        "n_envs": f["n_envs"], "n_runs": f["n_runs"], "n_maps": f["n_maps"],
        "accuracy": c5.get("accuracy"), "fe_pct": c5.get("fe_pct"), "precision": c5.get("precision"),
        "recall": c5.get("recall"), "explored_pct": c5.get("explored_pct"),
        "accuracy_0.8": c8.get("accuracy"), "fe_pct_0.8": c8.get("fe_pct"),
        "err_A": f["err_A"],
        "stopping": f["stopping"],
        "spearman": f.get("monotonicity"),
        "batch_view": {"n_maps": bv.get("n_maps"), "accuracy": bvc.get("accuracy"), "fe_pct": bvc.get("fe_pct"),
                       "err_A": bv.get("err_A"), "cnn_theta_0.5": bv.get("cnn_theta_0.5")} if bv else None,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--realmaps", default="../shared/realmaps")
    ap.add_argument("--split", default="val,test", help="comma-separated splits")
    ap.add_argument("--split-file", default=None)
    ap.add_argument("--model", default=None, help="model file or directory (default: the shipped model)")
    ap.add_argument("--setups", default=None, help="comma-separated robot set-ups (default: all)")
    ap.add_argument("--runs-per-env", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="/tmp/bench_realmaps")
    args = ap.parse_args()
    t0 = time.perf_counter()
    c0 = time.process_time()
    res = run_real_benchmark(args.model, args.realmaps, args.setups, args.out, args.seed,
                             splits=[s for s in args.split.split(",") if s], split_file=args.split_file,
                             runs_per_env=args.runs_per_env, workers=args.workers,
                             on_stage=lambda m: print(f"bench_realmaps: {m}", file=sys.stderr, flush=True))
    cpu_main = time.process_time() - c0
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    emit("realmaps", {
        "realmaps": args.realmaps, "splits": args.split, "out": args.out, "seed": args.seed,
        "runs_per_env": args.runs_per_env, "workers": args.workers,
        "model": res["config"]["model"],
        "setups": {k: {"setup": v["setup"], "build": {x: (v.get("build") or {}).get(x) for x in
                                                      ("n_runs", "n_snapshots", "n_discarded", "n_rejected",
                                                       "wall_time_s", "cpu_time_s")},
                       "overall": _brief(v.get("overall"))}
                   for k, v in res["setups"].items()},
        "by_group": {g: _brief(f) for g, f in res["by_group"].items()},
        "overall": _brief(res["overall"]),
        "cases": res["cases"],
        "monotonicity_real_sequences": res["monotonicity"]["real_sequences"],
        "notes": res["notes"],
        "timing_s": {**res["timing_s"], "bench_wall_s": time.perf_counter() - t0, "main_cpu_s": cpu_main,
                     "children_cpu_s": children.ru_utime + children.ru_stime},
    })


if __name__ == "__main__":
    main()
