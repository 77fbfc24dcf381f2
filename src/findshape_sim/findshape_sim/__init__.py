"""FindShape: a multi-agent grid world where a fleet collects the objects an instruction names."""

from .config import ConfigError, RewardConfig, WorldConfig
from .core import ActionError, BatchedWorld, stack_views
from .tasks import Target, Task

__all__ = [
    "ActionError",
    "BatchedWorld",
    "ConfigError",
    "RewardConfig",
    "Target",
    "Task",
    "WorldConfig",
    "stack_views",
]
