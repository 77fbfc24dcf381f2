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

from findshape_sim.constants import COLORS, SHAPES


def masked_mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of x (B, L, F) over positions where mask (B, L) is True -> (B, F)."""
    m = mask.to(x.dtype).unsqueeze(-1)
    return (x * m).sum(dim=1) / m.sum(dim=1).clamp_min(1.0)


def checked_mask(
    hidden: torch.Tensor, mask: torch.Tensor, width: int, hint: str = ""
) -> torch.Tensor:
    """A gate's inputs checked: hidden (B, L, width), mask (B, L) with a real token in every
    row; returns the mask as bool on hidden's device."""
    if hidden.dim() != 3 or hidden.shape[-1] != width:
        raise ValueError(f"hidden must be (B, L, {width}){hint}, got {tuple(hidden.shape)}")
    mask = mask.to(device=hidden.device, dtype=torch.bool)
    if mask.shape != hidden.shape[:2]:
        raise ValueError(f"mask must be {tuple(hidden.shape[:2])}, got {tuple(mask.shape)}")
    if not bool(mask.any(dim=1).all()):
        raise ValueError("every instruction needs at least one real token in mask")
    return mask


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
        mask = checked_mask(hidden, mask, self.embed_dim)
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


class BindingGate(nn.Module):
    """forward(hidden (B, L, 2D), mask (B, L)) -> table (B, shapes, colors) in (0, 1).

    A gate that composes: it reads which colour and which shape each word names from the
    word alone, and learns only *which word goes with which*, from a sentence in which every
    colour word and every shape word has been replaced by one placeholder. So "green balls"
    can be understood without green balls ever having been asked for, because nothing it
    learns about binding can depend on which colour meets which shape.

    The input is a TextEncoder with ``features="bound"``: per token, the contextual states
    of the placeholder sentence (first D), then the token's own word embedding, standardised
    (last D; zero for special tokens, which name nothing). Per word, one softmax over
    (nothing, colour 1..C, shape 1..S, any shape) says what it names, scored by a linear
    readout plus its likeness to each class's own name (``set_names``). Each colour word
    attends over the shape words (scores from the placeholder states plus a learned
    preference by distance) and asks for its colour on the shape it binds to; a shape word
    that no colour binds to asks for that shape in every colour ("all balls"). The table is
    the noisy-OR of these requests.
    """

    kind = "binding"
    MAX_DISTANCE = 8

    def __init__(
        self,
        embed_dim: int,
        gate_shape: tuple[int, ...] | list[int] = (2, 4),
        key_dim: int = 8,
        none_bias: float = 12.0,
        name_scale: float = 20.0,
    ) -> None:
        super().__init__()
        self.embed_dim = int(embed_dim)  # D: each of the two halves of the input
        self.gate_shape = tuple(int(s) for s in gate_shape)
        if len(self.gate_shape) != 2 or min(self.gate_shape) < 1:
            raise ValueError(f"gate_shape must be (shapes, colors), got {gate_shape}")
        self.key_dim = int(key_dim)
        self.none_bias = float(none_bias)
        self.name_scale_init = float(name_scale)
        shapes, colors = self.gate_shape
        # What a word names: nothing, one of the colours, one of the shapes, or "any shape".
        self.word = nn.Linear(self.embed_dim, 1 + colors + shapes + 1)
        self.query = nn.Linear(self.embed_dim, self.key_dim)
        self.key = nn.Linear(self.embed_dim, self.key_dim)
        # A learned preference by word distance (shape word minus colour word, clipped), next
        # to the context scores: "green balls" binds +1, "balls which are green" -3.
        self.distance = nn.Parameter(torch.zeros(2 * self.MAX_DISTANCE + 1))
        # Each class but "none" also scores a word by its correlation with the class's own
        # name (set_names; zeros until then): "balls" starts out close to "ball".
        self.register_buffer("names", torch.zeros(self.word.out_features - 1, self.embed_dim))
        self.name_scale = nn.Parameter(torch.tensor(self.name_scale_init))
        with torch.no_grad():  # a word starts out naming a class only if it is much like
            self.word.bias[0] = self.none_bias  # its name (scale x likeness > none_bias)
            self.word.weight.mul_(0.1)

    def set_names(self, names: torch.Tensor) -> None:
        """Word embeddings (standardised, as in the word half) of each class's name: the
        colours in order, the shapes, then a word for "any shape" (e.g. "object")."""
        if names.shape != self.names.shape:
            raise ValueError(f"names must be {tuple(self.names.shape)}, got {tuple(names.shape)}")
        self.names.copy_(names)

    def forward(self, hidden: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        d = self.embed_dim
        mask = checked_mask(hidden, mask, 2 * d, " (a TextEncoder with features='bound')")
        colors = self.gate_shape[1]
        context, word = hidden[..., :d], hidden[..., d:]
        # Special tokens come with a zero word half: they name nothing (nor does padding).
        wordy = mask & (word.abs().amax(-1) > 0)
        logits = self.word(word)
        like = torch.einsum("bld,kd->blk", word, self.names) * (self.name_scale / d)
        logits = torch.cat([logits[..., :1], logits[..., 1:] + like], dim=-1)
        names = logits.softmax(-1) * wordy.unsqueeze(-1).to(hidden.dtype)
        color_p = names[..., 1 : 1 + colors]  # (B, L, C): P(word names colour c)
        shape_p = names[..., 1 + colors : -1] + names[..., -1:]  # "any" counts for each
        is_color = color_p.sum(-1)
        is_shape = names[..., 1 + colors :].sum(-1)
        scores = torch.einsum("bjk,bik->bji", self.query(context), self.key(context))
        scores = scores / self.key_dim**0.5
        pos = torch.arange(hidden.shape[1], device=hidden.device)
        offset = (pos[None, :] - pos[:, None]).clamp(-self.MAX_DISTANCE, self.MAX_DISTANCE)
        scores = scores + self.distance[offset + self.MAX_DISTANCE]
        scores = scores + torch.log(is_shape.clamp_min(1e-6))[:, None, :]
        binding = scores.softmax(-1)  # (B, colour word j, shape word i)
        bound_shapes = torch.einsum("bji,bis->bjs", binding, shape_p)
        claimed = torch.einsum("bj,bji->bi", is_color, binding).clamp(max=1.0)
        by_color = bound_shapes[..., :, None] * color_p[..., None, :]
        by_shape = ((1 - claimed)[..., None] * shape_p)[..., None].expand_as(by_color)
        asks = torch.cat([by_color, by_shape], dim=1).clamp(max=1 - 1e-6)
        return 1 - torch.exp(torch.log1p(-asks).sum(dim=1))

    def config_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "embed_dim": self.embed_dim,
            "gate_shape": list(self.gate_shape),
            "key_dim": self.key_dim,
            "none_bias": self.none_bias,
            "name_scale": self.name_scale_init,
        }

    @classmethod
    def from_config(cls, config: Mapping[str, Any]) -> BindingGate:
        keys = ("embed_dim", "gate_shape", "key_dim", "none_bias", "name_scale")
        return cls(**{k: config[k] for k in keys if k in config})


GATING_KINDS = ("attention", "binding")
_TOKEN_FEATURES = {"attention": "contextual", "binding": "bound"}
BINDING_NAME_WORDS = (*COLORS, *SHAPES, "object")  # BindingGate.set_names, in class order


def token_features(kind: str) -> str:
    """The TextEncoder features a gate of this kind reads."""
    if kind not in _TOKEN_FEATURES:
        raise ValueError(f"unknown gating kind {kind!r}; accepted: {', '.join(GATING_KINDS)}")
    return _TOKEN_FEATURES[kind]


def gating_from_config(config: Mapping[str, Any]) -> nn.Module:
    """Rebuild a gate from its ``config_dict()``: a GatingModule, or a BindingGate when the
    config says ``kind: binding`` (configs without a kind are GatingModules)."""
    kind = config.get("kind", "attention")
    if kind == "attention":
        return GatingModule.from_config(config)
    if kind == "binding":
        return BindingGate.from_config(config)
    raise ValueError(f"unknown gating kind {kind!r}; accepted: {', '.join(GATING_KINDS)}")
