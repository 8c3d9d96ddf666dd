"""CriterionObserver on the real simulator: a criterion stops a running exploration, and the
stop it makes live equals the stop it makes on the recorded snapshots (criteria are causal)."""

from __future__ import annotations

import numpy as np
import pytest

from mapcomplete.envs import Environment
from mapcomplete.errors import EvaluationError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.sim import run_exploration
from mapcomplete.stopping import (
    CriterionInput,
    CriterionObserver,
    create_criterion,
    estimator_single_predictor,
    first_stop,
)

RES_M = 0.1
EVERY_S = 2.0


def two_rooms() -> Environment:
    """A 10 m x 6 m walled rectangle cut in two by a wall with a 0.8 m door."""
    rows, cols = 62, 102
    cells = np.zeros((rows + 4, cols + 4), np.uint8)
    b = cells[2:-2, 2:-2]
    b[:] = int(Cell.OCCUPIED)
    b[1:-1, 1:-1] = int(Cell.FREE)
    b[:, cols // 2] = int(Cell.OCCUPIED)
    b[rows // 2 - 4 : rows // 2 + 4, cols // 2] = int(Cell.FREE)
    grid = OccupancyGrid(cells, RES_M, Pose2D(0.0, 0.0, 0.0))
    x, y = grid.cell_to_world(2 + rows // 3, 2 + cols // 4)
    return Environment(name="two_rooms", grid=grid, start=Pose2D(float(x), float(y), 0.0))


@pytest.fixture(scope="module")
def env() -> Environment:
    return two_rooms()


@pytest.mark.parametrize("spec", ["time-budget:budget_s=6", "time-budget:budget_s=9", "frontiers"])
def test_live_stop_equals_offline_stop(env: Environment, spec: str) -> None:
    from mapcomplete.stopping import parse_criterion_spec

    full = run_exploration(env, seed=3, snapshot_every_s=EVERY_S)
    inputs = [CriterionInput(time_s=s.time_s, grid=s.grid, n_frontiers=s.n_frontiers) for s in full.snapshots]
    offline = first_stop(parse_criterion_spec(spec), inputs)
    assert offline is not None
    obs = CriterionObserver(parse_criterion_spec(spec))
    live = run_exploration(env, seed=3, snapshot_every_s=EVERY_S, observer=obs)
    assert obs.stop_time_s == pytest.approx(full.snapshots[offline].time_s)
    assert len(obs.decisions) == offline + 1 == len(live.snapshots)
    assert [d.stop for d in obs.decisions] == [False] * offline + [True]
    if offline + 1 < len(full.snapshots):
        assert live.summary["end_reason"] == "observer"


def test_time_budget_stops_the_run(env: Environment) -> None:
    obs = CriterionObserver(create_criterion("time-budget", budget_s=6.0))
    run = run_exploration(env, seed=1, snapshot_every_s=EVERY_S, observer=obs)
    assert run.summary["end_reason"] == "observer"
    assert obs.stop_time_s is not None and 6.0 <= obs.stop_time_s < 6.0 + EVERY_S + 1.0
    assert run.snapshots[-1].time_s == obs.stop_time_s


class _FakeEstimator:
    """A stand-in model without torch: explored once half of the grid is known."""

    def predict(self, grid: OccupancyGrid):  # type: ignore[no-untyped-def]
        from types import SimpleNamespace

        box = grid.known_bbox()
        assert box is not None
        frac = float(np.count_nonzero(grid.known_mask)) / grid.cells.size
        return SimpleNamespace(p_explored=1.0 if frac > 0.5 else 0.0, area_fraction=frac)


def test_model_criterion_asks_the_predictor(env: Environment) -> None:
    pred = estimator_single_predictor(_FakeEstimator())
    obs = CriterionObserver(create_criterion("cnn"), predictor=pred)
    run_exploration(env, seed=2, snapshot_every_s=EVERY_S, observer=obs)
    assert obs.decisions and all(d.p_explored is not None for d in obs.decisions)
    assert obs.decisions[-1].stop == (obs.decisions[-1].p_explored == 1.0)
    with pytest.raises(EvaluationError, match="needs a predictor"):
        CriterionObserver(create_criterion("cnn"))


def test_single_predictor_gives_a_map_the_model_cannot_judge_as_not_explored() -> None:
    from types import SimpleNamespace

    class Unsure:
        def predict(self, grid: OccupancyGrid):  # type: ignore[no-untyped-def]
            return SimpleNamespace(p_explored=1.0, area_fraction=0.9, judgeable=False)

    grid = OccupancyGrid(np.ones((2, 2), np.uint8), 0.05)
    assert estimator_single_predictor(Unsure())(grid) == (0.0, 0.0)
    assert estimator_single_predictor(_FakeEstimator())(grid) == (1.0, 1.0)
