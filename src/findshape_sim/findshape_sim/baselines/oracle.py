"""Oracle baseline: sees the whole world, assigns target objects to agents, takes shortest
ways there (``pathing.plan_fleet`` over poses, other agents as obstacles) and picks up only
targets, unless every remaining target is walled in by other objects: then it clears the
way, so it may pick up a non-target (rare; it shows in its precision)."""

from __future__ import annotations

import numpy as np

from ..constants import BALL, BOX, EMPTY
from ..core import BatchedWorld
from .common import PlanningActor


class OracleActor(PlanningActor):
    """Full-information planner: an upper bound for the learned policy."""

    name = "oracle"

    def _masks(
        self, obs: np.ndarray, world: BatchedWorld
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        grid, color = world.grid, world.color
        objects = (grid == BALL) | (grid == BOX)
        n = np.arange(grid.shape[0])[:, None, None]
        goal = self._table[n, grid, color] & objects
        return grid == EMPTY, np.zeros_like(objects), goal, objects & ~goal
