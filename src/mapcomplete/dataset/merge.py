"""Merge data sets: one training set from several builds (generated and real buildings, robot set-ups).

Each source keeps its own split of environments; its environments are renamed
``TAG.ENV`` (the tag defaults to the source folder's name) so two builds over the same
buildings with different robots stay apart. Run files are hard-linked where the file
system allows it (copied otherwise), so a merge costs no space; the manifest and the
metadata (each source's metadata under ``sources``) are written atomically, last.
"""

from __future__ import annotations

import os
import re
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

from mapcomplete._io import atomic_write_json
from mapcomplete.dataset.store import DatasetStore, run_path, write_manifest
from mapcomplete.errors import DatasetError

__all__ = ["merge_datasets"]

_TAG = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def _link_or_copy(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    if dst.exists():
        if dst.stat().st_size == src.stat().st_size:
            return  # an earlier, interrupted merge already placed it
        dst.unlink()
    try:
        os.link(src, dst)
    except OSError:
        tmp = dst.with_name(dst.name + ".part")
        shutil.copyfile(src, tmp)
        os.replace(tmp, dst)


def merge_datasets(sources: list[str | os.PathLike[str]], out_dir: str | os.PathLike[str], *,
                   tags: list[str] | None = None) -> dict[str, Any]:
    """Merge the data sets ``sources`` into ``out_dir``; returns the merged metadata.

    Raises :class:`DatasetError` naming the path when a source is not a data set, when tags
    are not unique or not plain names, or when ``out_dir`` holds another data set.
    """
    if not sources:
        raise DatasetError("merge: give at least one data set")
    paths = [Path(s) for s in sources]
    tags = [p.resolve().name for p in paths] if tags is None else list(tags)
    if len(tags) != len(paths):
        raise DatasetError(f"merge: {len(paths)} data sets but {len(tags)} tags")
    for t in tags:
        if not _TAG.match(t):
            raise DatasetError(f"merge: tag {t[:70]!r} must be 1-64 letters, digits, '_' or '-'")
    if len(set(tags)) != len(tags):
        raise DatasetError(f"merge: tags must differ, got {tags}; pass --tags")
    out = Path(out_dir)
    if out.resolve() in {p.resolve() for p in paths}:
        raise DatasetError(f"{out}: the output cannot be one of the inputs")
    if (out / "metadata.json").exists():  # written last: an interrupted merge just reruns
        raise DatasetError(f"{out}: already holds a data set; choose another --out")
    rows = []
    source_meta = []
    for tag, p in zip(tags, paths):
        store = DatasetStore(p)
        for r in store.rows():
            env = f"{tag}.{r.env}"
            file = run_path(env, r.run)
            _link_or_copy(p / r.file, out / file)
            rows.append(replace(r, env=env, file=file))
        source_meta.append({"tag": tag, "path": str(p), "metadata": store.metadata})
    if not rows:
        raise DatasetError(f"merge: the data sets {[str(p) for p in paths]} hold no maps")
    write_manifest(out, rows)
    meta: dict[str, Any] = {
        "merged": True,
        "n_maps": len(rows),
        "sources": source_meta,
        "seeds": {m["tag"]: m["metadata"].get("seeds") for m in source_meta},
        # the evaluation reads the build parameters of one data set; the first source's stand in
        "params": dict(source_meta[0]["metadata"].get("params", {})),
    }
    atomic_write_json(out / "metadata.json", meta)
    return meta
