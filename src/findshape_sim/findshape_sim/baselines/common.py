"""What the planning baselines share: the target lookup table and the actor shell."""

from __future__ import annotations

import numpy as np

from ..constants import BALL, BOX, COLOR_NAMES, FORWARD, OBJECT_NAMES
from ..core import BatchedWorld
from ..tasks import Task
from .pathing import plan_fleet


def target_table(tasks: list[Task | None]) -> np.ndarray:
    """(N, types, colors) bool: table[n, shape, color] says whether world n's task asks for
    an object of that shape and color (False for every non-object type)."""
    table = np.zeros((len(tasks), len(OBJECT_NAMES), len(COLOR_NAMES)), dtype=np.bool_)
    for n, task in enumerate(tasks):
        if task is None:
            continue
        for shape in (BALL, BOX):
            for color in range(1, len(COLOR_NAMES)):
                table[n, shape, color] = task.matches(color, shape)
    return table


class PlanningActor:
    """A fleet actor that plans with ``plan_fleet`` on masks its subclass provides.

    Subclasses implement ``_masks(obs, world) -> (free, unknown, goal, clearable)`` and may
    extend ``start``/``restart``. The generator behind the random turns is re-seeded at
    every ``start``, so one evaluation does not depend on the ones before it."""

    name = "planner"

    def __init__(self, seed: int = 0) -> None:
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self._prev_pos: np.ndarray | None = None
        self._prev_act: np.ndarray | None = None
        self._table = np.zeros((0, len(OBJECT_NAMES), len(COLOR_NAMES)), dtype=np.bool_)

    def start(self, world: BatchedWorld) -> None:
        self.rng = np.random.default_rng(self.seed)
        n, a = world.num_worlds, world.config.num_agents
        self._prev_pos = np.zeros((n, a, 2), dtype=np.int16)
        self._prev_act = np.zeros((n, a), dtype=np.int64)
        self._table = target_table(list(world.world_tasks))

    def restart(self, worlds: np.ndarray, world: BatchedWorld) -> None:
        worlds = np.asarray(worlds, dtype=np.int64).reshape(-1)
        if self._prev_act is None:
            raise RuntimeError(f"{self.name}: restart() before start()")
        self._prev_act[worlds] = 0
        self._table[worlds] = target_table([world.world_tasks[int(n)] for n in worlds])

    def _masks(
        self, obs: np.ndarray, world: BatchedWorld
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def act(self, obs: np.ndarray, world: BatchedWorld) -> np.ndarray:
        if self._prev_act is None or self._prev_pos is None:
            raise RuntimeError(f"{self.name}: act() before start()")
        pos = np.ascontiguousarray(world.pos)
        heading = np.ascontiguousarray(world.heading)
        failed = (self._prev_act == FORWARD) & np.all(pos == self._prev_pos, axis=-1)
        free, unknown, goal, clearable = self._masks(obs, world)
        u = self.rng.random((*failed.shape, 2))
        actions = np.zeros(failed.shape, dtype=np.int64)
        plan_fleet(free, unknown, goal, clearable, pos, heading, failed, u, actions)
        self._prev_pos = pos.copy()
        self._prev_act = actions
        return actions
