"""Indoor environments: generated floor plans and imported real ones."""

from mapcomplete.envs.environment import Environment, list_environments, load_environment, save_environment

__all__ = ["Environment", "load_environment", "save_environment", "list_environments"]
