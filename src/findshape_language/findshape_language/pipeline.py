"""Instruction text -> gate, with the encoder behind a cache.

Memory discipline (what the original implementation got wrong): the encoder never runs with
gradients per step and nothing produced under autograd is written into a stored buffer.
Rollouts call ``gate``/``gates`` (no grad, numpy out); the training pass calls ``embed`` for
the batch's instructions and runs the gating module *with* grad on those cached token states,
so the graph lives only for one update.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from .cache import EmbeddingCache
from .encoder import TextEncoder, normalize_batch
from .gating import GatingModule, masked_mean


class InstructionGater:
    """Couples a TextEncoder, an EmbeddingCache and a GatingModule."""

    def __init__(self, encoder: TextEncoder, gating: GatingModule, cache_size: int = 1024) -> None:
        if gating.embed_dim != encoder.dim:
            raise ValueError(
                f"gating.embed_dim {gating.embed_dim} != encoder.dim {encoder.dim} "
                f"({encoder.name_or_path})"
            )
        self.encoder = encoder
        self.gating = gating
        self.cache = EmbeddingCache(encoder, maxsize=cache_size)
        self._gates: OrderedDict[str, np.ndarray] = OrderedDict()
        self._gates_version: tuple = ()
        self._lock = threading.Lock()

    def _weights_version(self) -> tuple:
        # In-place updates bump a tensor's version counter; moves and reloads change storage.
        params = (*self.gating.parameters(), *self.gating.buffers())
        return (self.gating.training, *((p.data_ptr(), p._version) for p in params))

    @property
    def gate_shape(self) -> tuple[int, ...]:
        return self.gating.gate_shape

    def _device(self) -> torch.device:
        return next(self.gating.parameters()).device

    def embed(self, texts: Sequence[str]) -> tuple[torch.Tensor, torch.Tensor]:
        """Token states for a training batch, on the gating module's device.

        Frozen encoder: from the cache (no grad). Encoder with trainable top layers: encoded
        fresh with grad, once per distinct text in the batch (cached states would be stale).
        """
        device = self._device()
        if not self.encoder.trainable:
            hidden, mask = self.cache.get_batch(texts)
            return hidden.to(device), mask.to(device)
        keys = normalize_batch(texts)
        distinct = list(dict.fromkeys(keys))
        hidden, mask = self.encoder.encode(distinct, grad=True)
        index = torch.tensor(_positions(keys, distinct), device=hidden.device)
        return hidden[index].to(device), mask[index].to(device)

    def gate_tensor(self, texts: Sequence[str]) -> torch.Tensor:
        """Gates (B, *gate_shape) inside the autograd graph, for the training pass.

        The gating module runs once per *distinct* instruction and the result is indexed out
        to the batch (gradients sum back through the index), so a batch of 200 steps x N worlds
        with a handful of instructions costs a handful of gating passes.
        """
        keys = normalize_batch(texts)
        distinct = list(dict.fromkeys(keys))
        gates = self.gating(*self.embed(distinct))
        if len(distinct) == len(keys):
            return gates
        return gates[torch.tensor(_positions(keys, distinct), device=gates.device)]

    def gates(self, texts: Sequence[str]) -> np.ndarray:
        """Gates (B, *gate_shape) float32 for acting: no grad, encoder output from the cache.

        Computed gates are cached too, per text, and dropped as soon as the gating weights
        change (optimizer step, load_state_dict, .to(device)) or its train/eval mode flips.
        """
        keys = normalize_batch(texts)
        version = self._weights_version()
        with self._lock:
            if version != self._gates_version:
                self._gates.clear()
                self._gates_version = version
            found = {}
            for key in keys:
                if key in self._gates:
                    self._gates.move_to_end(key)
                    found[key] = self._gates[key]
        missing = list(dict.fromkeys(k for k in keys if k not in found))
        if missing:
            hidden, mask = self.cache.get_batch_normalized(missing)
            device = self._device()
            with torch.inference_mode():
                out = self.gating(hidden.to(device), mask.to(device)).float().cpu().numpy()
            with self._lock:
                for key, gate in zip(missing, out, strict=True):
                    found[key] = gate
                    if version == self._gates_version:
                        self._gates[key] = gate
                while len(self._gates) > self.cache.maxsize:
                    self._gates.popitem(last=False)
        return np.stack([found[k] for k in keys])

    def gate(self, text: str) -> np.ndarray:
        """Gate (*gate_shape) float32 of one instruction."""
        return self.gates([text])[0]

    def pooled_embeddings(self, texts: Sequence[str]) -> torch.Tensor:
        """Mean of the real tokens' states (B, D), no grad: the input of a ``concat`` policy."""
        hidden, mask = self.cache.get_batch(texts)
        return masked_mean(hidden, mask)

    def pooled_embedding(self, text: str) -> np.ndarray:
        """Mean of the real tokens' states (D,) float32 of one instruction."""
        return self.pooled_embeddings([text])[0].numpy()

    def config_dict(self) -> dict[str, Any]:
        """Encoder identity + gating config: store beside the gating weights in checkpoints."""
        return {"encoder": self.encoder.config_dict(), "gating": self.gating.config_dict()}


def _positions(keys: list[str], distinct: list[str]) -> list[int]:
    where = {k: i for i, k in enumerate(distinct)}
    return [where[k] for k in keys]
