"""Training maps from the room-missing / corners cases of real floor plans.

Exploration snapshots rarely hold a finished map that lacks exactly one room: a robot passing a
door sees into the room. The real-building benchmark builds such maps on purpose
(:mod:`mapcomplete.evaluation.realcases`), and the shipped model called only one in eight of
them not-explored. :func:`build_case_dataset` turns the same construction into a labelled data
set from the *training* buildings: for each run of a data set built on environments with room
polygons (vector floor plans), the final snapshot gives its complete base map, rooms blanked one
at a time (rule label not-explored) and sets of corner patches (rule label explored). Each run
of the source becomes one run file of case maps (same environment name and run number, same
split), so ``mapcomplete dataset merge`` adds it to a training set and a split by environment
stays one.

The output is a data set like any other (``manifest.csv``, ``metadata.json`` with the seeds and
options, written last); an interrupted build resumes from the run files already written. Every
random choice takes a :class:`numpy.random.Generator` seeded from ``seed``, the environment's
name and the run (``numpy.random.SeedSequence``).
"""

from __future__ import annotations

import os
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from mapcomplete._validation import check_int_at_least
from mapcomplete._version import __version__
from mapcomplete.dataset.labels import LabelRule
from mapcomplete.dataset.store import (
    DatasetStore,
    RunRecord,
    manifest_rows,
    read_run,
    run_path,
    write_manifest,
    write_metadata,
    write_run,
)
from mapcomplete.envs import Environment, load_environment
from mapcomplete.errors import EvaluationError, MapCompleteError
from mapcomplete.evaluation.realcases import CaseOptions, build_case_set

__all__ = ["CASE_DATA_FORMAT", "build_case_dataset"]

CASE_DATA_FORMAT = "mapcomplete-case-data/1"


def _rng(seed: int, env: str, run: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(env.encode()), int(run)]))


def build_case_dataset(
    data_dir: str | os.PathLike[str],
    envs_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    seed: int = 0,
    options: CaseOptions | None = None,
    rule: LabelRule | None = None,
    include_base: bool = False,
) -> dict[str, Any]:
    """Write the case maps of every run of ``data_dir`` to the data set ``out_dir``; returns its metadata.

    ``envs_dir`` holds the environments the runs explored (``ENV.yaml`` with ``metadata["rooms"]``:
    polygons in metres); runs whose environment has no rooms give nothing and are counted. The
    base map (the complete final snapshot) is left out unless ``include_base``: the source data
    set already holds it. Raises :class:`EvaluationError` naming the path for a missing
    environment or an ``out_dir`` that holds another data set.
    """
    seed = check_int_at_least("seed", seed, 0, exc=EvaluationError)
    opts = options if options is not None else CaseOptions()
    lab = rule if rule is not None else LabelRule()
    src = DatasetStore(data_dir, cache_runs=1)
    out = Path(out_dir)
    if (out / "metadata.json").exists():
        raise EvaluationError(f"{out}: already holds a data set; choose another --out")
    envs = Path(envs_dir)
    runs: dict[tuple[str, int], tuple[str, str]] = {}
    for r in src.rows(None):
        runs.setdefault((r.env, r.run), (r.file, r.split))
    rows = []
    counts = {"runs": 0, "runs_without_rooms": 0, "maps": 0, "room_missing": 0, "corners": 0, "base": 0}
    skipped: dict[str, int] = {}
    env: Environment | None = None  # one environment at a time: real floors are large
    for (env_name, run), (file, split) in sorted(runs.items()):
        target = out / run_path(env_name, run)
        if target.is_file():  # resume: written by an earlier, interrupted build
            try:
                done = read_run(target)
            except MapCompleteError:
                target.unlink()
            else:
                rows.extend(manifest_rows(done, split=split))
                _count_kinds(counts, done.extra.get("cases", []))
                counts["runs"] += 1
                continue
        if env is None or env.name != env_name:
            path = envs / f"{env_name}.yaml"
            if not path.is_file():
                raise EvaluationError(f"{path}: environment of {data_dir} not found")
            env = load_environment(path)
        rooms = env.metadata.get("rooms")
        if not rooms:
            counts["runs_without_rooms"] += 1
            continue
        rec = src.run(file)
        crop = rec.extra.get("crop")
        if crop is None or len(crop) != 4:
            raise EvaluationError(f"{src.path / file}: run without its crop window (extra['crop'])")
        r0, r1, c0, c1 = (int(v) for v in crop)
        last = rec.n_snapshots - 1
        cs = build_case_set(rec.grid(last), env.free_mask[r0:r1, c0:c1], rooms, _rng(seed, env_name, run),
                            start_xy=(env.start.x, env.start.y), options=opts, rule=lab,
                            env_cells=env.grid.cells[r0:r1, c0:c1])
        for k, v in cs.skipped.items():
            skipped[k] = skipped.get(k, 0) + v
        cases = [c for c in cs.cases if include_base or c.kind != "base"]
        if not cases:
            counts["runs"] += 1
            continue
        n = len(cases)
        record = RunRecord(
            env=env_name, run=run, seed=rec.seed, resolution_m=rec.resolution_m, origin=rec.origin,
            cells=np.stack([c.grid.cells for c in cases]).astype(np.uint8),
            times_s=np.full(n, float(rec.times_s[last])), poses=np.repeat(rec.poses[last:last + 1], n, axis=0),
            distance_m=np.full(n, float(rec.distance_m[last])), n_frontiers=np.full(n, int(rec.n_frontiers[last])),
            area_fraction=np.array([c.area_fraction for c in cases]),
            largest_cluster_m2=np.array([c.largest_cluster_m2 for c in cases]),
            explored=np.array([c.explored for c in cases], np.bool_), T_s=float(rec.T_s),
            t_bar_s=float(rec.t_bar_s),
            extra={"crop": list(crop), "source": str(src.path / file), "source_snapshot": last,
                   "cases": [{"kind": c.kind, **c.detail} for c in cases]},
        )
        write_run(out, record)
        rows.extend(manifest_rows(record, split=split))
        _count_kinds(counts, record.extra["cases"])
        counts["runs"] += 1
    counts["maps"] = len(rows)
    write_manifest(out, rows)
    metadata = {
        "format": CASE_DATA_FORMAT,
        "mapcomplete_version": __version__,
        "source": str(Path(data_dir)),
        "envs_dir": str(envs),
        "params": {"seed": int(seed), "case_options": opts.to_dict(), "label_rule": lab.to_dict(),
                   "include_base": bool(include_base)},
        "seeds": {"cases": "numpy default_rng(SeedSequence([seed, crc32(env), run]))"},
        "counts": counts,
        "skipped": skipped,
    }
    write_metadata(out, metadata)  # last: its presence marks a finished build
    return metadata


def _count_kinds(counts: dict[str, int], cases: list[dict[str, Any]]) -> None:
    for c in cases:
        key = str(c.get("kind", "")).replace("-", "_")
        if key in counts:
            counts[key] += 1
