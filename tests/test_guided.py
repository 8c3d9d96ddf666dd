"""Saliency-guided exploration: the score function and the simulator's saliency strategy end to end."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from mapcomplete.envs import Environment
from mapcomplete.errors import ConfigError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.model.guided import guided_strategy_kwargs, saliency_score_fn
from mapcomplete.sim.config import LidarConfig, SimConfig
from mapcomplete.sim.explorer import ExplorationSim

F, O, U = int(Cell.FREE), int(Cell.OCCUPIED), int(Cell.UNKNOWN)


class UnknownNet(nn.Module):
    """Hand-built classifier whose not-explored logit grows with the unknown pixels
    (same construction as tests/test_saliency.py: relu(a - 3b) is 0.5 on unknown pixels)."""

    def __init__(self) -> None:
        super().__init__()
        conv1, conv2 = nn.Conv2d(1, 2, 1), nn.Conv2d(2, 1, 1)
        with torch.no_grad():
            conv1.weight.copy_(torch.tensor([2.0, 2.0]).view(2, 1, 1, 1))
            conv1.bias.copy_(torch.tensor([-0.5, -1.5]))
            conv2.weight.copy_(torch.tensor([1.0, -3.0]).view(1, 2, 1, 1))
            conv2.bias.zero_()
        self.backbone = nn.Sequential(conv1, nn.ReLU(), conv2, nn.ReLU(), nn.AvgPool2d(2))
        self.cls_head = nn.Linear(1, 2)
        with torch.no_grad():
            self.cls_head.weight.copy_(torch.tensor([[8.0], [-8.0]]))
            self.cls_head.bias.copy_(torch.tensor([0.0, 0.1]))
        self.eval()

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        return {"logits": self.cls_head(self.backbone(x).mean(dim=(2, 3)))}


def two_room_env() -> Environment:
    """A 7 m x 4 m building at 0.1 m: a corridor with a room on each side (doors), start in the middle."""
    cells = np.full((42, 72), U, np.uint8)
    cells[1:41, 1:71] = O
    cells[2:40, 2:70] = F
    cells[2:40, 24] = O  # wall between the left room and the corridor
    cells[2:40, 47] = O  # wall between the corridor and the right room
    cells[18:24, 24] = F  # doors
    cells[18:24, 47] = F
    grid = OccupancyGrid(cells, 0.1, Pose2D(0.0, 0.0, 0.0))
    return Environment(name="two_rooms", grid=grid, start=Pose2D(3.6, 2.1, 0.0), metadata={})


def _config() -> SimConfig:
    return SimConfig(lidar=LidarConfig(n_beams=90, max_range_m=4.0), max_time_s=900.0)


def _run(strategy: str, kwargs: dict | None, seed: int) -> tuple[ExplorationSim, bool]:
    sim = ExplorationSim(two_room_env(), _config(), strategy=strategy, strategy_kwargs=kwargs)
    sim.reset(seed=seed)
    terminated = truncated = False
    while not (terminated or truncated):
        _, terminated, truncated, _ = sim.step()
    return sim, terminated


def test_score_fn_returns_spread_heat_in_the_grid_frame() -> None:
    env = two_room_env()
    cells = env.grid.cells.copy()
    cells[cells == F] = U
    cells[2:40, 25:47] = F  # only the corridor known: both rooms unknown behind open doors
    grid = env.grid.with_cells(cells)
    raw = saliency_score_fn(UnknownNet(), image_size=64, spread_m=0.0)(grid)
    fn = saliency_score_fn(UnknownNet(), image_size=64, spread_m=0.5)
    spread = fn(grid)
    assert raw.shape == spread.shape == grid.shape and spread.dtype == np.float32
    assert 0.0 <= float(spread.min()) and float(spread.max()) <= 1.0
    # the max filter only widens: every cell is at least its raw heat, and the corridor
    # cells at the doors (free, raw heat 0) now see the rooms' heat 0.5 m away
    assert np.all(spread >= raw - 1e-7)
    assert float(raw[20, 30]) == 0.0 and float(spread[20, 25]) > 0.5
    assert fn.n_calls == 1 and fn.stats()["n_calls"] == 1 and fn.last_p_explored is not None
    with pytest.raises(ConfigError, match="spread_m"):
        saliency_score_fn(UnknownNet(), spread_m=-1.0)
    with pytest.raises(ConfigError, match="target"):
        saliency_score_fn(UnknownNet(), target="x")  # type: ignore[arg-type]


def test_guided_strategy_explores_a_small_environment_end_to_end() -> None:
    kwargs = guided_strategy_kwargs(UnknownNet(), query_every_s=5.0, image_size=64)
    sim, terminated = _run("saliency", kwargs, seed=3)
    assert terminated and sim.area_fraction > 0.95
    assert kwargs["score_fn"].n_calls >= 2  # queried again as the simulated time passed
    assert sim.strategy.n_queries == kwargs["score_fn"].n_calls
    # same seed, same run
    again, _ = _run("saliency", guided_strategy_kwargs(UnknownNet(), query_every_s=5.0, image_size=64), seed=3)
    assert again.distance_m == pytest.approx(sim.distance_m) and again.time_s == pytest.approx(sim.time_s)
    nearest, t_nearest = _run("nearest", None, seed=3)
    assert t_nearest and nearest.area_fraction > 0.95
