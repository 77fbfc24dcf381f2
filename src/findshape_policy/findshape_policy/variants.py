"""The policy variants, one class each: how its network is built and run, what it reads from
an instruction, and how its LSTM memory is laid out. ``FleetPolicy`` holds one; adding a
variant is a class here, registered in ``VARIANT_TYPES`` (and its name in
``config.VARIANTS``, where the flags are checked without torch).

Each variant runs two ways over the same weights: ``features`` through the modules (training
and batched acting), and ``lean_weights`` + ``lean_condition`` + ``lean_step``, the forward
pass without the value head for a few agents at a time (the policy node's; about 0.7x the
modules' time for 3 agents, measured 1.4 vs 2.1 ms under load). The table gate's lean step
goes through a cell table built once per instruction (``fast.CellTables``): 0.96 against 1.51
ms for 3 agents' logits, same load. ``tests/test_policy_node.py`` holds the lean and module
paths to each other for every variant.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import torch
from torch import nn
from torch.nn.functional import conv2d, linear, relu

from findshape_sim.constants import NUM_ACTIONS

from .blocks import (
    ONEHOT_OFFSETS,
    ONEHOT_PLANES,
    TABLE_SHAPE,
    AgentEncoder,
    Memory,
    channel_scale,
    one_hot_cells,
    wanted_plane,
)
from .config import VARIANTS
from .fast import CellTables, acting_encoder, conv_taps, position_major

if TYPE_CHECKING:
    from .model import FleetPolicy, ModelConfig


class Variant:
    """The common interface. ``reads`` is what one instruction gives the policy: "gate" (the
    gating module's output, ``gate_shape``), "embedding" (the mean of the instruction's token
    states) or "nothing"."""

    name: ClassVar[str]
    reads: ClassVar[str] = "nothing"
    centralized: ClassVar[bool] = False  # one memory row per fleet instead of per agent

    def __init__(self, cfg: ModelConfig) -> None:
        self.cfg = cfg

    @property
    def gate_shape(self) -> tuple[int, ...]:
        """What the language module must produce for this variant (() when unused)."""
        return ()

    @property
    def uses_table(self) -> bool:
        """The gate is the (shape, color) table: a reading's table serves as the gate."""
        return False

    @property
    def condition_shape(self) -> tuple[int, ...]:
        """Shape of what one instruction gives the policy (gate, or pooled embedding)."""
        return (0,)

    @property
    def condition_labels(self) -> tuple[str, ...]:
        """Names of the condition's dimensions (the layout of a gating message)."""
        return ("feature",)

    @property
    def lstm_width(self) -> int:
        return self.cfg.hidden

    def memory_rows(self, fleets: int, agents: int) -> int:
        return fleets * agents

    def rows(self, worlds: torch.Tensor, agents: int) -> torch.Tensor:
        """Memory rows of the given worlds (fleets)."""
        return (worlds[:, None] * agents + torch.arange(agents, device=worlds.device)).reshape(-1)

    def pooled(self, hidden: torch.Tensor, mask: torch.Tensor) -> torch.Tensor | None:
        """The condition of a variant without a gating module, from token states."""
        return None

    def build(self, policy: FleetPolicy) -> None:
        raise NotImplementedError

    def features(
        self, policy: FleetPolicy, obs: torch.Tensor, gate: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        raise NotImplementedError

    def acting_tables(self, policy: FleetPolicy, capacity: int):
        """What ``act_features`` needs to act on up to ``capacity`` conditions without
        gradients: (weights, ``fast.CellTables``), conditions added with its ``add``; or None
        where this variant has no such path (its ``features`` serve)."""
        return None

    def act_features(
        self, policy: FleetPolicy, tables, obs: torch.Tensor, gate_of: torch.Tensor
    ) -> torch.Tensor:
        """``features`` without gradients for obs (B, A, V, V, C) whose fleet b acts on
        condition ``gate_of[b]`` of ``acting_tables``: the LSTM's input (B*A, H)."""
        raise NotImplementedError

    def lean_weights(self, policy: FleetPolicy) -> dict:
        raise NotImplementedError

    def lean_condition(self, weights: dict, condition: torch.Tensor | None):
        """What ``lean_step`` needs of one condition, computed once per gate."""
        return None

    def lean_step(
        self, weights: dict, condition, obs: torch.Tensor, memory: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """obs (n, V, V, C) uint8, memory (rows, 2H) -> (logits (n, actions), new memory),
        "still" not yet masked. Call under ``torch.inference_mode``."""
        raise NotImplementedError


def _lstm_weights(policy: FleetPolicy) -> tuple[torch.Tensor, ...]:
    cell = policy.memory.cell
    return (cell.weight_ih, cell.weight_hh, cell.bias_ih, cell.bias_hh)


class PerAgent(Variant):
    """A conv encoder per agent, parameters shared by every agent (any fleet size runs), each
    agent with its own LSTM state. Subclasses say what the instruction adds."""

    def build(self, policy: FleetPolicy) -> None:
        cfg, h = self.cfg, self.cfg.hidden
        policy.encoder = AgentEncoder(cfg)
        self.build_text(policy)
        policy.fc = nn.Sequential(
            nn.Linear(policy.encoder.out_features + self.extra_features(), h), nn.ReLU()
        )
        policy.memory = Memory(h, h)
        policy.actor = nn.Sequential(nn.Linear(h, h), nn.Tanh(), nn.Linear(h, NUM_ACTIONS))
        policy.critic = nn.Sequential(nn.Linear(h, h), nn.Tanh(), nn.Linear(h, 1))

    def build_text(self, policy: FleetPolicy) -> None:
        """Layers of the instruction's own (built before the FC, as the checkpoints were)."""

    def extra_features(self) -> int:
        return 0

    def encoder_gate(self, gate: torch.Tensor | None, b: int, a: int) -> torch.Tensor | None:
        return None

    def extra(self, policy: FleetPolicy, gate: torch.Tensor, a: int) -> torch.Tensor | None:
        return None

    def features(self, policy, obs, gate):
        b, a = obs.shape[:2]
        g = self.encoder_gate(gate, b, a)
        feat, wanted = policy.encoder(obs.reshape(b * a, *obs.shape[2:]), g, fast=policy.fast)
        more = self.extra(policy, gate, a)
        if more is not None:
            feat = torch.cat([feat, more], 1)
        return policy.fc(feat), wanted

    def lean_weights(self, policy):
        conv = policy.encoder.conv
        w = {
            "lstm": _lstm_weights(policy),
            "conv": ((conv[0].weight, conv[0].bias), (conv[2].weight, conv[2].bias)),
            "gate_cells": policy.encoder.stage == "cells",
            "fc": (policy.fc[0].weight, policy.fc[0].bias),
            "actor": (
                policy.actor[0].weight,
                policy.actor[0].bias,
                policy.actor[2].weight,
                policy.actor[2].bias,
            ),
            "text_proj": getattr(policy, "text_proj", None),
            "offsets": torch.tensor(ONEHOT_OFFSETS, dtype=torch.long),
        }
        if w["gate_cells"]:  # a 1x1 convolution is a linear map of each cell's planes
            cells = policy.encoder.cells[0]
            w["cells"] = (cells.weight.flatten(1), cells.bias)
        return w

    def lean_planes(self, planes: torch.Tensor, condition) -> torch.Tensor:
        return planes

    def lean_scale(self, x: torch.Tensor, condition, stage: str) -> torch.Tensor:
        """The gate's product where ``stage`` ("cells" or "features") is its place."""
        return x

    def lean_extra(self, x: torch.Tensor, condition) -> torch.Tensor:
        return x

    def lean_step(self, weights, condition, obs, memory):
        n, v = obs.shape[0], obs.shape[1]
        idx = obs[..., :4].long() + weights["offsets"]
        planes = torch.zeros(n, v, v, ONEHOT_PLANES)
        planes.scatter_(3, idx, 1.0)
        planes = self.lean_planes(planes, condition)
        (w1, b1), (w2, b2) = weights["conv"]
        if weights["gate_cells"]:
            x = relu(linear(planes, *weights["cells"])).permute(0, 3, 1, 2)
            x = self.lean_scale(x, condition, "cells")
            x = relu(conv2d(relu(conv2d(x, w1, b1)), w2, b2))
        else:
            x = relu(conv2d(relu(conv2d(planes.permute(0, 3, 1, 2), w1, b1)), w2, b2))
            x = self.lean_scale(x, condition, "features")
        x = self.lean_extra(x.flatten(1), condition)
        return self.lean_memory_and_actor(weights, relu(linear(x, *weights["fc"])), memory)

    def lean_memory_and_actor(
        self, weights: dict, x: torch.Tensor, memory: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The FC's output x -> LSTM -> actor: (logits, new memory)."""
        width = self.cfg.hidden
        h, c = torch.lstm_cell(x, (memory[:, :width], memory[:, width:]), *weights["lstm"])
        a1w, a1b, a2w, a2b = weights["actor"]
        logits = linear(torch.tanh(linear(h, a1w, a1b)), a2w, a2b)
        return logits, torch.cat([h, c], 1)


class GatedAttention(PerAgent):
    """The instruction's gate meets each agent's view where ``gate_stage`` says: "table" (a
    "wanted here" plane from the (shape, color) table), "cells" (it scales the 1x1
    convolution's features) or "features" (it scales the 3x3 convolutions' output)."""

    name = "gated_attention"
    reads = "gate"

    @property
    def gate_shape(self):
        cfg = self.cfg
        if cfg.gate_stage == "table":
            return TABLE_SHAPE
        return (cfg.cell_channels if cfg.gate_stage == "cells" else cfg.conv_channels[-1],)

    @property
    def uses_table(self):
        return self.cfg.gate_stage == "table"

    @property
    def condition_shape(self):
        return self.gate_shape

    @property
    def condition_labels(self):
        return ("shape", "color") if self.uses_table else ("feature",)

    def encoder_gate(self, gate, b, a):
        return gate.repeat_interleave(a, dim=0) if gate.shape[0] == b else gate

    def _acting_weights(self, policy) -> dict:
        """The weights of fast.acting_encoder and the FC after it (docs in fast.py)."""
        enc, fc = policy.encoder, policy.fc[0]
        conv1, conv2 = enc.conv[0], enc.conv[2]
        return {
            "cells": (enc.cells[0].weight.flatten(1), enc.cells[0].bias),
            "conv1": (conv1.weight, conv1.bias),
            "codes": (enc.code_planes, enc.code_slot),
            "conv2": (conv_taps(conv2.weight), conv2.bias),
            "fc": (position_major(fc.weight, conv2.out_channels), fc.bias),
        }

    def _acting_fc(self, a: dict, tables, obs: torch.Tensor, gate_of) -> torch.Tensor:
        x = acting_encoder(obs, tables, gate_of, a["conv1"][1], *a["conv2"])
        return relu(linear(x, *a["fc"]))

    def acting_tables(self, policy, capacity):
        if not (self.uses_table and policy.fast):
            return None
        a = self._acting_weights(policy)
        return a, CellTables(a["cells"], a["conv1"][0], *a["codes"], capacity)

    def act_features(self, policy, tables, obs, gate_of):
        a, cell_tables = tables
        b, agents = obs.shape[:2]
        views = obs.reshape(b * agents, *obs.shape[2:])
        return self._acting_fc(a, cell_tables, views, gate_of.repeat_interleave(agents))

    def lean_weights(self, policy):
        w = super().lean_weights(policy)
        if self.uses_table:
            w["acting"] = self._acting_weights(policy)
        return w

    def lean_condition(self, weights, condition):
        if not self.uses_table:
            return condition.view(1, -1, 1, 1)
        a = weights["acting"]
        tables = CellTables(a["cells"], a["conv1"][0], *a["codes"], 1)
        tables.add(torch.zeros(1, dtype=torch.long), condition[None])
        return tables

    def lean_step(self, weights, condition, obs, memory):
        if not self.uses_table:
            return super().lean_step(weights, condition, obs, memory)
        x = self._acting_fc(weights["acting"], condition, obs, None)
        return self.lean_memory_and_actor(weights, x, memory)

    def lean_scale(self, x, condition, stage):
        if self.uses_table or stage != ("cells" if self.cfg.gate_stage == "cells" else "features"):
            return x
        return x * condition


class Concat(PerAgent):
    """A projection of the pooled instruction embedding concatenated to the view features."""

    name = "concat"
    reads = "embedding"

    @property
    def condition_shape(self):
        return (self.cfg.text_dim,)

    @property
    def condition_labels(self):
        return ("embedding",)

    def pooled(self, hidden, mask):
        m = mask.to(hidden.dtype).unsqueeze(-1)
        return (hidden * m).sum(1) / m.sum(1).clamp(min=1.0)

    def build_text(self, policy):
        policy.text_proj = nn.Sequential(
            nn.Linear(self.cfg.text_dim, self.cfg.concat_dim), nn.ReLU()
        )

    def extra_features(self):
        return self.cfg.concat_dim

    def extra(self, policy, gate, a):
        return policy.text_proj(gate).repeat_interleave(a, dim=0)

    def lean_condition(self, weights, condition):
        return weights["text_proj"](condition[None])

    def lean_extra(self, x, condition):
        return torch.cat([x, condition.expand(x.shape[0], -1)], 1)


class Blind(PerAgent):
    """No instruction at all (an ablation)."""

    name = "blind"


class Paper(Variant):
    """The paper's centralized model: the agents' views stacked on the channel axis
    (V, V, C*A) times the spatial gate, flatten -> FC 256 -> LSTM 256 -> per-agent logits and
    values. Fixed fleet size; one memory row per fleet.

    ``paper_input`` says what is stacked: "codes" (as written: the 6 integer channels, scaled
    to [0, 1]), "onehot" (the 18 one-hot planes, so the spatial gate can weigh "red" apart
    from "blue"), or "table" (the one-hot planes and the table gate's "wanted here" plane, no
    spatial gate)."""

    name = "paper"
    reads = "gate"
    centralized = True

    @property
    def planes(self) -> int:
        """Channels stacked per agent."""
        return {"codes": self.cfg.num_channels, "onehot": ONEHOT_PLANES}.get(
            self.cfg.paper_input, ONEHOT_PLANES + 1
        )

    @property
    def uses_table(self):
        return self.cfg.paper_input == "table"

    @property
    def gate_shape(self):
        if self.uses_table:
            return TABLE_SHAPE
        cfg = self.cfg
        return (cfg.view_size, cfg.view_size, self.planes * cfg.num_agents)

    @property
    def condition_shape(self):
        return self.gate_shape

    @property
    def condition_labels(self):
        return ("shape", "color") if self.uses_table else ("row", "col", "channel")

    @property
    def lstm_width(self):
        return self.cfg.paper_hidden

    def memory_rows(self, fleets, agents):
        return fleets

    def rows(self, worlds, agents):
        return worlds

    def build(self, policy):
        cfg = self.cfg
        stacked = cfg.view_size**2 * self.planes * cfg.num_agents
        policy.scale = nn.Parameter(channel_scale(cfg), requires_grad=False)
        policy.fc = nn.Sequential(nn.Linear(stacked, cfg.paper_hidden), nn.ReLU())
        policy.memory = Memory(cfg.paper_hidden, cfg.paper_hidden)
        policy.actor = nn.Linear(cfg.paper_hidden, cfg.num_agents * NUM_ACTIONS)
        policy.critic = nn.Linear(cfg.paper_hidden, cfg.num_agents)

    def stacked(
        self, obs: torch.Tensor, gate: torch.Tensor, scale: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """(B, A, V, V, C) observations and (B, *gate_shape) gates -> the FC's input
        (B, V*V*planes*A), agent-major on the channel axis, and the wanted plane
        (B*A, V, V) for "table" (else None)."""
        b, a, v = obs.shape[0], obs.shape[1], obs.shape[2]
        if self.cfg.paper_input == "codes":
            x = obs.permute(0, 2, 3, 1, 4).reshape(b, v, v, -1).float() * scale
            return (x * gate).reshape(b, -1), None
        planes = one_hot_cells(obs.reshape(b * a, *obs.shape[2:]))  # (B*A, 18, V, V)
        wanted = None
        if self.uses_table:
            wanted = wanted_plane(planes, gate.repeat_interleave(a, dim=0))
            planes = torch.cat([planes, wanted[:, None]], 1)
        x = planes.view(b, a, -1, v, v).permute(0, 3, 4, 1, 2).reshape(b, v, v, -1)
        if not self.uses_table:
            x = x * gate
        return x.reshape(b, -1), wanted

    def features(self, policy, obs, gate):
        a = obs.shape[1]
        if a != self.cfg.num_agents:
            raise ValueError(f"the paper model was built for {self.cfg.num_agents} agents")
        x, wanted = self.stacked(obs, gate, policy.scale)
        return policy.fc(x), wanted

    def lean_weights(self, policy):
        return {
            "lstm": _lstm_weights(policy),
            "scale": policy.scale.detach(),
            "fc": (policy.fc[0].weight, policy.fc[0].bias),
            "actor": (policy.actor.weight, policy.actor.bias),
        }

    def lean_condition(self, weights, condition):
        return condition[None]

    def lean_step(self, weights, condition, obs, memory):
        width = self.cfg.paper_hidden
        h0, c0 = memory[:, :width], memory[:, width:]
        x, _ = self.stacked(obs[None], condition, weights["scale"])
        x = relu(linear(x, *weights["fc"]))
        h, c = torch.lstm_cell(x, (h0, c0), *weights["lstm"])
        logits = linear(h, *weights["actor"]).view(-1, NUM_ACTIONS)
        return logits, torch.cat([h, c], 1)


VARIANT_TYPES: dict[str, type[Variant]] = {
    v.name: v for v in (GatedAttention, Paper, Concat, Blind)
}
if tuple(VARIANT_TYPES) != VARIANTS:  # config.VARIANTS names them for torch-free flag checks
    raise ImportError(f"variants {tuple(VARIANT_TYPES)} differ from config.VARIANTS {VARIANTS}")


def variant_of(cfg: ModelConfig) -> Variant:
    """The variant a ``ModelConfig`` names."""
    return VARIANT_TYPES[cfg.variant](cfg)
