"""The build directory's book-keeping: what makes a build resumable and its output reproducible.

* ``build.json`` holds the build's parameters; :func:`_prepare_out_dir` creates it, or refuses a
  build with other parameters into the same directory (listing the differences);
* a build resumes from the run files already there (:func:`mapcomplete.dataset.runs.build_run`
  skips them); :func:`_remove_stale_temp_files` drops the partial files of writes that a killed
  process left behind;
* :func:`_finalize` writes ``manifest.csv`` and ``metadata.json`` from the run files alone, once
  every run is there, so an interrupted and resumed build gives the same files as an
  uninterrupted one.
"""

from __future__ import annotations

import contextlib
import hashlib
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from mapcomplete._io import atomic_write_json
from mapcomplete._version import __version__
from mapcomplete.dataset.splits import split_counts
from mapcomplete.dataset.store import (
    RUN_FORMAT_VERSION,
    RunSummary,
    manifest_rows,
    read_run_summary,
    run_path,
    write_manifest,
    write_metadata,
)
from mapcomplete.envs import Environment
from mapcomplete.errors import DatasetError

__all__ = ["DATASET_FORMAT", "BUILD_FILE"]

DATASET_FORMAT = "mapcomplete-dataset"
BUILD_FILE = "build.json"
_BUILD_FILE = BUILD_FILE


def _file_sha256(paths: Iterable[Path]) -> str:
    h = hashlib.sha256()
    for p in paths:
        h.update(p.name.encode("utf-8"))
        h.update(p.read_bytes())
    return h.hexdigest()


def _env_files(yaml_path: Path) -> list[Path]:
    files = [yaml_path, yaml_path.with_suffix(".json")]
    try:
        import yaml

        image = yaml.safe_load(yaml_path.read_text(encoding="utf-8")).get("image")
    except Exception:  # noqa: BLE001 - a broken YAML is reported by load_environment
        image = None
    if isinstance(image, str):
        img = (yaml_path.parent / image).resolve()
        if img.exists():
            files.append(img)
    return files


def _versions(envs: Sequence[Environment]) -> dict[str, Any]:
    from importlib import metadata

    import mapcomplete.sim as sim

    libs = {}
    for lib in ("numpy", "scipy", "scikit-learn", "numba"):
        try:
            libs[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            libs[lib] = None
    gen = sorted({str(e.metadata.get("generator_version")) for e in envs if "generator_version" in e.metadata})
    return {
        "mapcomplete": __version__,
        "simulator": str(getattr(sim, "SIM_VERSION", getattr(sim, "__version__", __version__))),
        "generator": gen,
        "run_file_format": RUN_FORMAT_VERSION,
        "libraries": libs,
    }


def _params_diff(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> list[str]:
    out: list[str] = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k, "<missing>"), new.get(k, "<missing>")
        if isinstance(a, dict) and isinstance(b, dict):
            out.extend(_params_diff(a, b, f"{prefix}{k}."))
        elif a != b:
            out.append(f"{prefix}{k}: stored {_short(a)}, requested {_short(b)}")
    return out


def _short(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 80 else s[:77] + "..."


def _prepare_out_dir(out: Path, params: dict[str, Any]) -> None:
    """Create ``out`` or check that it holds a build with the same parameters."""
    build_file = out / _BUILD_FILE
    if out.exists() and not out.is_dir():
        raise DatasetError(f"{out}: exists and is not a directory")
    if build_file.exists():
        import json

        try:
            stored = json.loads(build_file.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise DatasetError(f"{build_file}: cannot read the stored build parameters: {exc}") from None
        old = stored.get("params") if isinstance(stored, dict) else None
        if not isinstance(old, dict):
            raise DatasetError(f"{build_file}: no 'params' object; not a data set build directory")
        diff = _params_diff(old, params)
        if diff:
            raise DatasetError(
                f"{out}: holds a data set built with other parameters ({'; '.join(diff[:6])}"
                f"{'; ...' if len(diff) > 6 else ''}); use another --out directory or delete this one"
            )
        return
    if out.is_dir() and any(out.iterdir()):
        raise DatasetError(f"{out}: directory is not empty and holds no {_BUILD_FILE}; refusing to build into it")
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(build_file, {"format": DATASET_FORMAT, "params": params})


def _remove_stale_temp_files(out: Path) -> None:
    runs = out / "runs"
    if not runs.is_dir():
        return
    for tmp in runs.glob("*/.run_*.npz.*.tmp"):
        with contextlib.suppress(OSError):
            tmp.unlink()


def _finalize(
    out: Path,
    params: dict[str, Any],
    envs: Sequence[Environment],
    splits: dict[str, str],
    versions: dict[str, Any],
    envs_dir: str,
) -> dict[str, Any]:
    rows = []
    discarded: list[dict[str, Any]] = []
    rejected: list[dict[str, Any]] = []
    runs_per_env: dict[str, int] = {}
    seeds: dict[str, list[int]] = {}
    for env in envs:
        runs_per_env[env.name] = 0
        seeds[env.name] = []
        for k in range(params["runs_per_env"]):
            summ: RunSummary = read_run_summary(out / run_path(env.name, k))
            for d in summ.extra.get("discarded", []):
                discarded.append({"env": env.name, "run": k, **d})
            if summ.extra.get("rejected", False):
                rejected.append({"env": env.name, "run": k, "seed": summ.seed, "A_T": summ.extra.get("A_T")})
                continue
            runs_per_env[env.name] += 1
            seeds[env.name].append(summ.seed)
            rows.extend(manifest_rows(summ, split=splits[env.name]))
    write_manifest(out, rows)
    per_split: dict[str, dict[str, int]] = {}
    for r in rows:
        c = per_split.setdefault(r.split, {"explored": 0, "not-explored": 0})
        c[r.label] += 1
    metadata: dict[str, Any] = {
        "format": DATASET_FORMAT,
        "params": params,
        "label_rule": params["label_rule"],
        "versions": versions,
        "envs_dir": envs_dir,
        "splits": splits,
        "split_counts": (
            {k: sum(1 for v in splits.values() if v == k) for k in ("train", "val", "test")}
            if "env_splits" in params
            else dict(zip(("train", "val", "test"), split_counts(len(envs), params["split_fractions"])))
        ),
        "counts": {
            "environments": len(envs),
            "runs": sum(runs_per_env.values()),
            "snapshots": len(rows),
            "explored": sum(1 for r in rows if r.explored),
            "not_explored": sum(1 for r in rows if not r.explored),
            "per_split": per_split,
            "discarded_runs": len(discarded) + len(rejected),
            "rejected_runs": len(rejected),
        },
        "runs_per_env": runs_per_env,
        "seeds": {
            "base_seed": params["seed"],
            "derivation": "numpy SeedSequence([seed, crc32(env name), run, attempt]), first 64-bit word >> 1",
            "runs": seeds,
        },
        "discarded_runs": discarded,
        "rejected_runs": rejected,
        "manifest": "manifest.csv",
    }
    write_metadata(out, metadata)
    return metadata
