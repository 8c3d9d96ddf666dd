"""Train/validation/test splits by environment, deterministic from a seed.

Every snapshot of an environment lies in the same split, so no environment is
seen both in training and in evaluation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mapcomplete._validation import check_int_at_least
from mapcomplete.errors import DatasetError

__all__ = ["SPLIT_NAMES", "DEFAULT_SPLIT_FRACTIONS", "split_counts", "split_environments"]

SPLIT_NAMES: tuple[str, str, str] = ("train", "val", "test")
DEFAULT_SPLIT_FRACTIONS: tuple[float, float, float] = (0.7, 0.15, 0.15)
_SPLIT_STREAM = 0x5B1  # keeps the split's random stream apart from the runs' streams


def _check_fractions(fractions: Sequence[float]) -> tuple[float, float, float]:
    try:
        vals = tuple(float(f) for f in fractions)
    except (TypeError, ValueError):
        raise DatasetError(f"split_fractions: expected three numbers, got {fractions!r}") from None
    if len(vals) != 3 or any(not math.isfinite(v) or v < 0 for v in vals):
        raise DatasetError(f"split_fractions: expected three numbers >= 0 (train, val, test), got {fractions!r}")
    total = sum(vals)
    if not math.isclose(total, 1.0, abs_tol=1e-6):
        raise DatasetError(f"split_fractions: must sum to 1, got {fractions!r} (sum {total:g})")
    if vals[0] <= 0:
        raise DatasetError(f"split_fractions: the train fraction must be > 0, got {fractions!r}")
    return (vals[0], vals[1], vals[2])


def split_counts(n_envs: int, fractions: Sequence[float] = DEFAULT_SPLIT_FRACTIONS) -> tuple[int, int, int]:
    """Environments per split: largest-remainder rounding of ``fractions × n_envs``.

    Every split with a positive fraction gets at least one environment when there are
    enough environments (>= the number of such splits); train is filled first otherwise.
    """
    fr = _check_fractions(fractions)
    if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
        raise DatasetError(f"n_envs: expected an integer >= 1, got {n_envs!r}")
    n = int(n_envs)
    quotas = [f * n for f in fr]
    counts = [math.floor(q) for q in quotas]
    order = sorted(range(3), key=lambda i: (-(quotas[i] - counts[i]), i))
    for i in order[: n - sum(counts)]:
        counts[i] += 1
    wanted = [i for i in range(3) if fr[i] > 0]
    if n >= len(wanted):
        for i in wanted:
            if counts[i] == 0:
                donor = max(range(3), key=lambda j: (counts[j], -j))
                counts[donor] -= 1
                counts[i] += 1
    else:  # fewer environments than splits: train, then test, then val
        counts = [0, 0, 0]
        for i in [0, 2, 1][:n]:
            counts[i] = 1
    return (counts[0], counts[1], counts[2])


def split_environments(
    env_names: Sequence[str],
    *,
    fractions: Sequence[float] = DEFAULT_SPLIT_FRACTIONS,
    seed: int = 0,
) -> dict[str, str]:
    """Map every environment name to ``"train"``, ``"val"`` or ``"test"``.

    The result depends only on the set of names, ``fractions`` and ``seed`` (not on the
    order of ``env_names``).
    """
    names = sorted(str(n) for n in env_names)
    if not names:
        raise DatasetError("env_names: no environment to split")
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise DatasetError(f"env_names: duplicate environment names {dup}")
    seed = check_int_at_least("seed", seed, 0, exc=DatasetError)
    counts = split_counts(len(names), fractions)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), _SPLIT_STREAM]))
    perm = rng.permutation(len(names))
    out: dict[str, str] = {}
    pos = 0
    for split, k in zip(SPLIT_NAMES, counts):
        for idx in perm[pos : pos + k]:
            out[names[int(idx)]] = split
        pos += k
    return {n: out[n] for n in names}
