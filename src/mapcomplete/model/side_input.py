"""The metric side input of a completeness network: which inputs exist, where the decision comes
from, and the embedding of the statistics (``ModelConfig.stats`` / ``ModelConfig.decision``).

The statistics themselves are :mod:`mapcomplete.grid.stats` (numpy, no torch); this module is the
torch side: ``log1p``, batch normalisation and a linear + ReLU embedding of ``STATS_EMBED`` values.
"""

from __future__ import annotations

import torch
from torch import nn

from mapcomplete.errors import ConfigError
from mapcomplete.grid.stats import STATS_INPUTS

__all__ = ["STATS_INPUTS", "DECISIONS", "STATS_EMBED", "check_decision", "stats_size", "StatsEmbedding"]

# STATS_INPUTS (grid.stats): the metric side inputs a network can take (``ModelConfig.stats``).
#: Where a network's p_explored comes from (``ModelConfig.decision``).
DECISIONS: tuple[str, ...] = ("joint", "stats")
#: Width of the learned embedding of the side input.
STATS_EMBED = 32


def check_decision(decision: str, *, stats: str, task: str) -> None:
    """ConfigError unless ``decision`` (:data:`DECISIONS`) fits the side input and the task."""
    if decision not in DECISIONS:
        raise ConfigError(f"decision: expected one of {', '.join(DECISIONS)}, got {str(decision)[:40]!r}")
    if decision == "stats" and (stats_size(stats) == 0 or task == "regressor"):
        raise ConfigError("decision 'stats' needs a classifier and a side input (stats: map-v1, map-v2 or map-v3)")


def stats_size(stats: str) -> int:
    """Number of values of the side input ``stats`` (0 for ``"none"``)."""
    if stats not in STATS_INPUTS:
        raise ConfigError(f"stats: expected one of {', '.join(STATS_INPUTS)}, got {str(stats)[:40]!r}")
    return STATS_INPUTS[stats]


class StatsEmbedding(nn.Module):
    """``stats [B, K] -> [B, STATS_EMBED]``: log1p (the values span 0 to thousands of m²),
    batch normalisation, a linear layer and a ReLU."""

    def __init__(self, n_stats: int) -> None:
        super().__init__()
        self.norm = nn.BatchNorm1d(n_stats)
        self.linear = nn.Linear(n_stats, STATS_EMBED)

    def normalised(self, stats: torch.Tensor) -> torch.Tensor:
        """``log1p`` and batch normalisation, ``[B, K]``."""
        out: torch.Tensor = self.norm(torch.log1p(stats.clamp(min=0.0)))
        return out

    def forward(self, stats: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = torch.relu(self.linear(self.normalised(stats)))
        return out
