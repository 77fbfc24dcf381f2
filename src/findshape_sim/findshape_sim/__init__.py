"""FindShape: a multi-agent grid world where a fleet collects the objects an instruction names."""

from .config import ConfigError, RewardConfig, WorldConfig
from .core import ActionError, BatchedWorld, stack_views
from .tasks import Target, Task

__all__ = [
    "ActionError",
    "BatchedWorld",
    "ConfigError",
    "FindShapeEnv",
    "FindShapeParallelEnv",
    "RewardConfig",
    "Target",
    "Task",
    "WorldConfig",
    "record_episode",
    "render_ansi",
    "render_rgb",
    "render_text",
    "stack_views",
    "write_gif",
]

# Loaded on first use, so that importing the core does not import gymnasium's env classes,
# pettingzoo or Pillow. (The PettingZoo factory is ``findshape_sim.parallel_env.parallel_env``:
# the submodule's name would shadow a package-level function.)
_LAZY = {
    "FindShapeEnv": "env",
    "FindShapeParallelEnv": "parallel_env",
    "record_episode": "render",
    "render_ansi": "render",
    "render_rgb": "render",
    "render_text": "render",
    "write_gif": "render",
}

PAPER_WORLD = {
    "size": 20,
    "num_agents": 3,
    "num_balls": 10,
    "num_boxes": 10,
    "view_size": 7,
    "max_steps": 200,
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module = importlib.import_module(f".{_LAZY[name]}", __name__)
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _register_envs() -> None:
    """Gymnasium ids: FindShape20x20-v0 (the paper's world) and FindShape-v0 (any world:
    pass size=, num_agents=, ... to gymnasium.make)."""
    from gymnasium.envs.registration import register, registry

    entry = "findshape_sim.env:FindShapeEnv"
    if "FindShape20x20-v0" not in registry:
        register(id="FindShape20x20-v0", entry_point=entry, kwargs=dict(PAPER_WORLD))
    if "FindShape-v0" not in registry:
        register(id="FindShape-v0", entry_point=entry)


_register_envs()
