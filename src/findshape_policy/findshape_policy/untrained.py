"""An untrained checkpoint, for tests and for wiring the node suite before training."""

from __future__ import annotations

from pathlib import Path

import torch

from .checkpoint import save_checkpoint
from .instructed_policy import InstructedPolicy, make_encoder, name_gate
from .model import ModelConfig


def make_untrained_checkpoint(
    path: str | Path,
    variant: str = "gated_attention",
    encoder: str = "tiny-random-bert-0",
    num_agents: int = 3,
    view_size: int = 7,
    seed: int = 0,
    gate_stage: str = "table",
    gating: str = "attention",
    paper_input: str = "codes",
) -> Path:
    """Randomly initialised weights in the real checkpoint format."""
    from findshape_language.gating import token_features

    torch.manual_seed(seed)
    text_encoder = make_encoder(encoder, token_features(gating))
    cfg = ModelConfig(
        variant=variant,
        num_agents=num_agents,
        view_size=view_size,
        text_dim=text_encoder.dim,
        gate_stage=gate_stage,
        paper_input=paper_input,
    )
    model = InstructedPolicy(cfg, gating_kind=gating)
    name_gate(model.gating, text_encoder)
    meta = {
        "model": cfg.to_dict(),
        "gating": model.gating_config(),
        "encoder": encoder,
        "untrained": True,
    }
    return save_checkpoint(path, model.state_dict(), meta)
