"""Shared test fixtures."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

# Keep torch / BLAS from fighting over the two CPU cores when tests run in parallel.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def tiny_model_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A model directory with an untrained ``tiny`` two-head network (32 px, torch seed 0)."""
    torch = pytest.importorskip("torch")
    from mapcomplete.model.checkpoint import save_checkpoint
    from mapcomplete.model.nets import create_model

    torch.manual_seed(0)
    d = tmp_path_factory.mktemp("tiny_model")
    save_checkpoint(d / "model.pt", create_model("tiny", task="two-head", image_size=32))
    return d


@pytest.fixture(scope="session")
def tiny_estimator(tiny_model_dir: Path) -> Any:
    """:class:`CompletenessEstimator` of :func:`tiny_model_dir` at θ 0.5 that judges maps of any
    size (the tests' rooms are a few m², below a robot's first scan)."""
    from mapcomplete.model.infer import CompletenessEstimator

    return CompletenessEstimator.load(tiny_model_dir, threshold=0.5, min_known_m2=0.0)
