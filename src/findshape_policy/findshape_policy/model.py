"""Policy networks: observation encoder -> instruction gating -> FC -> LSTM -> value + logits.

Interface in the torch-ac spirit::

    dist, value, memory = model(obs, gate, memory)

``obs`` is (B, A, V, V, C) uint8 (B fleets of A agents), ``gate`` is what the instruction
gives each fleet (B, *model.gate_shape) — or (B, E) pooled instruction embeddings for the
``concat`` variant, ignored by ``blind`` — and ``memory`` the LSTM state. ``dist`` is a
Categorical over each agent's actions with "still" masked out, ``value`` is (B, A).

Variants (one class each in ``variants.py``)
- ``gated_attention`` (default): per-agent conv encoder, the gate scales its feature channels
  (Chaplot et al. 2017), parameters shared by every agent, so any fleet size runs; each
  agent has its own LSTM state.
- ``paper``: the paper's centralized model: the agents' views stacked on the channel axis
  (V, V, C*A) times the spatial gate, flatten -> FC 256 -> LSTM 256 -> per-agent logits and
  values (one softmax per agent, one value per agent). Fixed fleet size.
- ``concat``: per-agent conv encoder, a projection of the pooled instruction embedding
  concatenated to the features.
- ``blind``: per-agent conv encoder, no instruction at all (an ablation).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.distributions import Categorical

from findshape_sim.constants import NUM_ACTIONS, NUM_CHANNELS, STILL

from .blocks import TABLE_COLORS, TABLE_SHAPE, TABLE_SHAPES, one_hot_cells, wanted_plane
from .config import GATE_STAGES, PAPER_INPUTS, VARIANTS
from .fast import lstm_sequence
from .variants import Variant, variant_of

__all__ = [
    "GATE_STAGES",
    "TABLE_COLORS",
    "TABLE_SHAPE",
    "TABLE_SHAPES",
    "VARIANTS",
    "FleetPolicy",
    "ModelConfig",
    "count_parameters",
    "one_hot_cells",
    "wanted_plane",
]


@dataclass(frozen=True)
class ModelConfig:
    variant: str = "gated_attention"
    num_agents: int = 3
    view_size: int = 7
    num_channels: int = NUM_CHANNELS
    conv_channels: tuple[int, int] = (16, 32)
    # Where the instruction meets the view. "table" (default): the gate is a (shape, color)
    # table of what is wanted; looked up at every ball and box it gives a "wanted here" plane
    # next to the one-hot planes, then a 1x1 and two 3x3 convolutions. "cells": a 1x1
    # convolution first turns each cell into features, the gate scales those, then the 3x3
    # convolutions. "features" (the first shipped layout, Chaplot et al.'s placement): two 3x3
    # convolutions, then the gate. Only gated_attention uses the gate; for concat and blind
    # "table" is the same network as "cells".
    gate_stage: str = "table"
    cell_channels: int = 32
    hidden: int = 128  # FC and LSTM width
    text_dim: int = 384  # instruction encoder width (pooled embedding for concat)
    concat_dim: int = 32
    paper_hidden: int = 256
    # What the paper variant sees of each view (config.PAPER_INPUTS): its integer "codes"
    # times the spatial gate (as written), one-hot planes times the spatial gate, or one-hot
    # planes and the table gate's wanted plane.
    paper_input: str = "codes"
    # Training aid: a linear head on the LSTM's input that predicts, for every cell of each
    # agent's view, whether it holds an object the instruction asks for (an auxiliary loss
    # that teaches the gate what to look for). Acting never uses it. With the "table" gate
    # the wanted plane itself is that prediction, and no extra head is built.
    target_head: bool = False

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown variant {self.variant!r}; accepted: {', '.join(VARIANTS)}")
        if self.gate_stage not in GATE_STAGES:
            raise ValueError(
                f"unknown gate_stage {self.gate_stage!r}; accepted: {', '.join(GATE_STAGES)}"
            )
        if self.paper_input not in PAPER_INPUTS:
            raise ValueError(
                f"unknown paper_input {self.paper_input!r}; accepted: {', '.join(PAPER_INPUTS)}"
            )
        object.__setattr__(self, "conv_channels", tuple(self.conv_channels))

    @property
    def kind(self) -> Variant:
        """The variant's class (``variants.py``), bound to this config."""
        return variant_of(self)

    @property
    def gate_shape(self) -> tuple[int, ...]:
        """What the language module must produce for this variant (() when unused)."""
        return self.kind.gate_shape

    @property
    def uses_gate(self) -> bool:
        return self.kind.reads == "gate"

    @property
    def uses_table(self) -> bool:
        return self.kind.uses_table

    @property
    def lstm_width(self) -> int:
        return self.kind.lstm_width

    def to_dict(self) -> dict:
        d = asdict(self)
        d["conv_channels"] = list(self.conv_channels)
        return d


