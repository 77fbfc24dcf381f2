"""A checkpoint loaded for acting: the policy network, its gating module, and instruction text
-> the condition the policy acts on (``InstructionConditioner``, the encoder run once per
text). ``findshape_policy.acting`` acts with it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from .acting import FleetActing
from .checkpoint import Checkpoint, CheckpointError, load_checkpoint
from .instructed_policy import InstructedPolicy, make_encoder


class PolicyBundle:
    """A loaded checkpoint: the policy network, its gating module and its encoder's name."""

    def __init__(self, ckpt: Checkpoint) -> None:
        self.checkpoint = ckpt
        self.model = InstructedPolicy(ckpt.model_config, ckpt.gating_config)
        missing, unexpected = self.model.load_state_dict(ckpt.state_dict, strict=False)
        if missing or unexpected:
            raise CheckpointError(
                f"checkpoint {ckpt.path}: missing tensors {missing[:5]}, unexpected "
                f"{unexpected[:5]} for variant {ckpt.model_config.variant!r}"
            )
        self.model.eval()
        self._gater = None

    @classmethod
    def load(cls, path: str | Path = "default") -> PolicyBundle:
        return cls(load_checkpoint(path))

    @property
    def config(self):
        return self.checkpoint.model_config

    @property
    def condition_shape(self) -> tuple[int, ...]:
        """Shape of what one instruction gives the policy (gate, or pooled embedding)."""
        return tuple(self.config.kind.condition_shape)

    def acting(
        self, agents: int, fleets: int = 1, greedy: bool = False, seed: int = 0
    ) -> FleetActing:
        """This policy acting for ``fleets`` fleets of ``agents`` agents."""
        if self.config.kind.centralized and agents != self.config.num_agents:
            raise CheckpointError(
                f"the {self.config.variant} model in {self.checkpoint.path} was trained for "
                f"{self.config.num_agents} agents, not {agents}"
            )
        return FleetActing(self.model.policy, fleets, agents, greedy=greedy, seed=seed)

    def gater(self, encoder=None) -> InstructionConditioner:
        if self._gater is None:
            self._gater = InstructionConditioner(self, encoder)
        return self._gater


class InstructionConditioner:
    """Instruction text -> the policy's conditioning vector, encoder run once per text."""

    def __init__(self, bundle: PolicyBundle, encoder=None, cache_size: int = 1024) -> None:
        self.bundle = bundle
        self.encoder = encoder or make_encoder(
            bundle.checkpoint.encoder, bundle.checkpoint.encoder_features
        )
        self.cache_size = cache_size
        self._cache: dict[str, np.ndarray] = {}

    @torch.no_grad()
    def condition(self, text: str) -> np.ndarray:
        key = " ".join(text.split())
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        hidden, mask = self.encoder.encode([key], grad=False)
        cond = self.bundle.model.conditioning(hidden, mask)
        out = np.zeros(0, np.float32) if cond is None else cond[0].numpy().astype(np.float32)
        if len(self._cache) >= self.cache_size:
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = out
        return out
