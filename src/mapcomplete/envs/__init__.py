"""Indoor environments: generated floor plans and imported real ones."""

from mapcomplete.envs.environment import (
    VOID_KINDS,
    Environment,
    list_environments,
    load_environment,
    save_environment,
)
from mapcomplete.envs.families import FAMILIES, SIZES
from mapcomplete.envs.generate import (
    DEFAULT_ROBOT_RADIUS_M,
    GENERATOR_VERSION,
    builtin_environment,
    generate_environment,
    generate_environments,
)
from mapcomplete.envs.starts import START_MODES, sample_start

__all__ = [
    "Environment",
    "VOID_KINDS",
    "load_environment",
    "save_environment",
    "list_environments",
    "FAMILIES",
    "SIZES",
    "GENERATOR_VERSION",
    "DEFAULT_ROBOT_RADIUS_M",
    "generate_environment",
    "generate_environments",
    "builtin_environment",
    "START_MODES",
    "sample_start",
]
