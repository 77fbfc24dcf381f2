"""The learned policy as a FleetActor for ``scripts/evaluate.py`` (many worlds at once)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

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
        self.table = tuple(bundle.condition_shape) == (2, 4) and bundle.config.uses_table
        self.gater = None if self.table else bundle.gater()
        self.readings: dict[str, object] = {}  # instruction -> its Reading
        self.memory: torch.Tensor | None = None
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

    def _rows(self, worlds: np.ndarray, agents: int) -> np.ndarray:
        if self.bundle.config.variant == "paper":
            return worlds
        return (worlds[:, None] * agents + np.arange(agents)).reshape(-1)

    def _set_condition(self, worlds: np.ndarray, world) -> None:
        for n in worlds:
            text = world.world_tasks[n].instruction
            self.cond[n] = torch.from_numpy(self.condition(text))

    def start(self, world) -> None:
        shape = self.bundle.condition_shape
        self.cond = torch.zeros((world.num_worlds, *shape))
        self.memory = self.bundle.model.policy.initial_memory(
            world.num_worlds, world.config.num_agents
        )
        self.generator = torch.Generator().manual_seed(self.seed)
        self._set_condition(np.arange(world.num_worlds), world)

    def restart(self, worlds: np.ndarray, world) -> None:
        worlds = np.asarray(worlds, dtype=np.int64)
        self.memory[torch.from_numpy(self._rows(worlds, world.config.num_agents))] = 0.0
        self._set_condition(worlds, world)

    @torch.no_grad()
    def act(self, obs: np.ndarray, world) -> np.ndarray:
        cond = None if self.bundle.config.variant == "blind" else self.cond
        dist, _, self.memory = self.bundle.model.policy(torch.from_numpy(obs), cond, self.memory)
        probs = dist.probs
        if self.greedy:
            return probs.argmax(-1).numpy()
        flat = torch.multinomial(probs.reshape(-1, probs.shape[-1]), 1, generator=self.generator)
        return flat.view(probs.shape[:-1]).numpy()


def load_actor(path: str | Path = "default", greedy: bool = False, seed: int = 0) -> PolicyActor:
    torch.set_num_threads(1)  # small batches: more threads only add OpenMP waits
    return PolicyActor(PolicyBundle.load(path), greedy=greedy, seed=seed)
