"""Bounded LRU cache of encoder outputs, keyed by the normalised instruction text.

The instruction is constant within an episode and there are few distinct ones, so the encoder
runs once per distinct instruction; rollouts, training batches and the language node read
token states from here, never from the encoder per step. Entries are detached CPU tensors
trimmed to the instruction's real length (no padding, no autograd history), so nothing cached
can keep a graph or a padded batch alive.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any, Protocol

import torch

from .encoder import normalize_batch
from .text import InstructionTextError, normalize_instruction


class _Encoder(Protocol):
    def encode(
        self, texts: Sequence[str], grad: bool | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]: ...


class EmbeddingCache:
    """text -> (hidden (L, D) float32, mask (L,) bool) with LRU eviction past ``maxsize``."""

    def __init__(self, encoder: _Encoder, maxsize: int = 1024) -> None:
        if maxsize < 1:
            raise ValueError(f"maxsize must be >= 1, got {maxsize}")
        self.encoder = encoder
        self.maxsize = maxsize
        self.hits = 0
        self.misses = 0
        self._store: OrderedDict[str, torch.Tensor] = OrderedDict()
        self._lock = threading.Lock()  # the language node may call from several callbacks

    def __len__(self) -> int:
        return len(self._store)

    def __contains__(self, text: object) -> bool:
        try:
            return normalize_instruction(text) in self._store
        except InstructionTextError:
            return False

    def clear(self) -> None:
        with self._lock:
            self._store.clear()

    def info(self) -> dict[str, Any]:
        return {"hits": self.hits, "misses": self.misses, "size": len(self), "max": self.maxsize}

    def get(self, text: str) -> tuple[torch.Tensor, torch.Tensor]:
        """Token states of one instruction: hidden (L, D), mask (L,) (all True)."""
        (hidden,) = self._lookup(normalize_batch([text]))
        return hidden, torch.ones(hidden.shape[0], dtype=torch.bool)

    def get_batch(self, texts: Sequence[str]) -> tuple[torch.Tensor, torch.Tensor]:
        """Padded batch: hidden (B, Lmax, D) zero-padded, mask (B, Lmax) True on real tokens."""
        return self.get_batch_normalized(normalize_batch(texts))

    def get_batch_normalized(self, keys: list[str]) -> tuple[torch.Tensor, torch.Tensor]:
        """get_batch for texts already through normalize_instruction (skips a second pass)."""
        states = self._lookup(keys)
        longest = max(s.shape[0] for s in states)
        hidden = states[0].new_zeros(len(states), longest, states[0].shape[1])
        mask = torch.zeros(len(states), longest, dtype=torch.bool)
        for i, s in enumerate(states):
            hidden[i, : s.shape[0]] = s
            mask[i, : s.shape[0]] = True
        return hidden, mask

    def _lookup(self, keys: list[str]) -> list[torch.Tensor]:
        found: dict[str, torch.Tensor] = {}
        with self._lock:
            for key in keys:
                if key in self._store:
                    self._store.move_to_end(key)
                    found[key] = self._store[key]
            missing = list(dict.fromkeys(k for k in keys if k not in found))
            self.hits += len(keys) - len(missing)  # a repeat within the batch counts as a hit
            self.misses += len(missing)
        if missing:  # one encoder call for all distinct misses, outside the lock
            hidden, mask = self.encoder.encode(missing, grad=False)
            with self._lock:
                for i, key in enumerate(missing):
                    entry = hidden[i][mask[i]].detach().to("cpu", torch.float32)  # a copy
                    found[key] = entry
                    self._store[key] = entry
                    self._store.move_to_end(key)
                while len(self._store) > self.maxsize:
                    self._store.popitem(last=False)
        return [found[k] for k in keys]
