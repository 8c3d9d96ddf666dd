"""The PyTorch loader: shapes, value set, classes, augmentation only on the training split."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from mapcomplete.dataset.store import DatasetStore
from mapcomplete.errors import ConfigError, DatasetError, GridError
from mapcomplete.grid.image import map_to_model_image
from mapcomplete.grid.stats import MAP_STATS_NAMES, map_stats_vector
from mapcomplete.model.data import MapImageDataset, augment_image, flip_rotate, zoom_out
from test_model_store import make_tiny_store

H = 0.5


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> DatasetStore:
    return make_tiny_store(tmp_path_factory.mktemp("data"), envs=6, runs_per_env=1)


def test_items_are_model_images_with_class_and_area(store: DatasetStore) -> None:
    ds = MapImageDataset(store, "val", image_size=32, augment=False, seed=0)
    rows = store.rows("val")
    assert len(ds) == len(rows) == 5
    for i, row in enumerate(rows):
        x, stats, label, area = ds[i]
        assert x.shape == (1, 32, 32) and x.dtype == torch.float32
        assert stats.shape == (0,)  # an image-only data set has no side input
        assert set(torch.unique(x).tolist()) <= {0.0, 0.5, 1.0}
        expected, _ = map_to_model_image(store.load_grid(row), size=32)
        np.testing.assert_array_equal(x[0].numpy(), expected)
        assert label == (1 if row.explored else 0)
        assert area == pytest.approx(row.area_fraction)
    assert ds.classes.tolist() == [0, 0, 0, 1, 1]


def test_map_statistics_side_input_is_the_grids_and_survives_augmentation(store: DatasetStore) -> None:
    ds = MapImageDataset(store, "train", image_size=32, augment=True, seed=3, stats="map-v1")
    rows = store.rows("train")
    for i in (0, len(rows) - 1):
        _, stats, _, _ = ds[i]
        expected = map_stats_vector(store.load_grid(rows[i]))
        assert stats.dtype == torch.float32 and stats.shape == (len(MAP_STATS_NAMES),)
        np.testing.assert_array_equal(stats.numpy(), expected)
        ds.set_epoch(4)  # another augmented view of the same map: the same metric statistics
        np.testing.assert_array_equal(ds[i][1].numpy(), expected)
    with pytest.raises(ConfigError, match="stats: expected one of none, map-v1"):
        MapImageDataset(store, "train", image_size=32, augment=False, seed=0, stats="map-v9")


def test_three_channels_replicate_the_image(store: DatasetStore) -> None:
    ds = MapImageDataset(store, "test", image_size=24, augment=False, seed=0, in_chans=3, cache=False)
    x, _, _, _ = ds[2]
    assert x.shape == (3, 24, 24)
    assert torch.equal(x[0], x[1]) and torch.equal(x[1], x[2])


def test_no_augmentation_without_augment_in_any_epoch(store: DatasetStore) -> None:
    ds = MapImageDataset(store, "val", image_size=32, augment=False, seed=0)
    first = ds[1][0].clone()
    for epoch in (1, 5):
        ds.set_epoch(epoch)
        assert torch.equal(ds[1][0], first)


def test_training_augmentation_is_deterministic_and_keeps_values(store: DatasetStore) -> None:
    a = MapImageDataset(store, "train", image_size=32, augment=True, seed=4)
    b = MapImageDataset(store, "train", image_size=32, augment=True, seed=4)
    plain = MapImageDataset(store, "train", image_size=32, augment=False, seed=4)
    changed = 0
    for epoch in range(3):
        a.set_epoch(epoch)
        b.set_epoch(epoch)
        for i in range(len(a)):
            xa = a[i][0]
            assert torch.equal(xa, b[i][0])
            assert set(torch.unique(xa).tolist()) <= {0.0, 0.5, 1.0}
            changed += int(not torch.equal(xa, plain[i][0]))
    assert changed > len(a)  # most draws change the image
    a.set_epoch(0)
    x0 = a[0][0].clone()
    a.set_epoch(1)
    assert not torch.equal(a[0][0], x0) or not torch.equal(a[1][0], b[1][0])


def test_flip_rotate_literal() -> None:
    img = np.array([[0, 1], [H, 1]], np.float32)
    np.testing.assert_array_equal(flip_rotate(img, flip_rows=True, flip_cols=False, k90=0), [[H, 1], [0, 1]])
    np.testing.assert_array_equal(flip_rotate(img, flip_rows=False, flip_cols=True, k90=0), [[1, 0], [1, H]])
    # np.rot90: a quarter turn counter-clockwise
    np.testing.assert_array_equal(flip_rotate(img, flip_rows=False, flip_cols=False, k90=1), [[1, 1], [0, H]])


def test_zoom_out_shrinks_into_unknown_padding() -> None:
    img = np.ones((4, 4), np.float32)
    img[0, 0] = 0.0  # one obstacle pixel: it wins its 2 x 2 block
    np.testing.assert_array_equal(zoom_out(img, 2.0), np.array([
        [H, H, H, H],
        [H, 0, 1, H],
        [H, 1, 1, H],
        [H, H, H, H],
    ], np.float32))
    np.testing.assert_array_equal(zoom_out(img, 1.0), img)
    with pytest.raises(GridError):
        zoom_out(img, 0.5)


def test_augment_image_zoom_range() -> None:
    img = np.ones((40, 40), np.float32)
    rng = np.random.default_rng(0)
    for _ in range(10):
        out = augment_image(img, rng, zoom_range=(1.3, 1.3))
        known = int((out != H).sum())
        assert known == round(40 / 1.3) ** 2  # 31 x 31 pixels stay known


def test_empty_split_is_an_error(store: DatasetStore) -> None:
    with pytest.raises(DatasetError, match="splits present: test, train, val"):
        MapImageDataset(store, "holdout", image_size=32, augment=False, seed=0)


def test_max_maps_is_a_deterministic_subset(store: DatasetStore, tmp_path: Path) -> None:
    a = MapImageDataset(store, "train", image_size=16, augment=False, seed=1, max_maps=7)
    b = MapImageDataset(store, "train", image_size=16, augment=False, seed=1, max_maps=7)
    assert len(a) == 7 and a.rows == b.rows


def test_rotate_image_refits_and_keeps_values() -> None:
    from mapcomplete.model.data import rotate_image

    cells = np.ones((30, 60), np.uint8)  # a free 30 x 60 room with a wall on one long side
    cells[0, :] = 2
    img, _ = map_to_model_image(cells, size=32)
    out = rotate_image(img, np.pi / 2)
    assert out.shape == (32, 32) and set(np.unique(out)) <= {0.0, H, 1.0}
    # a quarter turn of a centred image is the quarter turn itself
    np.testing.assert_array_equal(out, np.rot90(img, -1))
    tilted = rotate_image(img, 0.5)
    assert set(np.unique(tilted)) == {0.0, H, 1.0}
    # re-fitted: the known pixels touch the border again (nothing was cut off, nothing shrank away)
    known = tilted != H
    rows, cols = np.flatnonzero(known.any(axis=1)), np.flatnonzero(known.any(axis=0))
    assert max(rows[-1] - rows[0], cols[-1] - cols[0]) + 1 >= 31
    with pytest.raises(GridError):
        rotate_image(np.zeros((4, 5), np.float32), 0.3)


def test_rotate_prob_zero_keeps_the_old_augmentation_stream() -> None:
    img, _ = map_to_model_image(np.eye(12, dtype=np.uint8) + 1, size=16)
    a = augment_image(img, np.random.default_rng(3))
    b = augment_image(img, np.random.default_rng(3), rotate_prob=0.0)
    np.testing.assert_array_equal(a, b)
    turned = [augment_image(img, np.random.default_rng(s), rotate_prob=1.0, zoom_range=(1.0, 1.0))
              for s in range(8)]
    plain = [augment_image(img, np.random.default_rng(s), zoom_range=(1.0, 1.0)) for s in range(8)]
    assert any(not np.array_equal(t, p) for t, p in zip(turned, plain))
    for t in turned:
        assert set(np.unique(t)) <= {0.0, H, 1.0}
    with pytest.raises(Exception, match="rotate_prob"):
        augment_image(img, np.random.default_rng(0), rotate_prob=1.5)
