"""Gymnasium API: one FindShape world, the whole fleet acting as one team.

    env = gymnasium.make("FindShape20x20-v0")           # or FindShapeEnv(num_agents=2, ...)
    obs, info = env.reset(seed=0, options={"instruction": "collect the red boxes"})
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

``obs["image"]`` is (A, V, V, C) uint8, one egocentric view per agent, or the paper's stacked
(V, V, C * A) with ``stacked=True``; ``obs["mission"]`` is the instruction. The reward is the
team's (sum over agents); ``info["agent_rewards"]`` holds each agent's share.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .config import ConfigError, RewardConfig, WorldConfig
from .constants import NUM_ACTIONS, NUM_CHANNELS
from .core import ActionError, BatchedWorld
from .tasks import Task

RENDER_MODES = ("ansi", "rgb_array")
MISSION_MAX_LENGTH = 256
MISSION_CHARSET = "".join(chr(i) for i in range(32, 127))  # printable ASCII, space included
_CHARSET = frozenset(MISSION_CHARSET)


def make_config(
    size: int = 20,
    num_agents: int = 3,
    num_balls: int = 10,
    num_boxes: int = 10,
    view_size: int = 7,
    max_steps: int = 200,
    rewards: RewardConfig | dict | None = None,
) -> WorldConfig:
    """A WorldConfig from keyword values; ``rewards`` may be a RewardConfig or a dict of its
    fields."""
    if rewards is None:
        rewards = RewardConfig()
    elif isinstance(rewards, dict):
        unknown = sorted(set(rewards) - set(RewardConfig.__dataclass_fields__))
        if unknown:
            raise ConfigError(
                f"unknown reward fields {unknown}; accepted: "
                f"{list(RewardConfig.__dataclass_fields__)}"
            )
        rewards = RewardConfig(**rewards)
    return WorldConfig(size, num_agents, num_balls, num_boxes, view_size, max_steps, rewards)


def resolve_tasks(instructions: str | os.PathLike | Task | Sequence[Task | str]) -> list[Task]:
    """Tasks from a shipped instruction-set name or a file path (``load_instructions``), an
    InstructionSet, one Task, or a sequence of Tasks and instruction strings (parsed)."""
    if isinstance(instructions, (str, os.PathLike)):
        from .instructions import load_instructions

        return list(load_instructions(instructions).tasks)
    if isinstance(instructions, Task):
        return [instructions]
    if hasattr(instructions, "tasks"):
        return list(instructions.tasks)
    tasks = []
    for item in instructions:
        if isinstance(item, Task):
            tasks.append(item)
        elif isinstance(item, str):
            tasks.append(parse(item))
        else:
            raise TypeError(f"expected a Task or an instruction string, got {type(item).__name__}")
    if not tasks:
        raise ConfigError("instructions is empty; give at least one Task or instruction")
    return tasks


def parse(instruction: str) -> Task:
    """Parse one instruction with the grammar (raises its InstructionError)."""
    from .grammar import parse_instruction

    return parse_instruction(instruction)


def task_from_options(options: dict | None) -> Task | None:
    """The task a reset's ``options`` pins: {"task": Task} or {"instruction": str}."""
    if not options:
        return None
    task = options.get("task")
    if task is not None:
        if not isinstance(task, Task):
            raise TypeError(f"options['task'] must be a Task, got {type(task).__name__}")
        return task
    instruction = options.get("instruction")
    if instruction is not None:
        if not isinstance(instruction, str):
            kind = type(instruction).__name__
            raise TypeError(f"options['instruction'] must be a str, got {kind}")
        return parse(instruction)
    return None


def mission_text(task: Task) -> str:
    """What ``obs["mission"]`` holds: the instruction (or a description when it has none),
    within the Text space: printable ASCII, at most MISSION_MAX_LENGTH characters."""
    text = task.instruction or f"collect the {task.describe()}"
    if not _CHARSET.issuperset(text):
        text = "".join(c if c in _CHARSET else "?" for c in text)
    return text[:MISSION_MAX_LENGTH]


def mission_space() -> spaces.Text:
    return spaces.Text(max_length=MISSION_MAX_LENGTH, min_length=1, charset=MISSION_CHARSET)


def check_render_mode(render_mode: str | None) -> str | None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ConfigError(f"render_mode={render_mode!r}; accepted: None, {', '.join(RENDER_MODES)}")
    return render_mode


