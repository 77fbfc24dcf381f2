"""Uniformly random baseline over left, right, forward and pickup (seeded)."""

from __future__ import annotations

import numpy as np

from ..constants import PICKUP, TURN_LEFT
from ..core import BatchedWorld


class RandomActor:
    """Each agent draws left/right/forward/pickup uniformly; re-seeded at every ``start``."""

    name = "random"

    def __init__(self, seed: int = 0) -> None:
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def start(self, world: BatchedWorld) -> None:
        self.rng = np.random.default_rng(self.seed)

    def act(self, obs: np.ndarray, world: BatchedWorld) -> np.ndarray:
        return self.rng.integers(TURN_LEFT, PICKUP + 1, size=obs.shape[:2], dtype=np.int64)

    def restart(self, worlds: np.ndarray, world: BatchedWorld) -> None:
        pass
