"""PettingZoo API: one FindShape world, each agent its own player, acting simultaneously.

    env = parallel_env(num_agents=3)
    obs, infos = env.reset(seed=0)
    while env.agents:
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        obs, rewards, terminations, truncations, infos = env.step(actions)

Agents are "agent_0", "agent_1", ...; within a step they act in index order (agent 0 first),
as in the core. Every agent ends together: terminated when all targets are collected,
truncated at ``max_steps``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from .config import RewardConfig
from .constants import NUM_ACTIONS, NUM_CHANNELS
from .core import ActionError, BatchedWorld
from .env import check_render_mode, make_config, mission_space, mission_text, resolve_tasks
from .env import task_from_options as _task_from_options
from .tasks import Task


class FindShapeParallelEnv(ParallelEnv):
    """Per-agent observations {"image": (V, V, C), "mission": str} (or the image alone with
    ``with_mission=False``), Discrete(5) actions and per-agent rewards. ``state()`` is the
    fleet's stacked views (V, V, C * A), the paper's centralized input."""

    metadata: ClassVar[dict] = {
        "name": "findshape_v0",
        "render_modes": ["ansi", "rgb_array"],
        "render_fps": 8,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        size: int = 20,
        num_agents: int = 3,
        num_balls: int = 10,
        num_boxes: int = 10,
        view_size: int = 7,
        max_steps: int = 200,
        rewards: RewardConfig | dict | None = None,
        instructions: str | Task | Sequence[Task | str] = "train",
        render_mode: str | None = None,
        with_mission: bool = True,
        max_targets: int = 4,
        tile_size: int = 16,
    ) -> None:
        self.config = make_config(
            size, num_agents, num_balls, num_boxes, view_size, max_steps, rewards
        )
        self.render_mode = check_render_mode(render_mode)
        self.with_mission = bool(with_mission)
        self.tile_size = int(tile_size)
        self.world = BatchedWorld(
            1, self.config, resolve_tasks(instructions), auto_reset=False, max_targets=max_targets
        )
        a, v = self.config.num_agents, self.config.view_size
        self.possible_agents = [f"agent_{i}" for i in range(a)]
        self.agents: list[str] = []
        image = spaces.Box(0, 255, (v, v, NUM_CHANNELS), np.uint8)
        self._observation_spaces = {
            agent: spaces.Dict({"image": image, "mission": mission_space()})
            if self.with_mission
            else image
            for agent in self.possible_agents
        }
        self._action_spaces = {
            agent: spaces.Discrete(NUM_ACTIONS) for agent in self.possible_agents
        }
        self.state_space = spaces.Box(0, 255, (v, v, NUM_CHANNELS * a), np.uint8)
        self._action_shape = (a,)
        self.task: Task | None = None
        self.mission = ""

    def observation_space(self, agent: str) -> spaces.Space:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self._action_spaces[agent]

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode; ``options`` as for FindShapeEnv ({"instruction": ...} or
        {"task": ...}); other keys are ignored."""
        self.world.set_task(0, _task_from_options(options), reset=False)
        obs = self.world.reset(seed=seed)
        self.task = self.world.world_tasks[0]
        self.mission = mission_text(self.task)
        self.agents = list(self.possible_agents)
        remaining = int(self.world.remaining[0])
        infos = {agent: {"remaining": remaining, "task": self.task} for agent in self.agents}
        return self._observations(obs), infos

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("the episode is over (every agent is done): call reset()")
        try:
            acts = np.asarray([actions[agent] for agent in self.possible_agents])
        except KeyError as missing:
            raise ActionError(
                f"no action for {missing.args[0]!r}; give one for each of {self.agents}"
            ) from None
        except (TypeError, ValueError):
            acts = None
        if acts is None or acts.shape != self._action_shape:
            raise ActionError(
                f"each action must be one integer 0..{NUM_ACTIONS - 1}; got actions {actions!r}"
            )
        if acts.dtype.kind in "iu" and acts.dtype != np.int64:
            acts = acts.astype(np.int64)  # other int types would compile new kernels (seconds)
        obs, rewards, terminated, truncated, info = self.world.step(acts.reshape(1, -1))
        term, trunc = bool(terminated[0]), bool(truncated[0])
        agents = self.agents
        agent_rewards = rewards[0].tolist()
        picked = info["picked"][0].tolist()
        remaining = int(self.world.remaining[0])
        observations = self._observations(obs)
        reward_dict = dict(zip(agents, agent_rewards, strict=True))
        terminations = dict.fromkeys(agents, term)
        truncations = dict.fromkeys(agents, trunc)
        infos = {
            agent: {"picked": picked[i], "remaining": remaining} for i, agent in enumerate(agents)
        }
        if term or trunc:
            self.agents = []
        return observations, reward_dict, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """The fleet's views stacked on the channel axis: (V, V, C * A), agent-major."""
        a, v = self.config.num_agents, self.config.view_size
        return self.world.obs[0].transpose(1, 2, 0, 3).copy().reshape(v, v, NUM_CHANNELS * a)

    def render(self) -> str | np.ndarray | None:
        if self.render_mode == "ansi":
            from .render import render_ansi

            return render_ansi(self.world, 0)
        if self.render_mode == "rgb_array":
            from .render import render_rgb

            return render_rgb(self.world, 0, tile=self.tile_size)
        return None

    def close(self) -> None:
        pass

    def _observations(self, obs: np.ndarray) -> dict:
        images = obs[0].copy()
        if not self.with_mission:
            return {agent: images[i] for i, agent in enumerate(self.possible_agents)}
        return {
            agent: {"image": images[i], "mission": self.mission}
            for i, agent in enumerate(self.possible_agents)
        }


def parallel_env(**kwargs) -> FindShapeParallelEnv:
    """Make a FindShapeParallelEnv (PettingZoo's factory convention)."""
    return FindShapeParallelEnv(**kwargs)
