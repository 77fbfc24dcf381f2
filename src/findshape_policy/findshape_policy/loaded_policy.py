"""A checkpoint loaded for acting: the policy network, its gating module, and instruction text
-> the condition the policy acts on (``InstructionConditioner``, the encoder run once per
text). ``findshape_policy.acting`` acts with it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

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
        if self.config.uses_gate:
            return tuple(self.config.gate_shape)
        if self.config.variant == "concat":
            return (self.config.text_dim,)
        return (0,)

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


class FleetRuntime:
    """One fleet's acting loop state: LSTM memory per agent (or per fleet for ``paper``)."""

    def __init__(
        self, bundle: PolicyBundle, num_agents: int, greedy: bool = False, seed: int = 0
    ) -> None:
        if bundle.config.variant == "paper" and num_agents != bundle.config.num_agents:
            raise CheckpointError(
                f"the paper model in {bundle.checkpoint.path} was trained for "
                f"{bundle.config.num_agents} agents, not {num_agents}"
            )
        self.bundle = bundle
        self.num_agents = num_agents
        self.greedy = greedy
        self.generator = torch.Generator().manual_seed(seed)
        self.memory = bundle.model.policy.initial_memory(1, num_agents)

    def reset_memory(self, agents: Sequence[int] | None = None) -> None:
        if agents is None or self.bundle.config.variant == "paper":
            self.memory.zero_()
        else:
            self.memory[list(agents)] = 0.0

    @torch.inference_mode()
    def act(self, condition: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """condition: this instruction's gate/embedding; obs (A, V, V, C) uint8 -> (A,) actions."""
        expected = self.bundle.condition_shape
        cond = np.asarray(condition, dtype=np.float32)
        if self.bundle.config.variant != "blind" and cond.shape != expected:
            raise ValueError(f"condition has shape {cond.shape}; this policy expects {expected}")
        o = torch.from_numpy(np.ascontiguousarray(obs, dtype=np.uint8))[None]
        c = None if self.bundle.config.variant == "blind" else torch.from_numpy(cond)[None]
        dist, _, self.memory = self.bundle.model.policy(o, c, self.memory)
        if self.greedy:
            action = dist.probs.argmax(-1)
        else:
            action = torch.multinomial(dist.probs[0], 1, generator=self.generator).T
        return action[0].numpy().astype(np.int64)
