"""Policy networks: observation encoder -> instruction gating -> FC -> LSTM -> value + logits.

Interface in the torch-ac spirit::

    dist, value, memory = model(obs, gate, memory)

``obs`` is (B, A, V, V, C) uint8 (B fleets of A agents), ``gate`` is what the instruction
gives each fleet (B, *model.gate_shape) — or (B, E) pooled instruction embeddings for the
``concat`` variant, ignored by ``blind`` — and ``memory`` the LSTM state. ``dist`` is a
Categorical over each agent's actions with "still" masked out, ``value`` is (B, A).

Variants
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

from findshape_sim.constants import BALL, BOX, COLOR_NAMES, NUM_ACTIONS, NUM_CHANNELS, STILL

from .config import GATE_STAGES, VARIANTS
from .fast import code_tables, lstm_sequence, table_encoder

# Observation channels -> one-hot planes: type 0..5, color 0..4, agent_dir 0..4, self 0..1.
# (Agent id and visibility are implied: ids do not matter to a shared policy, and unseen
# cells have type 0.)
_ONEHOT_OFFSETS = (0, 6, 11, 16)
ONEHOT_PLANES = 18
# The "table" gate: one entry per (shape, color) of a ball or box, in the order of the planes.
TABLE_SHAPES = (BALL, BOX)
TABLE_COLORS = tuple(range(1, len(COLOR_NAMES)))
TABLE_SHAPE = (len(TABLE_SHAPES), len(TABLE_COLORS))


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
        object.__setattr__(self, "conv_channels", tuple(self.conv_channels))

    @property
    def gate_shape(self) -> tuple[int, ...]:
        """What the language module must produce for this variant (() when unused)."""
        if self.variant == "gated_attention":
            if self.gate_stage == "table":
                return TABLE_SHAPE
            return (self.cell_channels if self.gate_stage == "cells" else self.conv_channels[-1],)
        if self.variant == "paper":
            return (self.view_size, self.view_size, self.num_channels * self.num_agents)
        return ()

    @property
    def uses_gate(self) -> bool:
        return self.variant in ("gated_attention", "paper")

    @property
    def uses_table(self) -> bool:
        return self.variant == "gated_attention" and self.gate_stage == "table"

    @property
    def lstm_width(self) -> int:
        return self.paper_hidden if self.variant == "paper" else self.hidden

    def to_dict(self) -> dict:
        d = asdict(self)
        d["conv_channels"] = list(self.conv_channels)
        return d


def one_hot_cells(obs: torch.Tensor) -> torch.Tensor:
    """(M, V, V, C) uint8 -> (M, 18, V, V) float one-hot planes (no gradient needed)."""
    idx = obs[..., :4].long() + torch.tensor(_ONEHOT_OFFSETS, device=obs.device)
    planes = torch.zeros(*obs.shape[:3], ONEHOT_PLANES, device=obs.device)
    planes.scatter_(3, idx, 1.0)
    return planes.permute(0, 3, 1, 2)


def wanted_plane(planes: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
    """(M, 18, V, V) one-hot planes and (M, shapes, colors) table gates -> (M, V, V): the
    table's entry at every ball and box, 0 elsewhere."""
    shapes = planes[:, list(TABLE_SHAPES)]
    colors = planes[:, [_ONEHOT_OFFSETS[1] + c for c in TABLE_COLORS]]
    return torch.einsum("msvw,mcvw,msc->mvw", shapes, colors, table)


