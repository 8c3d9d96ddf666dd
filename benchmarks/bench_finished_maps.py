"""The model on finished real robot maps: every such map is complete, so it should be ``explored``.

    python benchmarks/bench_finished_maps.py [--realmaps ../shared/realmaps] [--model M] [--compare NAME=M ...]

Loads every ROS map (YAML + image) of the SLAM sources of the real-map folder (``radish_slam``,
``strands``, ``domestic``: maps a real robot made, with their speckle, read from there, never
copied), predicts each with the model (default: the shipped one) and the ``--compare`` models,
and prints one JSON object: per map p_explored, Â and the map statistics (``grid.stats``) that
the shipped model decides on; and per model how many maps it calls explored at θ = 0.5 and the
mean Â (1 would be right for a finished map).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402
from mapcomplete import load_map  # noqa: E402
from mapcomplete.grid.stats import map_stats  # noqa: E402
from mapcomplete.model.infer import CompletenessEstimator  # noqa: E402

SOURCES = ("radish_slam", "strands", "domestic")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--realmaps", default="../shared/realmaps")
    ap.add_argument("--model", default=None, help="model dir or file (default: the shipped model)")
    ap.add_argument("--compare", nargs="*", default=[], metavar="NAME=PATH")
    args = ap.parse_args()
    models = {"model": CompletenessEstimator.load(args.model)}
    for spec in args.compare:
        name, _, path = spec.partition("=")
        models[name] = CompletenessEstimator.load(path)
    root = Path(args.realmaps)
    files = sorted(f for s in SOURCES for f in (root / s).glob("*.yaml"))
    rows: list[dict[str, Any]] = []
    for f in files:
        grid = load_map(f)
        st = map_stats(grid)
        row: dict[str, Any] = {"map": str(f.relative_to(root)), "known_free_m2": st.known_free_m2,
                               "frontier_length_m": st.frontier_length_m, "longest_frontier_m": st.longest_frontier_m,
                               "pockets_m2": st.pockets_m2}
        for name, est in models.items():
            pr = est.predict(grid)
            row[name] = {"p_explored": pr.p_explored, "area_fraction": pr.area_fraction, "explored": pr.explored}
        rows.append(row)
    summary = {name: {"n_maps": len(rows), "called_explored": sum(r[name]["explored"] for r in rows),
                      "mean_area_fraction": sum(r[name]["area_fraction"] or 0.0 for r in rows) / max(len(rows), 1)}
               for name in models}
    emit("finished_maps", {"realmaps": str(root), "models": {k: v.model_name for k, v in models.items()},
                           "summary": summary, "maps": rows})


if __name__ == "__main__":
    main()
