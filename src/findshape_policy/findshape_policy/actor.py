"""The learned policy as a FleetActor for ``scripts/evaluate.py`` (many worlds at once)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from .acting import FleetActing
from .loaded_policy import PolicyBundle


class PolicyActor:
    """Acts in a BatchedWorld from each world's instruction text alone (never its targets):
    the reader reads the text once; a table policy acts on the reading's table, any other
    variant on its own gate of the reading's plain sentence (``Reading.sentence``). A
    refused instruction gives the policy nothing to look for (an all-zero condition)."""

    def __init__(self, bundle: PolicyBundle, greedy: bool = False, seed: int = 0,
                 reader=None) -> None:  # fmt: skip
        self.bundle = bundle
        self.name = f"policy:{bundle.checkpoint.path}"
        self.greedy = greedy
        self.seed = seed
        if reader is None:
            from findshape_language.reader import Reader

            reader = Reader.load()
        self.reader = reader
        self.table = bundle.config.uses_table
        self.gater = None if self.table else bundle.gater()
        self.readings: dict[str, object] = {}  # instruction -> its Reading
        self.acting: FleetActing | None = None
        self.cond: torch.Tensor | None = None

    def condition(self, text: str) -> np.ndarray:
        reading = self.readings.get(text)
        if reading is None:
            reading = self.readings[text] = self.reader.read(text)
        if reading.refused:
            return np.zeros(self.bundle.condition_shape, dtype=np.float32)
        if self.table:
            return reading.table()
        return self.gater.condition(reading.sentence())

    @property
    def refused(self) -> list[str]:
        """Instructions the reader refused so far."""
        return [t for t, r in self.readings.items() if r.refused]

    def _set_condition(self, worlds: np.ndarray, world) -> None:
        for n in worlds:
            text = world.world_tasks[n].instruction
            self.cond[n] = torch.from_numpy(self.condition(text))

    def start(self, world) -> None:
        self.cond = torch.zeros((world.num_worlds, *self.bundle.condition_shape))
        self.acting = FleetActing(
            self.bundle.model.policy,
            world.num_worlds,
            world.config.num_agents,
            greedy=self.greedy,
            seed=self.seed,
        )
        self._set_condition(np.arange(world.num_worlds), world)

    def restart(self, worlds: np.ndarray, world) -> None:
        worlds = np.asarray(worlds, dtype=np.int64)
        self.acting.reset(worlds)
        self._set_condition(worlds, world)

    def act(self, obs: np.ndarray, world) -> np.ndarray:
        return self.acting.act(torch.from_numpy(obs), self.cond).numpy()


def load_actor(path: str | Path = "default", greedy: bool = False, seed: int = 0) -> PolicyActor:
    torch.set_num_threads(1)  # small batches: more threads only add OpenMP waits
    return PolicyActor(PolicyBundle.load(path), greedy=greedy, seed=seed)
