"""Exploration simulator: lidar, log-odds mapping, frontiers, planning, strategies and runs.

No torch here: a learned strategy (``saliency``) receives its score function from the caller.
"""

from mapcomplete.sim.config import (
    SIM_VERSION,
    BaselineConfig,
    FrontierConfig,
    LidarConfig,
    MappingConfig,
    MotionConfig,
    SimConfig,
)
from mapcomplete.sim.explorer import ExplorationSim, Observation
from mapcomplete.sim.frontiers import Frontier, find_frontiers, frontier_mask
from mapcomplete.sim.planning import distance_field, extract_path, traversable_mask
from mapcomplete.sim.run import (
    BaselineTracker,
    ExplorationRun,
    Snapshot,
    load_run,
    map_difference_norm,
    run_exploration,
    save_run,
)
from mapcomplete.sim.strategies import (
    STRATEGIES,
    NearestFrontier,
    SaliencyFrontier,
    Strategy,
    UtilityFrontier,
    make_strategy,
)

__all__ = [
    "SIM_VERSION",
    "SimConfig",
    "LidarConfig",
    "MappingConfig",
    "MotionConfig",
    "FrontierConfig",
    "BaselineConfig",
    "ExplorationSim",
    "Observation",
    "Frontier",
    "find_frontiers",
    "frontier_mask",
    "distance_field",
    "extract_path",
    "traversable_mask",
    "Snapshot",
    "ExplorationRun",
    "run_exploration",
    "save_run",
    "load_run",
    "map_difference_norm",
    "BaselineTracker",
    "STRATEGIES",
    "Strategy",
    "NearestFrontier",
    "UtilityFrontier",
    "SaliencyFrontier",
    "make_strategy",
]
