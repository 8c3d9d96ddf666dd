"""Splits by environment: counts, determinism, disjointness."""

from __future__ import annotations

import pytest

from mapcomplete.dataset.splits import SPLIT_NAMES, split_counts, split_environments
from mapcomplete.errors import DatasetError


@pytest.mark.parametrize(
    ("n", "expected"),
    [
        (1, (1, 0, 0)),
        (2, (1, 0, 1)),
        (3, (1, 1, 1)),
        (4, (2, 1, 1)),
        (7, (5, 1, 1)),
        (10, (7, 2, 1)),  # 7 + 1.5 + 1.5: the spare environment goes to val (first tie)
        (20, (14, 3, 3)),
        (100, (70, 15, 15)),
    ],
)
def test_split_counts(n: int, expected: tuple[int, int, int]) -> None:
    assert split_counts(n) == expected


def test_split_counts_other_fractions() -> None:
    assert split_counts(10, (0.8, 0.0, 0.2)) == (8, 0, 2)
    assert split_counts(3, (0.9, 0.05, 0.05)) == (1, 1, 1)  # every positive split non-empty


def test_splits_are_disjoint_deterministic_and_complete() -> None:
    names = [f"env_{i:03d}" for i in range(23)]
    a = split_environments(names, seed=3)
    assert sorted(a) == names  # every environment in exactly one split (dict keys are unique)
    groups = {s: {n for n, v in a.items() if v == s} for s in SPLIT_NAMES}
    assert groups["train"].isdisjoint(groups["val"])
    assert groups["train"].isdisjoint(groups["test"])
    assert groups["val"].isdisjoint(groups["test"])
    assert [len(groups[s]) for s in SPLIT_NAMES] == list(split_counts(23))
    assert split_environments(list(reversed(names)), seed=3) == a  # order of input does not matter
    assert split_environments(names, seed=3) == a
    assert split_environments(names, seed=4) != a


@pytest.mark.parametrize("n", [3, 4, 5, 6])
def test_every_split_non_empty_from_three_envs(n: int) -> None:
    for seed in range(5):
        got = split_environments([f"e{i}" for i in range(n)], seed=seed)
        assert set(got.values()) == set(SPLIT_NAMES)


@pytest.mark.parametrize(
    ("fractions", "match"),
    [((0.5, 0.5), "three"), ((0.7, 0.2, 0.2), "sum to 1"), ((0.0, 0.5, 0.5), "train"), ((1.2, -0.1, -0.1), ">= 0")],
)
def test_bad_fractions(fractions: tuple[float, ...], match: str) -> None:
    with pytest.raises(DatasetError, match=match):
        split_environments(["a", "b", "c"], fractions=fractions)


def test_bad_names_and_seed() -> None:
    with pytest.raises(DatasetError, match="no environment"):
        split_environments([])
    with pytest.raises(DatasetError, match="duplicate"):
        split_environments(["a", "a", "b"])
    with pytest.raises(DatasetError, match="seed"):
        split_environments(["a"], seed=-1)
