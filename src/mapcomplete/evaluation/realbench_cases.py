"""The room-missing / scattered-corners case sets of a real-building benchmark, run and summed up.

For every set-up's data set and every imported floor plan with room polygons, the final map of the
floor's first run gives one case set (:func:`mapcomplete.evaluation.realcases.build_case_set`:
maps with one whole room blanked, maps with a few sub-m² corners blanked, the complete map), drawn
with a generator seeded by the benchmark's seed, the floor and the set-up (:func:`case_rng`), and
predicted by the benchmark's model. :func:`case_figures` gives the share of each kind called
right; :func:`cases_csv` the rows as ``cases.csv``.
"""

from __future__ import annotations

import csv
import io
import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np

from mapcomplete.dataset.labels import LabelRule
from mapcomplete.dataset.store import DatasetStore
from mapcomplete.envs import load_environment
from mapcomplete.evaluation.realcases import CaseOptions, build_case_set
from mapcomplete.evaluation.realdata import RealData, env_name, group_of
from mapcomplete.evaluation.runner import BatchPredictor

__all__ = ["case_rng", "run_case_sets", "case_figures", "cases_csv"]


def case_rng(seed: int, env: str, setup: str) -> np.random.Generator:
    """The generator of one floor's case set under one set-up."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(env.encode()),
                                                         zlib.crc32(setup.encode())]))


def run_case_sets(data: RealData, stores: dict[str, DatasetStore], predictor: BatchPredictor, seed: int,
                  options: CaseOptions, rule: LabelRule) -> tuple[list[dict[str, Any]], dict[str, int]]:
    """One row per case map (set-up, floor, kind, its label facts, ``p_explored``, Â) and the
    counts of what was skipped (floors without a run, cases the builder could not draw)."""
    rows: list[dict[str, Any]] = []
    skipped: dict[str, int] = {"map_without_run": 0}
    for s in data.setups:
        store = stores.get(s.name)
        if store is None:
            continue
        first_run: dict[str, str] = {}
        for r in sorted(store.rows(None), key=lambda r: (r.env, r.run)):
            first_run.setdefault(r.env, r.file)
        for m in data.maps:
            name = env_name(m)
            env_path = data.envs_dirs[s.resolution_m] / f"{name}.yaml"
            env = load_environment(env_path)
            rooms = env.metadata.get("rooms")
            if not rooms:
                continue
            if name not in first_run:
                skipped["map_without_run"] += 1
                continue
            rec = store.run(first_run[name])
            r0, r1, c0, c1 = (int(v) for v in rec.extra["crop"])
            base = rec.grid(rec.n_snapshots - 1)
            cs = build_case_set(base, env.free_mask[r0:r1, c0:c1], rooms, case_rng(seed, name, s.name),
                                start_xy=(env.start.x, env.start.y), options=options, rule=rule,
                                env_cells=env.grid.cells[r0:r1, c0:c1])
            for k, v in cs.skipped.items():
                skipped[k] = skipped.get(k, 0) + v
            out = predictor([c.grid for c in cs.cases])
            p, est = out[0], out[1]
            for i, c in enumerate(cs.cases):
                row = {"setup": s.name, "env": name, "group": group_of(m.source), "run": rec.run,
                       **c.row(), "p_explored": float(p[i]),
                       "area_estimate": None if est is None else float(est[i])}
                rows.append(row)
    return rows, skipped


def case_figures(rows: Sequence[dict[str, Any]], theta: float = 0.5) -> dict[str, Any]:
    """Share of room-missing maps called not-explored, of corner and complete maps called explored."""
    def frac(kind: str, explored: bool) -> dict[str, Any]:
        sel = [r for r in rows if r["kind"] == kind]
        hit = [r for r in sel if (r["p_explored"] >= theta) == explored]
        return {"n": len(sel), "n_right": len(hit), "fraction": len(hit) / len(sel) if sel else None,
                "mean_p_explored": float(np.mean([r["p_explored"] for r in sel])) if sel else None}

    return {"room_missing_called_not_explored": frac("room-missing", False),
            "corners_called_explored": frac("corners", True),
            "base_called_explored": frac("base", True)}


def cases_csv(rows: Sequence[dict[str, Any]]) -> str:
    """The rows of :func:`run_case_sets` as CSV text."""
    cols = ["setup", "env", "group", "run", "kind", "base", "intended_explored", "explored", "area_fraction",
            "largest_cluster_m2", "blanked_m2", "room_id", "room_label", "room_area_m2", "n_patches",
            "p_explored", "area_estimate"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, "") for k in cols})
    return buf.getvalue()