class FleetPolicy(nn.Module):
    """The policy network of one ``ModelConfig``. ``fast`` (default) runs the encoder through
    the cell table and the rollout's LSTM through ``fast.lstm_sequence``; ``fast=False`` the
    plain modules (nn.Conv2d on one-hot planes, the nn.LSTMCell loop), the reference the
    tests hold the fast path to. The weights are the same either way."""

    def __init__(self, cfg: ModelConfig, fast: bool = True) -> None:
        super().__init__()
        self.cfg = cfg
        self.fast = fast
        self.variant = variant_of(cfg)
        self.variant.build(self)
        if cfg.target_head and not cfg.uses_table:
            per_row = cfg.num_agents if self.variant.centralized else 1
            self.target_head = nn.Linear(cfg.lstm_width, cfg.view_size**2 * per_row)
        mask = torch.zeros(NUM_ACTIONS, dtype=torch.bool)
        mask[STILL] = True
        self.register_buffer("masked_actions", mask, persistent=False)

    @property
    def gate_shape(self) -> tuple[int, ...]:
        return self.cfg.gate_shape

    def memory_size(self) -> int:
        return 2 * self.cfg.lstm_width

    def initial_memory(self, fleets: int, agents: int | None = None) -> torch.Tensor:
        """Zero LSTM state: (fleets*agents, 2H) per-agent, or (fleets, 2H) for ``paper``."""
        agents = self.cfg.num_agents if agents is None else agents
        return torch.zeros(self.variant.memory_rows(fleets, agents), self.memory_size())

    def features(
        self, obs: torch.Tensor, gate: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The LSTM's input: (B*A, H) per agent, or (B, paper_hidden) for ``paper``, and the
        table gate's wanted plane (B*A, V, V) (None for other layouts). Needs no memory, so a
        whole rollout can be encoded in one call."""
        return self.variant.features(self, obs, gate)

    def heads(self, out: torch.Tensor, b: int, a: int) -> tuple[torch.Tensor, torch.Tensor]:
        """LSTM output -> (action logits (B, A, actions) with "still" masked, value (B, A))."""
        logits = self.actor(out).view(b, a, NUM_ACTIONS)
        value = self.critic(out).view(b, a)
        return logits.masked_fill(self.masked_actions, float("-inf")), value

    def forward(
        self, obs: torch.Tensor, gate: torch.Tensor | None, memory: torch.Tensor
    ) -> tuple[Categorical, torch.Tensor, torch.Tensor]:
        b, a = obs.shape[:2]
        out, memory = self.memory(self.features(obs, gate)[0], memory)
        logits, value = self.heads(out, b, a)
        return _dist(logits), value, memory

    def acting_tables(self, capacity: int):
        """Prepared while the weights stay fixed (a rollout's collection): what ``act_step``
        needs to act on up to ``capacity`` conditions, (weights, ``fast.CellTables``) whose
        ``add(ids, conditions)`` adds them; None where the variant has no such path (then
        use ``forward``)."""
        return self.variant.acting_tables(self, capacity)

    def act_step(
        self, obs: torch.Tensor, gate_of: torch.Tensor, tables, memory: torch.Tensor
    ) -> tuple[Categorical, torch.Tensor, torch.Tensor]:
        """``forward`` without gradients, fleet b acting on condition ``gate_of[b]`` of
        ``acting_tables``: the same result through fewer operations."""
        b, a = obs.shape[:2]
        out, memory = self.memory(self.variant.act_features(self, tables, obs, gate_of), memory)
        logits, value = self.heads(out, b, a)
        return _dist(logits), value, memory

    def forward_sequence(
        self,
        obs: torch.Tensor,
        gate: torch.Tensor | None,
        memory: torch.Tensor,
        keep: torch.Tensor,
    ) -> tuple[Categorical, torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """A rollout at once: ``obs`` (T, B, A, V, V, C), ``gate`` (T, B, ...), ``keep``
        (T, rows) zeroes the memory before step t. Same result as T calls of ``forward``,
        but the encoder and heads run once over all T*B rows; only the LSTM steps in order.
        The fourth output is the target head's logits (T, B, A, V, V), or None without it."""
        t, b, a = obs.shape[:3]
        g = None if gate is None else gate.reshape(t * b, *gate.shape[2:])
        x, wanted = self.features(obs.reshape(t * b, *obs.shape[2:]), g)
        x = x.view(t, memory.shape[0], -1)
        if self.fast:
            outs, memory = lstm_sequence(self.memory.cell, x, memory, keep)
            outs = outs.flatten(0, 1)
        else:
            steps = []
            for step in range(t):
                out, memory = self.memory(x[step], memory * keep[step][:, None])
                steps.append(out)
            outs = torch.cat(steps)
        logits, value = self.heads(outs, t * b, a)
        targets = None
        if self.cfg.target_head:
            v = self.cfg.view_size
            if wanted is not None:  # the table gate's plane is the prediction itself
                targets = torch.logit(wanted.clamp(1e-6, 1 - 1e-6)).view(t, b, a, v, v)
            else:
                targets = self.target_head(x).view(t, b, a, v, v)
        return _dist(logits.view(t, b, a, NUM_ACTIONS)), value.view(t, b, a), memory, targets


def _dist(logits: torch.Tensor) -> Categorical:
    return Categorical(logits=logits, validate_args=False)


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
