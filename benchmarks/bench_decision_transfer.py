"""How a statistics decision fitted on one set of buildings transfers to the others (no CNN).

    python benchmarks/bench_decision_transfer.py --model src/mapcomplete/data/model \\
        --set train:train:4:runs/stats-train.npz:R_TRAIN/data/reference,R_TRAIN/data/front-180 \\
        --set val:val:1:runs/stats-val.npz:R/data/reference,R/data/front-180 \\
        --set gen:all:1:runs/stats-gen.npz:GEN/data [--l2 1e-4 1e-2 1e-1] [--out F.json]

Each ``--set NAME:SPLIT:EVERY:CACHE:DIR[,DIR...]`` is a group of labelled maps (``SPLIT`` ``all``
for every split; every ``EVERY``-th map of each run; statistics kept in ``CACHE``). The script
refits the model's decision (:func:`mapcomplete.model.decision.refit_decision`) on each set, at
each ``--l2``, and reports the accuracy and FE (θ 0.5) of every fit, and of the model itself, on
every set, per set and per source (the environment name's prefix, e.g. ``school``, ``kth``). A
fit judged on its own set is an in-sample figure (a separability check, not a candidate). Prints
one JSON object.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402
from mapcomplete.dataset.store import DatasetStore  # noqa: E402


def load_set(spec: str) -> tuple[str, dict[str, Any]]:
    from mapcomplete.model.decision import StatsCache, collect_stats

    name, split, every, cache_path, dirs = spec.split(":", 4)
    cache = StatsCache(cache_path)
    xs, ys, src = [], [], []
    for d in dirs.split(","):
        t = collect_stats(DatasetStore(d, cache_runs=1), None if split == "all" else split, stats="map-v2",
                          every=int(every), cache=cache)
        xs.append(t.stats)
        ys.append(t.explored)
        src += [e.split("-")[0] for e in t.env]
    cache.save()
    return name, {"x": np.concatenate(xs), "y": np.concatenate(ys), "source": np.array(src), "spec": spec}


def figures(net: Any, s: dict[str, Any]) -> dict[str, Any]:
    from mapcomplete.model.decision import decision_probabilities

    e = decision_probabilities(net, s["x"]) >= 0.5
    y = s["y"]
    out: dict[str, Any] = {"accuracy": round(float((e == y).mean()), 4), "fe": round(float((e & ~y).mean()), 4),
                           "n": int(len(y)), "per_source": {}}
    for src in sorted(set(s["source"])):
        m = s["source"] == src
        out["per_source"][src] = {"accuracy": round(float((e[m] == y[m]).mean()), 4), "n": int(m.sum()),
                                  "explored_share": round(float(y[m].mean()), 4)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", required=True, help="a model with decision 'stats'")
    ap.add_argument("--set", dest="sets", required=True, nargs="+", action="extend",
                    metavar="NAME:SPLIT:EVERY:CACHE:DIRS")
    ap.add_argument("--l2", nargs="+", type=float, default=[1e-4])
    ap.add_argument("--out", default=None)
    args = ap.parse_args()

    from mapcomplete.model.checkpoint import load_networks
    from mapcomplete.model.decision import refit_decision

    t0 = time.perf_counter()
    net = load_networks(args.model).classifier
    sets = dict(load_set(s) for s in args.sets)
    out: dict[str, Any] = {"command": " ".join(["python", *sys.argv]), "model": args.model,
                           "sets": {k: {"spec": v["spec"], "n_maps": int(len(v["y"])),
                                        "explored_share": round(float(v["y"].mean()), 4)} for k, v in sets.items()},
                           "model_itself": {k: figures(net, v) for k, v in sets.items()}, "fits": []}
    for fit_on, s in sets.items():
        for l2 in args.l2:
            new, fit = refit_decision(net, s["x"], s["y"], l2=l2)
            out["fits"].append({"fitted_on": fit_on, "l2": l2, "iterations": fit.iterations,
                                "judged_on": {k: figures(new, v) for k, v in sets.items()}})
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    emit("decision_transfer", out, out=args.out)


if __name__ == "__main__":
    main()
