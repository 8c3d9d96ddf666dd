"""Write configs/realmaps-split.yaml: the real-building train / validation / test split.

Split by *building*, never by map: floors of one building share a building id. Within each
source the buildings are shuffled with a seeded generator and dealt 60 / 20 / 20 %. The output
is an explicit list (one row per map file) so the split stays fixed even if this rule changes;
rerun only to add maps: ``python scripts/make_realmaps_split.py ../shared/realmaps``.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import yaml

SEED = 2026
FRACTIONS = (0.6, 0.2, 0.2)
SPLITS = ("train", "val", "test")

# floors of one building whose file names do not share a stem by the rule below
SAME_BUILDING = {"RomainRolland1": "RomainRoland", "RomainRoland2": "RomainRoland",
                 "rockislandgroundfloor": "rockisland", "rockislandsecondfloor": "rockisland",
                 "floorplanLOWER": "floorplan", "floorplanMAIN": "floorplan",
                 "scuolasconosciuta": "scuolasconosciuta"}


def building_id(source: str, stem: str) -> str:
    if source == "kth":  # kth_50010535_PLAN1 -> floors share the first six digits of the id
        return "kth_" + re.match(r"kth_(\d{6})", stem).group(1)  # type: ignore[union-attr]
    stem = stem.removesuffix("_updated")
    if stem in SAME_BUILDING:
        return SAME_BUILDING[stem]
    return stem


def group_floors(maps: list[tuple[str, str, str]]) -> list[tuple[str, str, str]]:
    """Plans whose stems differ only by a trailing floor number (``Sabadell1``, ``Sabadell2``,
    ``Valleceppi_P0``) are floors of one building; a stem no other plan shares stays its own."""
    def base(b: str) -> str:
        return re.sub(r"(_P\d+|_\d+|\d+)$", "", b)
    counts: dict[str, int] = {}
    for s, _, b in maps:
        if s.startswith("floorplans_xml"):
            counts[base(b)] = counts.get(base(b), 0) + 1
    return [(s, rel, base(b) if s.startswith("floorplans_xml") and counts[base(b)] > 1 else b)
            for s, rel, b in maps]


def main(root: Path) -> None:
    maps: list[tuple[str, str, str]] = []  # (source, relative path, building)
    for source, pattern in (("floorplans_xml/school", "*.xml"), ("floorplans_xml/office", "*.xml"),
                            ("kth", "*.yaml"), ("radish_slam", "*.yaml"), ("strands", "*.yaml"),
                            ("domestic", "*.yaml")):
        for f in sorted((root / source).glob(pattern)):
            maps.append((source, f"{source}/{f.name}", building_id(source, f.stem)))
    maps = group_floors(maps)
    rng = np.random.default_rng(SEED)
    assign: dict[str, str] = {}
    # SLAM maps are few and precious as a test of real robot maps: one source group
    groups = {"school": "floorplans_xml/school", "office": "floorplans_xml/office", "kth": "kth",
              "slam": ("radish_slam", "strands", "domestic")}
    for _name, srcs in groups.items():
        srcs = (srcs,) if isinstance(srcs, str) else srcs
        buildings = sorted({b for s, _, b in maps if s in srcs})
        order = [buildings[i] for i in rng.permutation(len(buildings))]
        n = len(order)
        n_val = max(1, round(FRACTIONS[1] * n))
        n_test = max(1, round(FRACTIONS[2] * n))
        for i, b in enumerate(order):
            assign[b] = "val" if i < n_val else "test" if i < n_val + n_test else "train"
    rows = [{"map": rel, "source": s.split("/")[-1] if s.startswith("floorplans") else s,
             "building": b, "split": assign[b]} for s, rel, b in maps]
    out = Path(__file__).resolve().parents[1] / "configs" / "realmaps-split.yaml"
    header = ("# Real-building split (by building, never by map): written by "
              f"scripts/make_realmaps_split.py, seed {SEED}.\n# Paths are relative to the realmaps "
              "folder (../shared/realmaps from the project root).\n")
    counts = {s: sum(r["split"] == s for r in rows) for s in SPLITS}
    body = yaml.safe_dump({"seed": SEED, "counts": counts, "maps": rows}, sort_keys=False)
    out.write_text(header + body, encoding="utf-8")
    print(counts, {s: len({r["building"] for r in rows if r["split"] == s}) for s in SPLITS})


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/realmaps"))
