"""Acting with a trained ``FleetPolicy`` a few agents at a time, as the policy node does:
``LeanPolicy`` is the model's forward pass without its value head and Categorical, run under
``torch.inference_mode`` with oneDNN off (``plain_kernels``) and one torch thread
(``set_torch_threads``): on a shared 2-core machine torch's default two-thread pool made
``FleetRuntime.act`` cost ~45 ms a call; this path takes ~0.5 ms for 3 agents.
``tests/test_policy_node.py`` holds its logits to ``FleetPolicy``'s."""

from __future__ import annotations

import contextlib

import numpy as np
import torch
from torch.nn.functional import conv2d, linear, relu

from findshape_sim.constants import NUM_ACTIONS, STILL

from .model import _ONEHOT_OFFSETS, ONEHOT_PLANES, FleetPolicy, wanted_plane


def set_torch_threads(threads: int) -> None:
    """One intra-op thread by default: on a shared machine torch's pool of spinning threads
    makes a sub-millisecond forward pass cost tens of milliseconds."""
    torch.set_num_threads(int(threads))
    # RuntimeError: already set, or parallel work already ran in this process
    with contextlib.suppress(RuntimeError):
        torch.set_num_interop_threads(int(threads))


@contextlib.contextmanager
def plain_kernels():
    """oneDNN off for the duration: its conv2d costs twice the plain kernel on 7x7 windows
    (measured 312 vs 120 us for 3 agents). Not ``mkldnn.flags()``, which warns about TF32."""
    mkldnn = torch.backends.mkldnn
    previous = mkldnn.enabled
    mkldnn.enabled = False
    try:
        yield
    finally:
        mkldnn.enabled = previous


class LeanPolicy:
    """``FleetPolicy.forward`` for acting: logits only, a few agents at a time.

    ``set_condition`` once per gate (for ``concat`` the text projection is computed there);
    ``step(obs, memory)`` with obs (n, V, V, C) uint8 and memory (n, 2H) returns
    (logits (n, 5) with "still" masked, new memory). Call under ``torch.inference_mode``.
    """

    def __init__(self, policy: FleetPolicy) -> None:
        self.cfg = cfg = policy.cfg
        self.variant = cfg.variant
        self.width = cfg.lstm_width
        cell = policy.memory.cell
        self.lstm = (cell.weight_ih, cell.weight_hh, cell.bias_ih, cell.bias_hh)
        if self.variant == "paper":
            self.scale = policy.scale.detach()
            self.fc = (policy.fc[0].weight, policy.fc[0].bias)
            self.actor = (policy.actor.weight, policy.actor.bias)
        else:
            conv = policy.encoder.conv
            self.conv = ((conv[0].weight, conv[0].bias), (conv[2].weight, conv[2].bias))
            self.gate_cells = policy.encoder.stage == "cells"
            self.table = policy.encoder.table
            if self.gate_cells:  # a 1x1 convolution is a linear map of each cell's planes
                cells = policy.encoder.cells[0]
                self.cells = (cells.weight.flatten(1), cells.bias)
            self.fc = (policy.fc[0].weight, policy.fc[0].bias)
            self.actor = (
                policy.actor[0].weight,
                policy.actor[0].bias,
                policy.actor[2].weight,
                policy.actor[2].bias,
            )
            self.text_proj = getattr(policy, "text_proj", None)
            self.offsets = torch.tensor(_ONEHOT_OFFSETS, dtype=torch.long)
        self.gate: torch.Tensor | None = None
        self.extra: torch.Tensor | None = None

    def set_condition(self, condition: np.ndarray | None) -> None:
        with torch.inference_mode():
            c = (
                None
                if condition is None
                else torch.from_numpy(np.array(condition, dtype=np.float32))
            )
            if self.variant == "gated_attention":
                self.gate = c[None] if self.table else c.view(1, -1, 1, 1)
            elif self.variant == "paper":
                self.gate = self.scale * c
            elif self.variant == "concat":
                self.extra = self.text_proj(c[None])

    def step(self, obs: torch.Tensor, memory: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h0, c0 = memory[:, : self.width], memory[:, self.width :]
        if self.variant == "paper":
            v = self.cfg.view_size
            x = obs.permute(1, 2, 0, 3).reshape(v, v, -1).float() * self.gate
            x = relu(linear(x.reshape(1, -1), *self.fc))
            h, c = torch.lstm_cell(x, (h0, c0), *self.lstm)
            logits = linear(h, *self.actor).view(-1, NUM_ACTIONS)
        else:
            n, v = obs.shape[0], obs.shape[1]
            idx = obs[..., :4].long() + self.offsets
            planes = torch.zeros(n, v, v, ONEHOT_PLANES)
            planes.scatter_(3, idx, 1.0)
            (w1, b1), (w2, b2) = self.conv
            if self.table:  # the table gate is an extra input plane, not a multiplier
                wanted = wanted_plane(planes.permute(0, 3, 1, 2), self.gate.expand(n, -1, -1))
                planes = torch.cat([planes, wanted[..., None]], 3)
            if self.gate_cells:
                x = relu(linear(planes, *self.cells)).permute(0, 3, 1, 2)
                if self.variant == "gated_attention" and not self.table:
                    x = x * self.gate
                x = relu(conv2d(relu(conv2d(x, w1, b1)), w2, b2))
            else:
                x = relu(conv2d(relu(conv2d(planes.permute(0, 3, 1, 2), w1, b1)), w2, b2))
                if self.variant == "gated_attention":
                    x = x * self.gate
            x = x.flatten(1)
            if self.variant == "concat":
                x = torch.cat([x, self.extra.expand(n, -1)], 1)
            x = relu(linear(x, *self.fc))
            h, c = torch.lstm_cell(x, (h0, c0), *self.lstm)
            a1w, a1b, a2w, a2b = self.actor
            logits = linear(torch.tanh(linear(h, a1w, a1b)), a2w, a2b)
        logits[:, STILL] = float("-inf")
        return logits, torch.cat([h, c], 1)
