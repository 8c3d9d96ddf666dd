"""Merging data sets: renamed environments, splits kept, files linked, the same maps, refusals, CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mapcomplete.cli.main import main
from mapcomplete.dataset.merge import merge_datasets
from mapcomplete.dataset.store import DatasetStore
from mapcomplete.envs import save_environment
from mapcomplete.errors import DatasetError
from test_dataset_build import _build, _rooms


@pytest.fixture(scope="module")
def two_sets(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    envs = tmp_path_factory.mktemp("envs_m")
    save_environment(_rooms("env_a", 3, 2.0, 2.0), envs)
    out = tmp_path_factory.mktemp("sets")
    a, b = out / "a", out / "b"
    _build(envs, a, runs_per_env=1, seed=1)
    _build(envs, b, runs_per_env=1, seed=2)  # the same building, other runs: names collide
    return a, b


def test_merge_renames_and_keeps_every_map(two_sets: tuple[Path, Path], tmp_path: Path) -> None:
    a, b = two_sets
    meta = merge_datasets([a, b], tmp_path / "m", tags=["gen", "real"])
    sa, sb, sm = DatasetStore(a), DatasetStore(b), DatasetStore(tmp_path / "m")
    assert len(sm) == len(sa) + len(sb) == meta["n_maps"]
    assert {r.env for r in sm.rows()} == {"gen.env_a", "real.env_a"}
    for src, tag in ((sa, "gen"), (sb, "real")):
        mine = [r for r in sm.rows() if r.env.startswith(tag + ".")]
        assert [(r.snapshot, r.label, r.split, r.area_fraction) for r in mine] == \
            [(r.snapshot, r.label, r.split, r.area_fraction) for r in src.rows()]
        for r_m, r_s in zip(mine, src.rows()):
            assert np.array_equal(sm.load_grid(r_m).cells, src.load_grid(r_s).cells)
    assert [s["tag"] for s in meta["sources"]] == ["gen", "real"]
    assert (tmp_path / "m" / "runs" / "gen.env_a" / "run_000.npz").stat().st_nlink >= 1


def test_merge_refusals(two_sets: tuple[Path, Path], tmp_path: Path) -> None:
    a, b = two_sets
    with pytest.raises(DatasetError, match="tags must differ"):
        merge_datasets([a, a], tmp_path / "x")
    with pytest.raises(DatasetError, match="letters"):
        merge_datasets([a], tmp_path / "x", tags=["../up"])
    with pytest.raises(DatasetError, match="not found"):
        merge_datasets([tmp_path / "nope"], tmp_path / "x")
    merge_datasets([a, b], tmp_path / "done", tags=["p", "q"])
    with pytest.raises(DatasetError, match="already holds"):
        merge_datasets([a, b], tmp_path / "done", tags=["p", "q"])


def test_cli_merge(two_sets: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a, b = two_sets
    assert main(["dataset", "merge", str(a), str(b), "--out", str(tmp_path / "m"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["sources"] == ["a", "b"] and out["n_maps"] == len(DatasetStore(tmp_path / "m"))
    assert main(["dataset", "merge", str(a), "--out", str(a)]) == 2
    assert capsys.readouterr().err.startswith("error:")
