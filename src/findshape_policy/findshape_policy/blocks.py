"""Building blocks of the policy networks: observation cells as one-hot planes, the table
gate's "wanted here" plane, the per-agent view encoder and the LSTM memory."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch import nn

from findshape_sim.constants import BALL, BOX, COLOR_NAMES

from .fast import code_tables, table_encoder

if TYPE_CHECKING:
    from .model import ModelConfig

# Observation channels -> one-hot planes: type 0..5, color 0..4, agent_dir 0..4, self 0..1.
# (Agent id and visibility are implied: ids do not matter to a shared policy, and unseen
# cells have type 0.)
ONEHOT_OFFSETS = (0, 6, 11, 16)
ONEHOT_PLANES = 18
# The "table" gate: one entry per (shape, color) of a ball or box, in the order of the planes.
TABLE_SHAPES = (BALL, BOX)
TABLE_COLORS = tuple(range(1, len(COLOR_NAMES)))
TABLE_SHAPE = (len(TABLE_SHAPES), len(TABLE_COLORS))


def one_hot_cells(obs: torch.Tensor) -> torch.Tensor:
    """(M, V, V, C) uint8 -> (M, 18, V, V) float one-hot planes (no gradient needed)."""
    idx = obs[..., :4].long() + torch.tensor(ONEHOT_OFFSETS, device=obs.device)
    planes = torch.zeros(*obs.shape[:3], ONEHOT_PLANES, device=obs.device)
    planes.scatter_(3, idx, 1.0)
    return planes.permute(0, 3, 1, 2)


def wanted_plane(planes: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
    """(M, 18, V, V) one-hot planes and (M, shapes, colors) table gates -> (M, V, V): the
    table's entry at every ball and box, 0 elsewhere."""
    shapes = planes[:, list(TABLE_SHAPES)]
    colors = planes[:, [ONEHOT_OFFSETS[1] + c for c in TABLE_COLORS]]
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
        planes, slot = code_tables(ONEHOT_OFFSETS, TABLE_SHAPES, TABLE_COLORS)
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


def channel_scale(cfg: ModelConfig) -> torch.Tensor:
    """Bring the paper model's raw integer channels to [0, 1] (the original fed them raw)."""
    top = torch.tensor([5.0, 4.0, 4.0, 1.0, float(cfg.num_agents), 1.0])
    return (1.0 / top).repeat(cfg.num_agents)
