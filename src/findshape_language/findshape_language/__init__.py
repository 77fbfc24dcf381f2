"""Language side of FindShape Fleet: the reader (text -> a Reading: a task or a refusal),
its text encoder and word tagger, and the gating modules the policy trains with.

Importing this package does not import torch or transformers; each name loads its submodule
on first access (``from findshape_language import TextEncoder`` imports torch then).
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "MAX_CHARS": "text",
    "EncoderNotFoundError": "text",
    "InstructionTextError": "text",
    "normalize_instruction": "text",
    "TextEncoder": "encoder",
    "default_model_path": "encoder",
    "tiny_encoder_config": "encoder",
    "tiny_tokenizer": "encoder",
    "EmbeddingCache": "cache",
    "GatingModule": "gating",
    "masked_mean": "gating",
    "InstructionGater": "pipeline",
    "Reader": "reader",
    "load_reader": "reader",
    "InstructionError": "grammar",
    "Task": "grammar",
    "parse_instruction": "grammar",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
