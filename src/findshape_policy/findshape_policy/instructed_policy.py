"""The trainable whole: the language gating module and the policy network side by side.

The text encoder is frozen and stays outside: its token states are computed once per distinct
instruction and cached; the gating module turns them into gates inside the autograd graph,
so gradients from the policy loss reach it.
"""

from __future__ import annotations

import torch
from torch import nn

from .model import FleetPolicy, ModelConfig


def make_encoder(spec: str | None = "default", features: str = "contextual"):
    """The text encoder a checkpoint names: "default" (the bundled all-MiniLM-L6-v2),
    "tiny-random-<bert|distilbert>-<seed>" (a tiny random model for tests), or any Hugging
    Face name or local path; ``features`` as the checkpoint's gate needs them."""
    from findshape_language.encoder import TextEncoder

    if spec in (None, "", "default"):
        return TextEncoder(None, features=features)
    if spec.startswith("tiny-random-"):
        _, _, kind, seed = spec.split("-", 3)
        return TextEncoder.tiny_random(seed=int(seed), kind=kind, features=features)
    return TextEncoder(spec, features=features)


def build_gating(model_config: ModelConfig, gating_config: dict | None, kind: str = "attention"):
    """The language module's gating network for this policy variant, or None: rebuilt from
    ``gating_config`` when given, else a new one of ``kind`` ("attention": the paper's
    GatingModule; "binding": a BindingGate, which needs the table gate and "bound" token
    features, i.e. text_dim twice the encoder's width)."""
    if not model_config.uses_gate:
        return None
    from findshape_language.gating import (
        BindingGate,
        GatingModule,
        gating_from_config,
        token_features,
    )

    if gating_config is not None:
        return gating_from_config(gating_config)
    if token_features(kind) == "bound":  # also refuses an unknown kind, naming the accepted
        if not model_config.uses_table:
            raise ValueError("the binding gate needs variant gated_attention with gate_stage table")
        return BindingGate(model_config.text_dim // 2, model_config.gate_shape)
    return GatingModule(model_config.text_dim, model_config.gate_shape)


def name_gate(gating, encoder) -> None:
    """Give a new BindingGate the word vectors of its classes' names from ``encoder``
    (other gates have no names: nothing to do)."""
    from findshape_language.gating import BINDING_NAME_WORDS, BindingGate

    if isinstance(gating, BindingGate):
        gating.set_names(encoder.word_vectors(BINDING_NAME_WORDS).to(gating.names.device))


class InstructedPolicy(nn.Module):
    def __init__(
        self,
        model_config: ModelConfig,
        gating_config: dict | None = None,
        gating_kind: str = "attention",
    ) -> None:
        super().__init__()
        self.config = model_config
        self.policy = FleetPolicy(model_config)
        self.gating = build_gating(model_config, gating_config, gating_kind)

    def conditioning(self, hidden: torch.Tensor, mask: torch.Tensor) -> torch.Tensor | None:
        """Per-instruction conditioning from token states (K, L, D) and mask (K, L): the gate
        (K, *gate_shape), or for ``concat`` the mean of the real tokens (K, D)."""
        if self.gating is not None:
            return self.gating(hidden, mask)
        return self.policy.variant.pooled(hidden, mask)

    def conditioning_of(
        self, hidden: torch.Tensor, mask: torch.Tensor, tasks: torch.Tensor
    ) -> tuple[torch.Tensor | None, torch.Tensor]:
        """Conditioning for the distinct instructions among ``tasks`` (indices into the token
        states ``hidden``, ``mask``), and each entry's row among them. Only the instructions
        in play are run through the gating module: attention over every instruction of the
        set each minibatch would cost more than the policy itself."""
        unique, inverse = torch.unique(tasks, return_inverse=True)
        mask = mask[unique]
        length = int(mask.sum(1).max())
        return self.conditioning(hidden[unique, :length], mask[:, :length]), inverse

    def gating_config(self) -> dict | None:
        return None if self.gating is None else self.gating.config_dict()


class GateTable:
    """Conditioning of each instruction, computed (without gradients) on first use and kept
    for one rollout, during which the gating weights do not change."""

    def __init__(self, model: InstructedPolicy, hidden: torch.Tensor, mask: torch.Tensor) -> None:
        self.model, self.hidden, self.mask = model, hidden, mask
        self.rows: torch.Tensor | None = None
        self.known = torch.zeros(len(hidden), dtype=torch.bool, device=hidden.device)

    @torch.no_grad()
    def __getitem__(self, tasks: torch.Tensor) -> torch.Tensor | None:
        known = self.known[tasks]
        if not bool(known.all()):  # (a unique of nothing cost 1 ms of a 10 ms collection step)
            missing = torch.unique(tasks[~known])
            cond, _ = self.model.conditioning_of(self.hidden, self.mask, missing)
            if cond is None:
                return None
            if self.rows is None:
                self.rows = cond.new_zeros((len(self.known), *cond.shape[1:]))
            self.rows[missing] = cond
            self.known[missing] = True
        return None if self.rows is None else self.rows[tasks]
