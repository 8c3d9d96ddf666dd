"""Training: loss goes down, output files, resume, determinism, config checks, CLI."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import torch
import yaml

from mapcomplete.cli.main import main
from mapcomplete.errors import ConfigError, ModelError, RegistryError
from mapcomplete.model.checkpoint import load_checkpoint, read_checkpoint
from mapcomplete.model.train import TrainConfig, load_config, train
from test_model_store import make_tiny_store

FAST = dict(model="tiny", image_size=32, batch_size=8, lr=3e-3, num_threads=1, patience=0)


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("data")
    make_tiny_store(root, envs=6, runs_per_env=2)
    return root


def test_training_lowers_the_loss_and_writes_the_model_dir(data: Path, tmp_path: Path) -> None:
    cfg = TrainConfig(**FAST, epochs=4, augment=False)
    res = train(cfg, data_dir=data, out_dir=tmp_path / "m", progress=False)
    losses = [r["train_loss"] for r in res.history]
    assert len(losses) == 4
    assert losses[-1] < 0.8 * losses[0]
    out = tmp_path / "m"
    for name in ("best.pt", "last.pt", "model.pt", "metrics.csv", "metrics.json", "config.yaml", "metadata.json"):
        assert (out / name).is_file(), name
    with (out / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["epoch"]) for r in rows] == [1, 2, 3, 4]
    assert float(rows[-1]["train_loss"]) == pytest.approx(losses[-1])
    assert load_config(out / "config.yaml") == cfg
    assert json.loads((out / "metadata.json").read_text())["generator"] == "tests/test_model_store.py"
    summary = json.loads((out / "metrics.json").read_text())
    assert summary["best_epoch"] == res.best_epoch and summary["seed"] == 0
    assert summary["test"]["n"] == 10.0  # one test environment, 2 runs x 5 snapshots
    net, obj = load_checkpoint(out / "model.pt")
    assert net.config.task == "two-head" and obj["epoch"] == res.best_epoch
    best = min(r["val_loss"] for r in res.history)
    assert res.best_metric == pytest.approx(best)


def test_resume_continues_from_the_saved_epoch_and_matches_an_uninterrupted_run(data: Path, tmp_path: Path) -> None:
    cfg = TrainConfig(**FAST, epochs=2, seed=3)
    full = train(cfg, data_dir=data, out_dir=tmp_path / "full", progress=False)
    part = train(cfg.replace(epochs=1), data_dir=data, out_dir=tmp_path / "part", progress=False)
    assert read_checkpoint(tmp_path / "part" / "last.pt")["epoch"] == 1
    resumed = train(cfg, data_dir=data, out_dir=tmp_path / "part", resume=True, progress=False)
    assert resumed.epochs_run == 2
    assert resumed.history[0] == part.history[0]  # epoch 1 kept, not retrained
    assert [r["train_loss"] for r in resumed.history] == pytest.approx([r["train_loss"] for r in full.history])
    a = read_checkpoint(tmp_path / "full" / "last.pt")["state_dict"]
    b = read_checkpoint(tmp_path / "part" / "last.pt")["state_dict"]
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=1e-6, msg=k)


def test_existing_run_needs_resume_and_the_same_config(data: Path, tmp_path: Path) -> None:
    cfg = TrainConfig(**FAST, epochs=1)
    train(cfg, data_dir=data, out_dir=tmp_path / "m", progress=False)
    with pytest.raises(ModelError, match="--resume"):
        train(cfg, data_dir=data, out_dir=tmp_path / "m", progress=False)
    with pytest.raises(ConfigError, match="changed keys: \\['lr'\\]"):
        train(cfg.replace(lr=1e-2), data_dir=data, out_dir=tmp_path / "m", resume=True, progress=False)


def test_separate_classifier_and_regressor_runs(data: Path, tmp_path: Path) -> None:
    c = train(TrainConfig(**FAST, epochs=1, task="classifier", monitor="val_accuracy"), data_dir=data,
              out_dir=tmp_path / "m" / "classifier", progress=False)
    r = train(TrainConfig(**FAST, epochs=1, task="regressor", monitor="val_area_mae"), data_dir=data,
              out_dir=tmp_path / "m" / "regressor", progress=False)
    assr = c.val_metrics
    assert 0.0 <= assr["accuracy"] <= 1.0 and assr["area_mae"] != assr["area_mae"]  # NaN: no regressor
    assert r.val_metrics["area_mae"] >= 0.0 and r.val_metrics["accuracy"] != r.val_metrics["accuracy"]


def test_training_with_the_metric_side_input_exports_and_predicts(data: Path, tmp_path: Path) -> None:
    from mapcomplete.dataset.store import DatasetStore
    from mapcomplete.model.export import export_onnx
    from mapcomplete.model.infer import CompletenessEstimator

    cfg = TrainConfig(**FAST, epochs=2, stats="map-v1")
    res = train(cfg, data_dir=data, out_dir=tmp_path / "s", progress=False)
    assert len(res.history) == 2 and all(r["train_loss"] == r["train_loss"] for r in res.history)  # finite
    net, _ = load_checkpoint(tmp_path / "s" / "model.pt")
    assert net.config.stats == "map-v1" and net.n_stats == 18
    export_onnx(tmp_path / "s", tmp_path / "s" / "model.onnx")
    grids = [DatasetStore(data).load_grid(r) for r in DatasetStore(data).rows("test")[:4]]
    onnx_p = [p.p_explored for p in CompletenessEstimator.load(tmp_path / "s", calibration=False).predict_many(grids)]
    torch_p = [p.p_explored for p in CompletenessEstimator.load(tmp_path / "s" / "model.pt", backend="torch",
                                                                 calibration=False).predict_many(grids)]
    assert max(abs(a - b) for a, b in zip(onnx_p, torch_p)) < 1e-4
    with pytest.raises(ConfigError, match="stats: expected one of none, map-v1"):
        TrainConfig(**FAST, stats="frontiers")


def test_config_errors() -> None:
    with pytest.raises(ConfigError, match="unknown keys \\['learning_rate'\\]"):
        TrainConfig.from_dict({"learning_rate": 0.1})
    with pytest.raises(ConfigError, match="monitor"):
        TrainConfig(monitor="val_f1")
    with pytest.raises(ConfigError, match="needs a classifier"):
        TrainConfig(task="regressor", monitor="val_accuracy")
    with pytest.raises(ConfigError, match="batch_size"):
        TrainConfig(batch_size=0)
    with pytest.raises(RegistryError, match="valid names"):
        TrainConfig(model="alexnet")


def test_shipped_configs_parse() -> None:
    root = Path(__file__).resolve().parent.parent / "configs"
    ref = load_config(root / "reference.yaml")
    assert (ref.model, ref.image_size, ref.lr, ref.batch_size, ref.epochs) == ("efficientnet_b1", 500, 1e-4, 8, 24)
    assert ref.augment and ref.freeze_blocks > 0 and ref.patience > 0
    default = load_config(root / "default.yaml")
    assert default.task == "two-head"
    experiments = sorted((root / "experiments").glob("*.yaml"))
    assert experiments, "the candidate configs of the default-model comparison are missing"
    for path in experiments:
        load_config(path)  # every documented candidate still parses


def test_idealised_sim_config_parses() -> None:
    from mapcomplete.sim import SimConfig

    root = Path(__file__).resolve().parent.parent / "configs"
    data = yaml.safe_load((root / "sim-idealised.yaml").read_text())
    assert SimConfig.from_dict(data).frontiers.attempt_unreachable is False


def test_cli_train(data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({**FAST, "epochs": 3}))
    rc = main(["train", "--config", str(cfg), "--data", str(data), "--out", str(tmp_path / "m"),
               "--epochs", "1", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["epochs_run"] == 1 and Path(out["model"]).is_file()
    assert main(["train", "--config", str(tmp_path / "none.yaml"), "--data", str(data),
                 "--out", str(tmp_path / "x")]) == 2
    assert "error:" in capsys.readouterr().err


def test_explored_weight_weighs_the_explored_class() -> None:
    import math

    import torch

    from mapcomplete.model.train import compute_loss

    logits = torch.tensor([[0.0, 0.0], [2.0, 0.0]])  # two maps, both with p_explored < 0.5
    labels = torch.tensor([1, 0])  # first explored, second not-explored
    areas = torch.zeros(2)
    plain = compute_loss({"logits": logits}, labels, areas)
    weighted = compute_loss({"logits": logits}, labels, areas, explored_weight=3.0)
    ce0 = math.log(2.0)  # -log softmax([0, 0])[1]
    ce1 = math.log(1.0 + math.exp(-2.0))  # -log softmax([2, 0])[0]
    assert float(plain) == pytest.approx((ce0 + ce1) / 2)
    # torch's weighted mean: sum(w_i * ce_i) / sum(w_i)
    assert float(weighted) == pytest.approx((3.0 * ce0 + ce1) / 4.0)


def test_cosine_schedule_written_out(data: Path, tmp_path: Path) -> None:
    from mapcomplete.model.train import epoch_lr

    cfg = TrainConfig(**{**FAST, "lr": 1e-3}, epochs=5, lr_schedule="cosine", lr_min_fraction=0.0)
    got = [epoch_lr(cfg, e) for e in range(5)]
    assert got == pytest.approx([1e-3, 8.5355339e-4, 5e-4, 1.4644661e-4, 0.0], abs=1e-10)
    assert epoch_lr(cfg.replace(lr_schedule="constant"), 3) == 1e-3
    res = train(cfg.replace(epochs=3, lr_min_fraction=0.1), data_dir=data, out_dir=tmp_path / "m", progress=False)
    assert [r["lr"] for r in res.history] == pytest.approx([1e-3, 5.5e-4, 1e-4])
    with pytest.raises(ConfigError, match="constant, cosine"):
        TrainConfig(**FAST, lr_schedule="step")
    with pytest.raises(ConfigError, match="lr_min_fraction"):
        TrainConfig(**FAST, lr_min_fraction=2.0)
