"""Training maps from the room-missing / corners cases (evaluation.casedata, `dataset cases`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mapcomplete.cli.main import main
from mapcomplete.dataset.store import (
    DatasetStore,
    RunRecord,
    manifest_rows,
    write_manifest,
    write_metadata,
    write_run,
)
from mapcomplete.envs import Environment, save_environment
from mapcomplete.errors import EvaluationError
from mapcomplete.evaluation.casedata import CASE_DATA_FORMAT, build_case_dataset
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from test_realbench import ROOMS, two_room_grid


def source_data(tmp: Path, *, rooms: bool = True) -> tuple[Path, Path]:
    """An environment (the two rooms of the case-set tests, start in room A) and a data set of
    one run of it whose last snapshot is the complete map (an earlier one: room B unseen)."""
    grid = two_room_grid()
    env = Environment(name="plan", grid=grid, start=Pose2D(2.0, 1.5, 0.0),
                      metadata={"rooms": ROOMS} if rooms else {})
    save_environment(env, tmp / "envs")
    early = grid.cells.copy()
    early[1:31, 82:107] = int(Cell.UNKNOWN)
    n = 2
    rec = RunRecord(env="plan", run=3, seed=11, resolution_m=grid.resolution_m, origin=grid.origin,
                    cells=np.stack([early, grid.cells]), times_s=np.array([0.0, 60.0]),
                    poses=np.zeros((n, 3)), distance_m=np.array([0.0, 9.0]), n_frontiers=np.array([1, 0]),
                    area_fraction=np.array([0.76, 1.0]), largest_cluster_m2=np.array([7.56, 0.0]),
                    explored=np.array([False, True]), T_s=60.0, t_bar_s=60.0,
                    extra={"crop": [0, grid.shape[0], 0, grid.shape[1]]})
    data = tmp / "data"
    write_run(data, rec)
    write_manifest(data, manifest_rows(rec, split="val"))
    write_metadata(data, {"params": {}})
    return data, tmp / "envs"


def test_cases_of_a_run_are_labelled_by_the_rule_and_keep_its_split(tmp_path: Path) -> None:
    data, envs = source_data(tmp_path)
    meta = build_case_dataset(data, envs, tmp_path / "cases", seed=4)
    assert meta["format"] == CASE_DATA_FORMAT and meta["params"]["seed"] == 4
    # room A holds the start: only room B is blanked; 4 corner sets; the base is left out
    assert meta["counts"] == {"runs": 1, "runs_without_rooms": 0, "maps": 5, "room_missing": 1, "corners": 4,
                              "base": 0}
    store = DatasetStore(tmp_path / "cases")
    rows = store.rows(None)
    assert [r.explored for r in rows] == [False, True, True, True, True]
    assert {(r.env, r.run, r.split) for r in rows} == {("plan", 3, "val")}
    rec = store.run(rows[0].file)
    assert [c["kind"] for c in rec.extra["cases"]] == ["room-missing"] + ["corners"] * 4
    assert rec.extra["cases"][0]["room_id"] == "B" and rec.extra["source_snapshot"] == 1
    room = rec.cells[0]
    assert (room[1:31, 82:107] == int(Cell.UNKNOWN)).all() and (room[1:31, 1:81] == int(Cell.FREE)).all()
    assert rows[0].area_fraction == pytest.approx(2400 / 3156) and rows[0].largest_cluster_m2 == pytest.approx(7.56)
    for i in range(1, 5):
        assert 0 < np.count_nonzero(rec.cells[i] == int(Cell.UNKNOWN)) < 4 * 81  # a few sub-m² patches
    # seeded: the same seed gives the same maps, another seed other corners
    again = build_case_dataset(data, envs, tmp_path / "again", seed=4)
    assert again["counts"] == meta["counts"]
    np.testing.assert_array_equal(DatasetStore(tmp_path / "again").run(rows[0].file).cells, rec.cells)
    build_case_dataset(data, envs, tmp_path / "other", seed=5)
    assert not np.array_equal(DatasetStore(tmp_path / "other").run(rows[0].file).cells, rec.cells)


def test_an_interrupted_build_resumes_from_its_run_files(tmp_path: Path) -> None:
    data, envs = source_data(tmp_path)
    out = tmp_path / "cases"
    first = build_case_dataset(data, envs, out, seed=1, include_base=True)
    assert first["counts"]["base"] == 1 and first["counts"]["maps"] == 6
    run_file = out / DatasetStore(out).rows(None)[0].file
    stamp = run_file.stat().st_mtime_ns
    (out / "metadata.json").unlink()  # as if the build stopped before its last write
    again = build_case_dataset(data, envs, out, seed=1, include_base=True)
    assert again["counts"] == first["counts"] and run_file.stat().st_mtime_ns == stamp
    with pytest.raises(EvaluationError, match="already holds a data set"):
        build_case_dataset(data, envs, out, seed=1)


def test_environments_without_rooms_give_nothing_and_a_missing_one_is_named(tmp_path: Path) -> None:
    data, envs = source_data(tmp_path, rooms=False)
    meta = build_case_dataset(data, envs, tmp_path / "cases")
    assert meta["counts"]["runs_without_rooms"] == 1 and meta["counts"]["maps"] == 0
    (envs / "plan.yaml").unlink()
    with pytest.raises(EvaluationError, match=r"plan\.yaml: environment of .* not found"):
        build_case_dataset(data, envs, tmp_path / "c2")
    with pytest.raises(EvaluationError, match="seed: expected an integer >= 0, got -1"):
        build_case_dataset(data, envs, tmp_path / "c3", seed=-1)


def test_cli_dataset_cases(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data, envs = source_data(tmp_path)
    assert main(["dataset", "cases", "--data", str(data), "--envs", str(envs), "--out", str(tmp_path / "o"),
                 "--corner-sets-per-map", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["maps"], out["room_missing"], out["corners"]) == (3, 1, 2)
    assert main(["dataset", "cases", "--data", str(data), "--envs", str(envs), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {tmp_path / 'o'}: already holds a data set; choose another --out\n"
    assert main(["dataset", "cases", "--data", str(tmp_path / "none"), "--envs", str(envs),
                 "--out", str(tmp_path / "p")]) == 2
    assert capsys.readouterr().err == f"error: {tmp_path / 'none'}: data set directory not found\n"
    assert main(["dataset", "cases", "--data", str(data), "--envs", str(envs), "--out", str(tmp_path / "q"),
                 "--rooms-per-map", "-1"]) == 2
    assert "rooms_per_map: expected an integer >= 0" in capsys.readouterr().err
    assert main(["dataset", "cases", "--data", str(data), "--envs", str(envs), "--out", str(tmp_path / "w"),
                 "--corner-sets-per-map", "0", "--room-walls", "seen-from-outside", "--json"]) == 0
    capsys.readouterr()
    meta = json.loads((tmp_path / "w" / "metadata.json").read_text())
    assert meta["params"]["case_options"]["room_walls"] == "seen-from-outside"
    kept, seen = DatasetStore(tmp_path / "o"), DatasetStore(tmp_path / "w")
    (k,), (w,) = ([store.load_grid(r) for r in store.rows(None)
                   if store.run(r.file).extra["cases"][r.snapshot]["kind"] == "room-missing"] for store in (kept, seen))
    # the blanked room keeps fewer occupied cells when only what was seen from outside stays
    assert np.count_nonzero(w.cells == int(Cell.OCCUPIED)) < np.count_nonzero(k.cells == int(Cell.OCCUPIED))


def test_the_case_grid_is_the_base_frame(tmp_path: Path) -> None:
    data, envs = source_data(tmp_path)
    build_case_dataset(data, envs, tmp_path / "cases")
    store = DatasetStore(tmp_path / "cases")
    g = store.load_grid(store.rows(None)[0])
    assert isinstance(g, OccupancyGrid) and g.shape == two_room_grid().shape and g.resolution_m == 0.1
