"""The learned policy as a FleetActor for ``scripts/evaluate.py`` (many worlds at once)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from .runtime import PolicyBundle


class PolicyActor:
    """Acts in a BatchedWorld from each world's instruction text alone (never its targets)."""

    def __init__(self, bundle: PolicyBundle, greedy: bool = False, seed: int = 0) -> None:
        self.bundle = bundle
        self.name = f"policy:{bundle.checkpoint.path}"
        self.greedy = greedy
        self.seed = seed
        self.gater = bundle.gater()
        self.memory: torch.Tensor | None = None
        self.cond: torch.Tensor | None = None

    def _rows(self, worlds: np.ndarray, agents: int) -> np.ndarray:
        if self.bundle.config.variant == "paper":
            return worlds
        return (worlds[:, None] * agents + np.arange(agents)).reshape(-1)

    def _set_condition(self, worlds: np.ndarray, world) -> None:
        for n in worlds:
            text = world.world_tasks[n].instruction
            self.cond[n] = torch.from_numpy(self.gater.condition(text))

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
