"""How much of each world the fleet has seen this episode: the cells each agent reveals.

A training aid (an exploration bonus), not part of the world's rules: it reads each agent's
pose and view, the way a robot fleet would with odometry, and keeps one seen-map per world.

    coverage = Coverage(world)
    obs = world.reset(); coverage.start(obs, world)
    obs, *_ , info = world.step(actions)
    new_cells = coverage.update(obs, world, info["done_worlds"])   # (N, A) int
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._kernels import view_to_world
from .constants import CH_VISIBLE


@njit(cache=True)
def _reveal(obs, pos, heading, seen, fresh):
    """Mark every visible view cell in ``seen`` (N, H, W); ``fresh[n, a]`` counts the cells
    agent a saw first (agents in index order)."""
    n_worlds, n_agents, view = obs.shape[0], obs.shape[1], obs.shape[2]
    height, width = seen.shape[1], seen.shape[2]
    for n in range(n_worlds):
        for a in range(n_agents):
            d = heading[n, a]
            r0, c0 = pos[n, a, 0], pos[n, a, 1]
            count = 0
            for i in range(view):
                for j in range(view):
                    if obs[n, a, i, j, CH_VISIBLE] == 0:
                        continue
                    r, c = view_to_world(r0, c0, d, i, j, view)
                    if r < 0 or c < 0 or r >= height or c >= width or seen[n, r, c]:
                        continue
                    seen[n, r, c] = True
                    count += 1
            fresh[n, a] = count


class Coverage:
    """One seen-map per world of a ``BatchedWorld``."""

    def __init__(self, world) -> None:
        size = world.config.size
        self.seen = np.zeros((world.num_worlds, size, size), dtype=np.bool_)
        self.fresh = np.zeros((world.num_worlds, world.config.num_agents), dtype=np.int64)

    def start(self, obs: np.ndarray, world) -> None:
        """After ``reset``: forget everything and mark the first views (no credit for them)."""
        self.seen[:] = False
        _reveal(obs, world.pos, world.heading, self.seen, self.fresh)

    def update(self, obs: np.ndarray, world, done_worlds: np.ndarray) -> np.ndarray:
        """After ``step``: the cells each agent saw first, (N, A). A world that just ended
        has started its next episode; its map restarts and it gets no credit this step."""
        if len(done_worlds):
            self.seen[done_worlds] = False
        _reveal(obs, world.pos, world.heading, self.seen, self.fresh)
        if len(done_worlds):
            self.fresh[done_worlds] = 0
        return self.fresh

    def fraction(self) -> np.ndarray:
        """Share of each world's cells seen so far, (N,)."""
        return self.seen.reshape(len(self.seen), -1).mean(axis=1)
