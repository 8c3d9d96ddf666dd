"""Labelled data set of partial maps: labels, build, on-disk store, splits, data-set card.

No torch here; the PyTorch ``Dataset`` over a store lives in :mod:`mapcomplete.model.data`.
"""

from mapcomplete.dataset.build import BuildReport, build_dataset, run_seed
from mapcomplete.dataset.info import dataset_info, format_info
from mapcomplete.dataset.labels import LabelRule, SnapshotLabel, label_snapshot
from mapcomplete.dataset.splits import SPLIT_NAMES, split_environments
from mapcomplete.dataset.store import (
    EXPLORED,
    NOT_EXPLORED,
    DatasetStore,
    ManifestRow,
    RunRecord,
    read_manifest,
    read_metadata,
    read_run,
)

__all__ = [
    "BuildReport",
    "build_dataset",
    "run_seed",
    "dataset_info",
    "format_info",
    "LabelRule",
    "SnapshotLabel",
    "label_snapshot",
    "SPLIT_NAMES",
    "split_environments",
    "EXPLORED",
    "NOT_EXPLORED",
    "DatasetStore",
    "ManifestRow",
    "RunRecord",
    "read_manifest",
    "read_metadata",
    "read_run",
]
