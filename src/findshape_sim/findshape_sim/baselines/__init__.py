"""Baseline fleet actors and the interface every actor (learned ones too) implements.

actor = make_baseline("explorer", seed=0)
obs = world.reset(); actor.start(world)
while ...:
    obs, rewards, terminated, truncated, info = world.step(actor.act(obs, world))
    actor.restart(info["done_worlds"], world)   # those worlds auto-reset
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np

from ..core import BatchedWorld
from .explorer import ExplorerActor
from .oracle import OracleActor
from .random_policy import RandomActor


@runtime_checkable
class FleetActor(Protocol):
    """Acts for every agent of every world of a ``BatchedWorld`` at once."""

    name: str

    def start(self, world: BatchedWorld) -> None:
        """Called after ``world.reset()``; ``world.world_tasks[n]`` is world n's Task."""

    def act(self, obs: np.ndarray, world: BatchedWorld) -> np.ndarray:
        """obs (N, A, V, V, C) uint8 -> actions (N, A) int."""

    def restart(self, worlds: np.ndarray, world: BatchedWorld) -> None:
        """The listed worlds began new episodes (after an auto-reset)."""


BASELINES: dict[str, Callable[[int], FleetActor]] = {
    "random": RandomActor,
    "explorer": ExplorerActor,
    "oracle": OracleActor,
}


def make_baseline(name: str, seed: int = 0) -> FleetActor:
    """A fresh baseline actor by name (see ``BASELINES``), seeded."""
    try:
        factory = BASELINES[name]
    except KeyError:
        raise ValueError(
            f"unknown baseline {name!r}; accepted: {', '.join(sorted(BASELINES))}"
        ) from None
    return factory(seed)


__all__ = [
    "BASELINES",
    "ExplorerActor",
    "FleetActor",
    "OracleActor",
    "RandomActor",
    "make_baseline",
]
