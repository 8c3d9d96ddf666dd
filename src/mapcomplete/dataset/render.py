"""Example maps of a data set, both classes, with their labels (a PNG for the data-set card)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mapcomplete._validation import check_int_at_least
from mapcomplete.dataset.store import EXPLORED, NOT_EXPLORED, DatasetStore, ManifestRow
from mapcomplete.errors import DatasetError
from mapcomplete.grid import MODEL_VALUE, Cell

__all__ = ["pick_samples", "render_samples"]


def pick_samples(store: DatasetStore, *, per_class: int, seed: int = 0) -> dict[str, list[ManifestRow]]:
    """Up to ``per_class`` manifest rows of each class, chosen at random (deterministic from ``seed``)."""
    k = check_int_at_least("per_class", per_class, 1, exc=DatasetError)
    rng = np.random.default_rng(seed)
    out: dict[str, list[ManifestRow]] = {}
    for label in (EXPLORED, NOT_EXPLORED):
        rows = [r for r in store.rows() if r.label == label]
        idx = np.sort(rng.choice(len(rows), size=min(k, len(rows)), replace=False)) if rows else []
        out[label] = [rows[int(i)] for i in idx]
    return out


def render_samples(
    data_dir: str | os.PathLike[str] | DatasetStore,
    out_png: str | os.PathLike[str],
    *,
    per_class: int = 4,
    seed: int = 0,
    dpi: int = 110,
) -> Path:
    """Write a PNG with ``per_class`` example maps of each class (one row per class)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from mapcomplete._io import atomic_open

    store = data_dir if isinstance(data_dir, DatasetStore) else DatasetStore(data_dir)
    samples = pick_samples(store, per_class=per_class, seed=seed)
    lut = np.zeros(len(Cell), np.float32)
    for state, value in MODEL_VALUE.items():
        lut[int(state)] = value
    fig, axes = plt.subplots(2, per_class, figsize=(3.0 * per_class, 6.4), squeeze=False)
    for row, label in enumerate((EXPLORED, NOT_EXPLORED)):
        picked = samples[label]
        for col in range(per_class):
            ax = axes[row][col]
            ax.set_xticks([])
            ax.set_yticks([])
            if col >= len(picked):
                ax.text(0.5, 0.5, f"no {label} map" if col == 0 else "", ha="center", va="center",
                        transform=ax.transAxes)
                ax.set_frame_on(False)
                continue
            r = picked[col]
            grid = store.load_grid(r)
            # rows grow along +y (ROS), so draw row 0 at the bottom.
            ax.imshow(lut[grid.cells], cmap="gray", vmin=0.0, vmax=1.0, origin="lower", interpolation="nearest")
            ax.set_title(
                f"{label}\n{r.env} run {r.run} t={r.t_s / 60:.1f} min\n"
                f"A_t={r.area_fraction:.3f} cluster={r.largest_cluster_m2:.2f} m²",
                fontsize=8,
                color="tab:green" if r.explored else "tab:red",
            )
    fig.suptitle(f"{store.path.name}: examples (white free, grey unknown, black obstacle)", fontsize=10)
    fig.tight_layout()
    target = Path(out_png)
    try:
        with atomic_open(target, "wb") as fh:
            fig.savefig(fh, format="png", dpi=dpi)
    except OSError as exc:
        raise DatasetError(f"{target}: cannot write the samples image: {exc}") from None
    finally:
        plt.close(fig)
    return target
