"""The paper's Simple Attention module: token states -> a sigmoid gate on the observation.

    z  = MultiHeadAttention(x, x, x)            (padding keys masked out)
    h1 = ReLU(W1 z + b1)
    h2 = W2 h1 + b2
    y  = sigmoid(mean of h2 over the real tokens), reshaped to gate_shape

Because W2 is linear, mean(W2 h1 + b2) == W2 mean(h1) + b2; we average h1 first and apply W2
once, which is the same function but avoids an (L x prod(gate_shape)) intermediate.
The mean runs over real tokens only, so padding a batch never changes an instruction's gate.

gate_shape is either the paper's spatial gate (view, view, channels x agents), e.g. (7, 7, 18),
multiplied element-wise with the stacked channel-last observations, or a per-channel gate (C,)
for feature maps (gated attention, Chaplot et al. 2017): ``features * gate[:, :, None, None]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import torch
from torch import nn


def masked_mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of x (B, L, F) over positions where mask (B, L) is True -> (B, F)."""
    m = mask.to(x.dtype).unsqueeze(-1)
    return (x * m).sum(dim=1) / m.sum(dim=1).clamp_min(1.0)


def _default_heads(embed_dim: int) -> int:
    return next(h for h in (8, 4, 2, 1) if embed_dim % h == 0)


class GatingModule(nn.Module):
    """forward(hidden (B, L, D), mask (B, L) bool) -> gate (B, *gate_shape) in (0, 1).

    Trained end-to-end with the policy: put it inside the policy module (e.g. as
    ``policy.gating``) so the policy optimizer owns its parameters and the policy checkpoint
    stores them under ``"gating."``; ``from_state_dict(sd, cfg, prefix="gating.")`` loads the
    gate alone from such a checkpoint.
    """

    def __init__(
        self,
        embed_dim: int,
        gate_shape: tuple[int, ...] | list[int],
        hidden: int = 512,
        heads: int | None = None,
        dropout: float = 0.0,
    ) -> None:
        super().__init__()
        self.embed_dim = int(embed_dim)
        self.gate_shape = tuple(int(s) for s in gate_shape)
        if not self.gate_shape or min(self.gate_shape) < 1:
            raise ValueError(f"gate_shape must be non-empty positive sizes, got {gate_shape}")
        self.hidden = int(hidden)
        self.heads = _default_heads(self.embed_dim) if heads is None else int(heads)
        self.dropout = float(dropout)
        self.attention = nn.MultiheadAttention(
            self.embed_dim, self.heads, dropout=self.dropout, batch_first=True
        )
        self.fc1 = nn.Linear(self.embed_dim, self.hidden)
        self.fc2 = nn.Linear(self.hidden, math.prod(self.gate_shape))

    def forward(self, hidden: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        if hidden.dim() != 3 or hidden.shape[-1] != self.embed_dim:
            raise ValueError(f"hidden must be (B, L, {self.embed_dim}), got {tuple(hidden.shape)}")
        mask = mask.to(device=hidden.device, dtype=torch.bool)
        if mask.shape != hidden.shape[:2]:
            raise ValueError(f"mask must be {tuple(hidden.shape[:2])}, got {tuple(mask.shape)}")
        if not bool(mask.any(dim=1).all()):
            raise ValueError("every instruction needs at least one real token in mask")
        z, _ = self.attention(hidden, hidden, hidden, key_padding_mask=~mask, need_weights=False)
        h1 = torch.relu(self.fc1(z))
        h2 = self.fc2(masked_mean(h1, mask))  # == mean over real tokens of fc2(h1)
        return torch.sigmoid(h2).view(hidden.shape[0], *self.gate_shape)

    def config_dict(self) -> dict[str, Any]:
        """Constructor arguments, JSON-friendly; pair with state_dict() in checkpoints."""
        return {
            "embed_dim": self.embed_dim,
            "gate_shape": list(self.gate_shape),
            "hidden": self.hidden,
            "heads": self.heads,
            "dropout": self.dropout,
        }

    @classmethod
    def from_config(cls, config: Mapping[str, Any]) -> GatingModule:
        keys = ("embed_dim", "gate_shape", "hidden", "heads", "dropout")
        return cls(**{k: config[k] for k in keys if k in config})

    @classmethod
    def from_state_dict(
        cls,
        state_dict: Mapping[str, torch.Tensor],
        config: Mapping[str, Any],
        prefix: str = "",
    ) -> GatingModule:
        """Build from config_dict() output and load weights (strict).

        With ``prefix`` (e.g. "gating."), only keys under it are used, so a whole policy
        checkpoint's state dict can be passed as is.
        """
        module = cls.from_config(config)
        if prefix:
            n = len(prefix)
            state_dict = {k[n:]: v for k, v in state_dict.items() if k.startswith(prefix)}
            if not state_dict:
                raise KeyError(f"no gating weights under prefix {prefix!r} in the state dict")
        module.load_state_dict(dict(state_dict), strict=True)
        return module
