"""Refitting a model's statistics decision (mapcomplete.model.decision, `refit-decision`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from mapcomplete.cli.main import main  # noqa: E402
from mapcomplete.dataset.store import (  # noqa: E402
    DatasetStore,
    RunRecord,
    manifest_rows,
    write_manifest,
    write_metadata,
    write_run,
)
from mapcomplete.errors import ModelError  # noqa: E402
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D  # noqa: E402
from mapcomplete.grid.stats import side_input  # noqa: E402
from mapcomplete.model.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from mapcomplete.model.decision import (  # noqa: E402
    collect_stats,
    decision_probabilities,
    extend_side_input,
    refit_decision,
)
from mapcomplete.model.nets import create_model  # noqa: E402


def stats_net(seed: int = 0):  # type: ignore[no-untyped-def]
    torch.manual_seed(seed)
    net = create_model("tiny", task="two-head", image_size=32, stats="map-v1", decision="stats")
    net.train()
    with torch.no_grad():  # give the batch norm running statistics of real values
        s = torch.from_numpy(np.stack([side_input(g, "map-v1") for g in room_grids()]))
        for _ in range(20):
            net(torch.rand(len(s), 1, 32, 32), s)
    return net.eval()


def room_grids() -> list[OccupancyGrid]:
    """A 12 x 12 room at 0.5 m revealed band by band: 2, 5, 8, 11, 12, 12 rows known."""
    out = []
    for k in (2, 5, 8, 11, 12, 12):
        c = np.full((12, 12), int(Cell.UNKNOWN), np.uint8)
        c[:k] = int(Cell.FREE)
        c[0] = int(Cell.OCCUPIED)
        out.append(OccupancyGrid(c, 0.5))
    return out


def write_data(root: Path, split: str = "train") -> Path:
    rows = []
    for e in range(2):
        grids = room_grids()
        n = len(grids)
        explored = np.array([False, False, False, False, True, True])
        times = np.arange(n, dtype=np.float64) * 30.0
        rec = RunRecord(env=f"env_{e}", run=0, seed=0, resolution_m=0.5, origin=Pose2D(0.0, 0.0, 0.0),
                        cells=np.stack([g.cells for g in grids]), times_s=times, poses=np.zeros((n, 3)),
                        distance_m=times, n_frontiers=np.zeros(n, np.int64),
                        area_fraction=np.array([2, 5, 8, 11, 12, 12]) / 12.0, largest_cluster_m2=np.zeros(n),
                        explored=explored, T_s=150.0, t_bar_s=120.0)
        write_run(root, rec)
        rows.extend(manifest_rows(rec, split=split))
    write_manifest(root, rows)
    write_metadata(root, {"format": "mapcomplete-dataset",
                          "params": {"protocol": "online", "snapshot_every_s": 30.0, "runs_per_env": 1}})
    return root


def test_collect_stats_reads_every_map_of_the_split(tmp_path: Path) -> None:
    store = DatasetStore(write_data(tmp_path / "d"))
    t = collect_stats(store, "train", stats="map-v1")
    assert len(t) == 12 and t.stats.shape == (12, 18) and t.n_skipped == 0
    assert t.explored.tolist() == [False] * 4 + [True] * 2 + [False] * 4 + [True] * 2
    assert t.env == ["env_0"] * 6 + ["env_1"] * 6
    np.testing.assert_allclose(t.stats[1], side_input(room_grids()[1], "map-v1"), rtol=1e-6)
    assert len(collect_stats(store, "val", stats="map-v1")) == 0


def test_refit_separates_the_labels_and_changes_only_the_decision() -> None:
    net = stats_net()
    grids = room_grids()
    x = np.stack([side_input(g, "map-v1") for g in grids])
    y = np.array([False, False, False, False, True, True])
    new, fit = refit_decision(net, x, y, l2=1e-4)
    p = decision_probabilities(new, x)
    assert (p[y] > 0.5).all() and (p[~y] < 0.5).all()
    assert fit.accuracy_after == 1.0 and fit.loss_after < fit.loss_before and fit.n_maps == 6 and fit.n_explored == 2
    before, after = net.state_dict(), new.state_dict()
    changed = sorted(k for k in before if not torch.equal(before[k], after[k]))
    assert changed == ["cls_decide.bias", "cls_decide.weight"]
    # the refit network's p (from the full forward pass) is the decision's
    with torch.no_grad():
        out = new(torch.rand(6, 1, 32, 32), torch.from_numpy(x))
    np.testing.assert_allclose(torch.softmax(out["logits"], 1)[:, 1].numpy(), p, atol=1e-6)
    # deterministic: the same inputs give the same weights
    again, _ = refit_decision(net, x, y, l2=1e-4)
    assert torch.equal(again.cls_decide.weight, new.cls_decide.weight)
    # a larger penalty gives smaller weights; weights move the fit toward the heavier maps
    strong, _ = refit_decision(net, x, y, l2=1.0)
    assert strong.cls_decide.weight.norm() < new.cls_decide.weight.norm()
    w = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 0.0])
    _, fw = refit_decision(net, x, y, sample_weight=w)
    assert fw.n_maps == 6


def test_refit_refuses_bad_input() -> None:
    net = stats_net()
    x = np.stack([side_input(g, "map-v1") for g in room_grids()])
    y = np.array([False, False, False, False, True, True])
    with pytest.raises(ModelError, match=r"stats: expected a \[N, 18\] array \(map-v1\), got shape \(6, 5\)"):
        refit_decision(net, x[:, :5], y)
    with pytest.raises(ModelError, match="expected 6 labels"):
        refit_decision(net, x, y[:3])
    with pytest.raises(ModelError, match="needs maps of both labels; all 6 maps are explored"):
        refit_decision(net, x, np.ones(6, bool))
    bad = x.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ModelError, match="finite"):
        refit_decision(net, bad, y)
    with pytest.raises(ModelError, match="sample_weight"):
        refit_decision(net, x, y, sample_weight=-np.ones(6))
    with pytest.raises(Exception, match="l2: expected a number >= 0"):
        refit_decision(net, x, y, l2=-1.0)
    joint = create_model("tiny", task="two-head", image_size=32, stats="map-v1")
    with pytest.raises(ModelError, match="only a network with decision 'stats'"):
        refit_decision(joint, x, y)


def test_extend_side_input_keeps_every_output_until_the_decision_is_refitted() -> None:
    net = stats_net()
    grids = []
    for g in room_grids():  # a far wall seen: the unknown lies inside the known box (map-v2/v3 look there)
        c = g.cells.copy()
        c[-1] = int(Cell.OCCUPIED)
        grids.append(OccupancyGrid(c, g.resolution_m))
    s1 = np.stack([side_input(g, "map-v1") for g in grids])
    s3 = np.stack([side_input(g, "map-v3") for g in grids])
    wide = extend_side_input(net, "map-v3", s3)
    assert wide.config.stats == "map-v3" and wide.n_stats == 32 == s3.shape[1]
    assert net.config.stats == "map-v1"  # the base is not changed
    x = torch.rand(len(grids), 1, 32, 32)
    with torch.no_grad():
        a, b = net(x, torch.from_numpy(s1)), wide(x, torch.from_numpy(s3))
    assert set(a) == set(b)
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=1e-6)
    # the new values' normalisation comes from the given maps
    z = np.log1p(np.clip(s3[:, 18:], 0, None))
    assert wide.stats_embed is not None
    np.testing.assert_allclose(wide.stats_embed.norm.running_mean[18:].numpy(), z.mean(0), rtol=1e-5, atol=1e-6)
    explored = np.array([False, False, False, False, True, True])
    refit, _ = refit_decision(wide, s3, explored, l2=1e-3)
    assert refit.cls_decide is not None and float(refit.cls_decide.weight[:, 18:].detach().abs().sum()) > 0
    with pytest.raises(ModelError, match="'map-v1' does not extend the network's side input 'map-v1'"):
        extend_side_input(net, "map-v1", s1)
    with pytest.raises(ModelError, match=r"values: expected a \[N >= 2, 32\] array \(map-v3\), got shape \(6, 18\)"):
        extend_side_input(net, "map-v3", s1)
    with pytest.raises(ModelError, match="does not extend"):
        extend_side_input(wide, "map-v2", s3[:, :23])


def base_model(tmp_path: Path, config_yaml: str) -> tuple[Path, Path, Path]:
    """(a map-v1 base model directory with ``config_yaml``, a data set, the output path)."""
    base = tmp_path / "base"
    base.mkdir()
    save_checkpoint(base / "model.pt", stats_net())
    (base / "config.yaml").write_text(config_yaml)
    return base, write_data(tmp_path / "d"), tmp_path / "new"


def test_cli_refit_decision_with_a_newer_side_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base, data, out = base_model(tmp_path, "model: tiny\nstats: map-v1\ndecision: stats\n")
    assert main(["refit-decision", "--model", str(base), "--data", str(data), "--stats", "map-v3",
                 "--out", str(out), "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["stats"] == "map-v3" and rec["base_stats"] == "map-v1" and rec["fit"]["n_maps"] == 12
    assert (out / "config.yaml").read_text() == "model: tiny\nstats: map-v3\ndecision: stats\n"
    net, _ = load_checkpoint(out / "model.pt")
    assert net.config.stats == "map-v3"
    from mapcomplete.model.infer import CompletenessEstimator

    est = CompletenessEstimator.load(out, calibration=False, min_known_m2=0.0)
    g = room_grids()[3]
    assert est.predict(g).p_explored == pytest.approx(
        float(decision_probabilities(net, side_input(g, "map-v3")[None])[0]), abs=1e-5)
    assert main(["refit-decision", "--model", str(base), "--data", str(data), "--stats", "map-v9",
                 "--out", str(tmp_path / "x")]) == 2
    assert "--stats: expected a newer version than the model's 'map-v1' (map-v2, map-v3), got 'map-v9'" \
        in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_cli_refit_decision(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base, data, out = base_model(tmp_path, "model: tiny\n")
    rc = main(["refit-decision", "--model", str(base), "--data", str(data), str(data), "--weights", "1", "0.5",
               "--stats-cache", str(tmp_path / "cache.npz"), "--out", str(out), "--json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["fit"]["n_maps"] == 24 and summary["fit"]["n_explored"] == 8
    assert [s["weight"] for s in summary["sources"]] == [1.0, 0.5]
    assert (tmp_path / "cache.npz").is_file() and [s["every"] for s in summary["sources"]] == [1, 1]
    rec = json.loads((out / "refit.json").read_text())
    assert rec["base_model_sha256"] and rec["stats"] == "map-v1" and rec["split"] == "train"
    assert (out / "config.yaml").read_text() == "model: tiny\n" and (out / "model.onnx").is_file()
    net, ckpt = load_checkpoint(out / "model.pt")
    assert ckpt["decision_refit"]["fit"]["n_maps"] == 24
    from mapcomplete.model.infer import CompletenessEstimator

    est = CompletenessEstimator.load(out, calibration=False, min_known_m2=0.0)
    g = room_grids()[5]
    assert est.predict(g).p_explored == pytest.approx(
        float(decision_probabilities(net, side_input(g, "map-v1")[None])[0]), abs=1e-5)
    # bad input: one error line, exit 2, nothing written
    assert main(["refit-decision", "--model", str(base), "--data", str(data), "--out", str(out)]) == 2
    assert "already holds a model" in capsys.readouterr().err
    assert main(["refit-decision", "--model", str(base), "--data", str(data), "--split", "val",
                 "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "no map in split 'val'" in err and "splits in the data set: train" in err
    assert not (tmp_path / "x").exists()
    assert main(["refit-decision", "--model", str(base), "--data", str(data), "--weights", "1", "2",
                 "--out", str(tmp_path / "y")]) == 2
    assert "one weight per data set" in capsys.readouterr().err
    assert main(["refit-decision", "--model", str(base), "--data", str(data), "--every", "1", "2", "3",
                 "--out", str(tmp_path / "z")]) == 2
    assert "--every: expected one value or one per data set (1), got 3" in capsys.readouterr().err
    # an output folder below a regular file is refused before any work
    (tmp_path / "afile").write_text("x")
    assert main(["refit-decision", "--model", str(base), "--data", str(data), "--out",
                 str(tmp_path / "afile" / "m")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


def test_stats_cache_and_stride(tmp_path: Path) -> None:
    from mapcomplete.model.decision import StatsCache, map_key

    store = DatasetStore(write_data(tmp_path / "d"))
    every2 = collect_stats(store, "train", stats="map-v1", every=2)
    assert len(every2) == 6 and every2.explored.tolist() == [False, False, True] * 2
    cache = StatsCache(tmp_path / "c.npz")
    t = collect_stats(store, "train", stats="map-v1", cache=cache)
    assert len(cache) == 5  # the two runs' maps are the same five distinct maps
    cache.save()
    again = StatsCache(tmp_path / "c.npz")
    assert len(again) == 5
    np.testing.assert_array_equal(collect_stats(store, "train", stats="map-v1", cache=again).stats, t.stats)
    g = room_grids()[0]
    assert again.has(map_key(g, "map-v1")) and not again.has(map_key(g, "map-v2"))
    assert map_key(g, "map-v1") != map_key(g, "map-v2")
    assert map_key(g, "map-v1") != map_key(OccupancyGrid(g.cells, 0.25), "map-v1")
    with pytest.raises(Exception, match="every: expected an integer >= 1"):
        collect_stats(store, "train", stats="map-v1", every=0)
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ModelError, match="bad.npz: cannot read the statistics cache"):
        StatsCache(tmp_path / "bad.npz")