class AgentEncoder(nn.Module):
    """One agent's view -> features, with the gate (if any) applied where ``gate_stage``
    says: ``forward(obs, gate)`` -> ((M, out_features), the wanted plane (M, V, V) of the
    table gate, or None for the other layouts).

    ``fast=True`` computes the "cells" layout (the table gate's, and concat's and blind's)
    through the cell table (``fast.table_encoder``): the same function as the plain
    convolutions on one-hot planes, which ``fast=False`` runs."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        c1, c2 = cfg.conv_channels
        self.stage = "cells" if cfg.gate_stage == "table" else cfg.gate_stage
        self.table = cfg.uses_table
        if self.stage == "cells":
            k = cfg.cell_channels
            planes = ONEHOT_PLANES + int(self.table)
            self.cells = nn.Sequential(nn.Conv2d(planes, k, 1), nn.ReLU())
            first = k
        else:
            first = ONEHOT_PLANES
        self.conv = nn.Sequential(
            nn.Conv2d(first, c1, 3), nn.ReLU(), nn.Conv2d(c1, c2, 3), nn.ReLU()
        )
        self.out_features = c2 * (cfg.view_size - 4) ** 2
        planes, slot = code_tables(_ONEHOT_OFFSETS, TABLE_SHAPES, TABLE_COLORS)
        self.register_buffer("code_planes", planes, persistent=False)
        self.register_buffer("code_slot", slot, persistent=False)

    def forward(
        self, obs: torch.Tensor, gate: torch.Tensor | None = None, fast: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        simple = self.stage == "cells" and (self.table or gate is None)  # no multiplier
        if fast and simple and self.cells[0].weight.dtype == torch.float32:
            conv = self.conv
            tables = (self.code_planes, self.code_slot)
            return table_encoder(obs, gate, self.cells[0], conv[0], conv[2], *tables)
        x = one_hot_cells(obs)
        wanted = None
        if self.table:  # the table gate enters as an input plane, not as a multiplier
            wanted = wanted_plane(x, gate)
            x, gate = torch.cat([x, wanted[:, None]], 1), None
        if self.stage == "cells":
            x = self.cells(x)
            x = x if gate is None else x * gate[:, :, None, None]
            return self.conv(x).flatten(1), wanted
        x = self.conv(x)
        return (x if gate is None else x * gate[:, :, None, None]).flatten(1), wanted


class Memory(nn.Module):
    """LSTM cell whose state is one (M, 2*H) tensor (h and c side by side)."""

    def __init__(self, inputs: int, width: int) -> None:
        super().__init__()
        self.width = width
        self.cell = nn.LSTMCell(inputs, width)

    def forward(self, x: torch.Tensor, memory: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h, c = self.cell(x, (memory[:, : self.width], memory[:, self.width :]))
        return h, torch.cat([h, c], dim=1)


class FleetPolicy(nn.Module):
    """The policy network of one ``ModelConfig``. ``fast`` (default) runs the encoder through
    the cell table and the rollout's LSTM through ``fast.lstm_sequence``; ``fast=False`` the
    plain modules (nn.Conv2d on one-hot planes, the nn.LSTMCell loop), the reference the
    tests hold the fast path to. The weights are the same either way."""

    def __init__(self, cfg: ModelConfig, fast: bool = True) -> None:
        super().__init__()
        self.cfg = cfg
        self.fast = fast
        h = cfg.hidden
        if cfg.variant == "paper":
            stacked = cfg.view_size**2 * cfg.num_channels * cfg.num_agents
            self.scale = nn.Parameter(_channel_scale(cfg), requires_grad=False)
            self.fc = nn.Sequential(nn.Linear(stacked, cfg.paper_hidden), nn.ReLU())
            self.memory = Memory(cfg.paper_hidden, cfg.paper_hidden)
            self.actor = nn.Linear(cfg.paper_hidden, cfg.num_agents * NUM_ACTIONS)
            self.critic = nn.Linear(cfg.paper_hidden, cfg.num_agents)
        else:
            self.encoder = AgentEncoder(cfg)
            extra = cfg.concat_dim if cfg.variant == "concat" else 0
            if cfg.variant == "concat":
                self.text_proj = nn.Sequential(nn.Linear(cfg.text_dim, cfg.concat_dim), nn.ReLU())
            self.fc = nn.Sequential(nn.Linear(self.encoder.out_features + extra, h), nn.ReLU())
            self.memory = Memory(h, h)
            self.actor = nn.Sequential(nn.Linear(h, h), nn.Tanh(), nn.Linear(h, NUM_ACTIONS))
            self.critic = nn.Sequential(nn.Linear(h, h), nn.Tanh(), nn.Linear(h, 1))
        if cfg.target_head and not cfg.uses_table:
            per_row = cfg.num_agents if cfg.variant == "paper" else 1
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
        rows = fleets if self.cfg.variant == "paper" else fleets * agents
        return torch.zeros(rows, self.memory_size())

    def features(
        self, obs: torch.Tensor, gate: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The LSTM's input: (B*A, H) per agent, or (B, paper_hidden) for ``paper``, and the
        table gate's wanted plane (B*A, V, V) (None for other layouts). Needs no memory, so a
        whole rollout can be encoded in one call."""
        b, a = obs.shape[:2]
        if self.cfg.variant == "paper":
            if a != self.cfg.num_agents:
                raise ValueError(f"the paper model was built for {self.cfg.num_agents} agents")
            # (B, A, V, V, C) -> (B, V, V, A*C): agent-major on the channel axis.
            x = obs.permute(0, 2, 3, 1, 4).reshape(b, *self.cfg.gate_shape).float() * self.scale
            return self.fc((x * gate).reshape(b, -1)), None
        g = None
        if self.cfg.variant == "gated_attention":
            g = gate.repeat_interleave(a, dim=0) if gate.shape[0] == b else gate
        feat, wanted = self.encoder(obs.reshape(b * a, *obs.shape[2:]), g, fast=self.fast)
        if self.cfg.variant == "concat":
            feat = torch.cat([feat, self.text_proj(gate).repeat_interleave(a, dim=0)], 1)
        return self.fc(feat), wanted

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


def _channel_scale(cfg: ModelConfig) -> torch.Tensor:
    """Bring the paper model's raw integer channels to [0, 1] (the original fed them raw)."""
    top = torch.tensor([5.0, 4.0, 4.0, 1.0, float(cfg.num_agents), 1.0])
    return (1.0 / top).repeat(cfg.num_agents)


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