class FindShapeEnv(gym.Env):
    """A FindShape world as a Gymnasium env: MultiDiscrete actions (one per agent), team reward.

    ``terminated`` means every object matching a target was collected; ``truncated`` means
    ``max_steps`` ran out first. They are never both true.
    """

    metadata: ClassVar[dict] = {"render_modes": list(RENDER_MODES), "render_fps": 8}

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
        stacked: bool = False,
        max_targets: int = 4,
        tile_size: int = 16,
    ) -> None:
        self.config = make_config(
            size, num_agents, num_balls, num_boxes, view_size, max_steps, rewards
        )
        self.render_mode = check_render_mode(render_mode)
        self.stacked = bool(stacked)
        self.tile_size = int(tile_size)
        self.world = BatchedWorld(
            1, self.config, resolve_tasks(instructions), auto_reset=False, max_targets=max_targets
        )
        a, v = self.config.num_agents, self.config.view_size
        shape = (v, v, NUM_CHANNELS * a) if self.stacked else (a, v, v, NUM_CHANNELS)
        self._stacked_shape = (v, v, NUM_CHANNELS * a)
        self.observation_space = spaces.Dict(
            {"image": spaces.Box(0, 255, shape, np.uint8), "mission": mission_space()}
        )
        self.action_space = spaces.MultiDiscrete([NUM_ACTIONS] * a)
        self._action_shape = (a,)
        self._world_action_shape = (1, a)
        self.task: Task | None = None
        self.mission = ""

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode. ``options={"instruction": "..."}`` (parsed with the grammar) or
        ``{"task": Task}`` pins that task for this episode; otherwise one is drawn."""
        super().reset(seed=seed)
        self.world.set_task(0, task_from_options(options), reset=False)
        obs = self.world.reset(seed=seed)
        self.task = self.world.world_tasks[0]
        self.mission = mission_text(self.task)
        return self._observation(obs), self._reset_info()

    def step(self, action) -> tuple[dict, float, bool, bool, dict]:
        acts = np.asarray(action)
        if acts.shape != self._action_shape or acts.dtype != np.int64:
            acts = self._coerce(acts)
        obs, rewards, terminated, truncated, info = self.world.step(
            acts.reshape(self._world_action_shape)
        )
        agent_rewards = rewards[0]
        term = terminated.item(0)  # .item: a Python bool, and cheaper than bool(a[0])
        trunc = truncated.item(0)
        out = {
            "agent_rewards": agent_rewards,
            "picked": info["picked"][0],
            "remaining": self.world.remaining.item(0),
            "steps": self.world.steps.item(0),
            "task": self.task,
        }
        if term or trunc:
            out["episode"] = info["episodes"][0]
        return self._observation(obs), sum(agent_rewards.tolist()), term, trunc, out

    def render(self) -> str | np.ndarray | None:
        if self.render_mode == "ansi":
            from .render import render_ansi

            return render_ansi(self.world, 0)
        if self.render_mode == "rgb_array":
            from .render import render_rgb

            return render_rgb(self.world, 0, tile=self.tile_size)
        return None

    # ------------------------------------------------------------------ helpers
    def _observation(self, obs: np.ndarray) -> dict:
        if self.stacked:  # = core.stack_views(obs[0]), without moveaxis' overhead
            image = obs[0].transpose(1, 2, 0, 3).copy().reshape(self._stacked_shape)
        else:
            image = obs[0].copy()
        return {"image": image, "mission": self.mission}

    def _reset_info(self) -> dict:
        return {
            "remaining": int(self.world.remaining[0]),
            "steps": 0,
            "task": self.task,
            "targets": tuple(t.describe() for t in self.task.targets),
        }

    def _coerce(self, acts: np.ndarray) -> np.ndarray:
        a = self.config.num_agents
        if acts.shape != self._action_shape and acts.size == a and acts.ndim <= 1:
            acts = acts.reshape(self._action_shape)  # a bare int for a single agent
        if acts.shape != self._action_shape:
            raise ActionError(
                f"action has shape {acts.shape}; expected ({a},): one action per agent, "
                f"each 0..{NUM_ACTIONS - 1}"
            )
        if acts.dtype.kind in "iu" and acts.dtype != np.int64:
            acts = acts.astype(np.int64)  # other int types would compile new kernels (seconds)
        return acts  # the world checks dtype and range, and names a bad value
