"""Frontier-exploring baseline that knows only what the fleet has seen.

Its inputs are the observations, each agent's own pose (``world.pos``/``world.heading``:
odometry, shared across the fleet), the grid's size (``world.config``) and the task's targets
(``world.world_tasks``): it never reads ``world.grid``, ``world.color`` or
``world.occupant`` (tests/test_baselines.py hands it a world that raises on those). The
fleet shares one map per world, built from every view; cells never seen are unknown.
Planning is ``pathing.plan_fleet``: unknown cells count as passable (the cell in front of an
agent is always in view, so it never steps into one blind), known target objects are
assigned to agents, the rest head for frontiers. It never picks up a non-target.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._kernels import view_to_world
from ..constants import AGENT, BALL, BOX, CH_COLOR, CH_TYPE, CH_VISIBLE, EMPTY, UNSEEN
from ..core import BatchedWorld
from .common import PlanningActor


@njit(cache=True)
def update_map(obs, pos, heading, known, known_color):
    """Write every visible view cell into the shared map (N, H, W): its type (an agent's
    cell is empty ground) and color (geometry: ``_kernels.view_to_world``)."""
    n_worlds, n_agents, view = obs.shape[0], obs.shape[1], obs.shape[2]
    height, width = known.shape[1], known.shape[2]
    for n in range(n_worlds):
        for a in range(n_agents):
            d = heading[n, a]
            r0, c0 = pos[n, a, 0], pos[n, a, 1]
            for i in range(view):
                for j in range(view):
                    if obs[n, a, i, j, CH_VISIBLE] == 0:
                        continue
                    r, c = view_to_world(r0, c0, d, i, j, view)
                    if r < 0 or c < 0 or r >= height or c >= width:
                        continue
                    kind = obs[n, a, i, j, CH_TYPE]
                    known[n, r, c] = EMPTY if kind == AGENT else kind
                    known_color[n, r, c] = obs[n, a, i, j, CH_COLOR]


class ExplorerActor(PlanningActor):
    """Explores frontiers with a shared map and collects the targets it has seen."""

    name = "explorer"

    def start(self, world: BatchedWorld) -> None:
        super().start(world)
        size = world.config.size
        self.known = np.full((world.num_worlds, size, size), UNSEEN, dtype=np.uint8)
        self.known_color = np.zeros_like(self.known)

    def restart(self, worlds: np.ndarray, world: BatchedWorld) -> None:
        super().restart(worlds, world)
        worlds = np.asarray(worlds, dtype=np.int64).reshape(-1)
        self.known[worlds] = UNSEEN
        self.known_color[worlds] = 0

    def _masks(
        self, obs: np.ndarray, world: BatchedWorld
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        update_map(obs, world.pos, world.heading, self.known, self.known_color)
        known = self.known
        n = np.arange(known.shape[0])[:, None, None]
        goal = self._table[n, known, self.known_color] & ((known == BALL) | (known == BOX))
        return known == EMPTY, known == UNSEEN, goal, np.zeros_like(goal)
