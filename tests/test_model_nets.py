"""Network registry, heads, freezing and local pretrained weights."""

from __future__ import annotations

from pathlib import Path

import pytest
import timm
import torch

from mapcomplete.errors import ConfigError, ModelError, RegistryError
from mapcomplete.model.nets import MODELS, CompletenessNet, create_model

SIZE = 64


@pytest.mark.parametrize("name", MODELS.names())
def test_forward_backward_of_every_registered_model(name: str) -> None:
    torch.manual_seed(0)
    net = create_model(name, task="two-head", image_size=SIZE, freeze_blocks=1)
    net.train()
    x = torch.randint(0, 3, (2, 1, SIZE, SIZE)).float() * 0.5
    out = net(x)
    assert out["logits"].shape == (2, 2)
    assert out["area"].shape == (2,)
    assert (out["area"] >= 0).all()
    feats = net.backbone(x * 2 - 1)
    assert feats.ndim == 4 and feats.shape[:2] == (2, net.backbone.out_channels)
    loss = torch.nn.functional.cross_entropy(out["logits"], torch.tensor([0, 1])) + \
        torch.nn.functional.mse_loss(out["area"], torch.tensor([0.3, 0.9]))
    loss.backward()
    frozen = [n for n, p in net.named_parameters() if not p.requires_grad]
    trainable = [(n, p) for n, p in net.named_parameters() if p.requires_grad]
    assert frozen, "freeze_blocks=1 must freeze the stem and the first block"
    for n, p in net.named_parameters():
        if p.requires_grad:
            assert p.grad is not None and torch.isfinite(p.grad).all(), n
        else:
            assert p.grad is None, n
    assert any(float(p.grad.abs().sum()) > 0 for _, p in trainable)


def test_heads_per_task() -> None:
    x = torch.full((3, 1, 32, 32), 0.5)
    c = create_model("tiny", task="classifier", image_size=32)
    r = create_model("tiny", task="regressor", image_size=32)
    assert set(c(x)) == {"logits"} and c.reg_head is None and c.cls_head is not None
    assert set(r(x)) == {"area"} and r.cls_head is None and r.reg_head is not None
    assert r(x)["area"].shape == (3,)


def test_frozen_batch_norm_stays_in_eval_mode() -> None:
    net = create_model("tiny", task="two-head", image_size=32, freeze_blocks=2)
    net.train()
    assert not net.backbone.stem[1].training  # frozen stem BN
    assert not net.backbone.blocks[1][1].training  # frozen block 2 BN
    assert net.backbone.blocks[2][1].training  # trainable block BN
    x = torch.rand(4, 1, 32, 32)
    before = net.backbone.stem[1].running_mean.clone()
    net(x)
    torch.testing.assert_close(net.backbone.stem[1].running_mean, before)


def test_three_channel_net_takes_a_one_channel_image() -> None:
    net = create_model("tiny", task="two-head", image_size=32, in_chans=3).eval()
    x = torch.rand(2, 1, 32, 32)
    torch.testing.assert_close(net(x)["logits"], net(x.expand(-1, 3, -1, -1))["logits"])


def test_bad_arguments_name_the_problem() -> None:
    with pytest.raises(RegistryError, match="valid names: efficientnet_b0, efficientnet_b1"):
        create_model("vgg_nope", task="two-head", image_size=64)
    with pytest.raises(ConfigError, match="task"):
        create_model("tiny", task="segmenter", image_size=64)
    with pytest.raises(ConfigError, match="image_size"):
        create_model("tiny", task="two-head", image_size=8)
    with pytest.raises(ConfigError, match="freeze_blocks: expected 0..4"):
        create_model("tiny", task="two-head", image_size=64, freeze_blocks=9)
    with pytest.raises(ConfigError, match="in_chans"):
        create_model("tiny", task="two-head", image_size=64, in_chans=2)


def _imagenet_checkpoint(tmp_path: Path, name: str) -> tuple[Path, dict[str, torch.Tensor]]:
    torch.manual_seed(1)
    ref = timm.create_model(name, pretrained=False, in_chans=3)  # with its 1000-class classifier
    path = tmp_path / f"{name}.pth"
    state = ref.state_dict()
    torch.save(state, path)
    return path, state


def test_pretrained_weights_from_a_local_file_sum_the_rgb_stem(tmp_path: Path) -> None:
    path, state = _imagenet_checkpoint(tmp_path, "mobilenetv3_small_050")
    net = create_model("mobilenetv3_small_050", task="two-head", image_size=SIZE, pretrained_path=path)
    body = net.backbone.body
    torch.testing.assert_close(body.conv_stem.weight, state["conv_stem.weight"].sum(1, keepdim=True))
    torch.testing.assert_close(body.blocks[2][0].conv_pw.weight, state["blocks.2.0.conv_pw.weight"])
    rgb = create_model("mobilenetv3_small_050", task="classifier", image_size=SIZE, in_chans=3,
                       pretrained_path=path)
    torch.testing.assert_close(rgb.backbone.body.conv_stem.weight, state["conv_stem.weight"])


def test_pretrained_weights_wrapped_in_a_state_dict_key(tmp_path: Path) -> None:
    _, state = _imagenet_checkpoint(tmp_path, "resnet10t")
    path = tmp_path / "wrapped.pt"
    torch.save({"state_dict": {f"module.{k}": v for k, v in state.items()}}, path)
    net = create_model("resnet10t", task="regressor", image_size=SIZE, pretrained_path=path)
    torch.testing.assert_close(net.backbone.body.layer3[0].conv1.weight, state["layer3.0.conv1.weight"])


def test_pretrained_weights_that_do_not_fit_are_refused(tmp_path: Path) -> None:
    path, _ = _imagenet_checkpoint(tmp_path, "resnet10t")
    with pytest.raises(ModelError, match="does not fit the backbone"):
        create_model("mobilenetv3_small_050", task="two-head", image_size=SIZE, pretrained_path=path)
    with pytest.raises(ModelError, match="not found"):
        create_model("tiny", task="two-head", image_size=SIZE, pretrained_path=tmp_path / "none.pth")
    junk = tmp_path / "junk.pth"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(ModelError, match="cannot read"):
        create_model("tiny", task="two-head", image_size=SIZE, pretrained_path=junk)


def test_created_model_is_a_completeness_net() -> None:
    net = create_model("tiny", task="two-head", image_size=48)
    assert isinstance(net, CompletenessNet)
    assert net.image_size == 48 and net.task == "two-head"
    assert net.config.to_dict()["name"] == "tiny"
