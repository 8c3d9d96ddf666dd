"""The real-building split: which public real maps train, validate and test a model.

``configs/realmaps-split.yaml`` (written by ``scripts/make_realmaps_split.py``) lists every map
of the shared real-map folder with its source, its building and its split; floors of one
building always share a split. The maps themselves are never copied into the repository: they
are read from the folder the user names (``../shared/realmaps`` from the project root).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import yaml

from mapcomplete.errors import EnvironmentFileError

__all__ = ["RealMap", "SPLITS", "SOURCES", "load_realmaps_split", "default_split_file", "select_real_maps"]

SPLITS = ("train", "val", "test")
#: the sources of the split file, in report order
SOURCES = ("school", "office", "kth", "radish_slam", "strands", "domestic")


@dataclass(frozen=True)
class RealMap:
    """One map of the split: ``map`` is relative to the real-map folder."""

    map: str
    source: str
    building: str
    split: str

    def path(self, root: str | os.PathLike[str]) -> Path:
        return Path(root) / self.map

    @property
    def is_slam(self) -> bool:
        """A map a robot built (speckle, glass, clutter), not a clean plan."""
        return self.source in ("radish_slam", "strands", "domestic")

    def void(self, slam_void: str) -> str:
        """The environment ``void`` this map is imported with: ``slam_void`` for a SLAM map,
        ``"outside"`` for a plan (:data:`mapcomplete.envs.VOID_KINDS`)."""
        return slam_void if self.is_slam else "outside"


def default_split_file() -> Path:
    """``configs/realmaps-split.yaml`` of a source checkout (the split is not installed)."""
    return Path(__file__).resolve().parents[3] / "configs" / "realmaps-split.yaml"


def load_realmaps_split(path: str | os.PathLike[str] | None = None) -> list[RealMap]:
    """Read the split file; raises :class:`EnvironmentFileError` naming it on any problem."""
    p = Path(path) if path is not None else default_split_file()
    try:
        doc = yaml.safe_load(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise EnvironmentFileError(f"{p}: real-building split file not found") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise EnvironmentFileError(f"{p}: cannot read the real-building split: {str(exc)[:200]}") from None
    rows = doc.get("maps") if isinstance(doc, dict) else None
    if not isinstance(rows, list) or not rows:
        raise EnvironmentFileError(f"{p}: expected a mapping with a non-empty 'maps' list")
    out: list[RealMap] = []
    building_split: dict[str, str] = {}
    for i, r in enumerate(rows):
        if not isinstance(r, dict) or not all(isinstance(r.get(k), str) for k in ("map", "source", "building", "split")):
            raise EnvironmentFileError(f"{p}: maps[{i}] needs string fields map, source, building, split")
        if r["split"] not in SPLITS:
            raise EnvironmentFileError(f"{p}: maps[{i}] split {r['split'][:20]!r} is not one of {', '.join(SPLITS)}")
        if building_split.setdefault(r["building"], r["split"]) != r["split"]:
            raise EnvironmentFileError(f"{p}: building {r['building'][:40]!r} has floors in two splits")
        out.append(RealMap(r["map"], r["source"], r["building"], r["split"]))
    return out


def select_real_maps(root: str | os.PathLike[str], split: str, *,
                     split_file: str | os.PathLike[str] | None = None,
                     sources: tuple[str, ...] | None = None) -> list[RealMap]:
    """The maps of one split (optionally of some sources) that exist under ``root``.

    Raises :class:`EnvironmentFileError` when ``root`` is not a folder or a listed map is missing.
    """
    if split not in SPLITS:
        raise EnvironmentFileError(f"unknown split {split[:20]!r}; expected one of {', '.join(SPLITS)}")
    r = Path(root)
    if not r.is_dir():
        raise EnvironmentFileError(f"{r}: real-map folder not found")
    maps = [m for m in load_realmaps_split(split_file) if m.split == split
            and (sources is None or m.source in sources)]
    missing = [m.map for m in maps if not m.path(r).is_file()]
    if missing:
        raise EnvironmentFileError(f"{r}: {len(missing)} maps of the split are missing, e.g. {missing[0]}")
    return maps
