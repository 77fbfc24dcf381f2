"""Acting with a trained ``FleetPolicy``: the one acting path, used by the policy node, the
evaluation actor (``actor.py``), the training figures and the benchmarks.

``FleetActing`` keeps the LSTM memory of some fleets and chooses actions (greedy, or sampled
with its own generator). Two forward passes over the same weights:

- ``step(obs, cond)`` / ``act(obs, cond)``: the model's own forward, many fleets at once
  (batched worlds: evaluation, training figures);
- ``set_condition(cond)`` + ``act_agents(obs, agents)``: the variant's lean forward (no value
  head, no Categorical) for some agents of fleet 0, under ``torch.inference_mode`` with
  oneDNN off (``plain_kernels``), as the policy node acts. With one torch thread
  (``set_torch_threads``) it takes ~0.5 ms for 3 agents on the development machine; torch's
  default two-thread pool made a call cost ~45 ms there.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence

import numpy as np
import torch

from .model import FleetPolicy


def set_torch_threads(threads: int) -> None:
    """One intra-op thread by default: on a shared machine torch's pool of spinning threads
    makes a sub-millisecond forward pass cost tens of milliseconds."""
    torch.set_num_threads(int(threads))
    # RuntimeError: already set, or parallel work already ran in this process
    with contextlib.suppress(RuntimeError):
        torch.set_num_interop_threads(int(threads))


@contextlib.contextmanager
def plain_kernels() -> Iterator[None]:
    """oneDNN off for the duration: its conv2d costs twice the plain kernel on 7x7 windows
    (measured 312 vs 120 us for 3 agents). Not ``mkldnn.flags()``, which warns about TF32."""
    mkldnn = torch.backends.mkldnn
    previous = mkldnn.enabled
    mkldnn.enabled = False
    try:
        yield
    finally:
        mkldnn.enabled = previous


class FleetActing:
    """Memory and choice of ``fleets`` fleets of ``agents`` agents acting with ``policy``:
    one memory row per agent, or per fleet for a centralized variant (``paper``)."""

    def __init__(
        self,
        policy: FleetPolicy,
        fleets: int,
        agents: int,
        greedy: bool = False,
        seed: int = 0,
        device: torch.device | str = "cpu",
    ) -> None:
        self.policy = policy
        self.variant = policy.variant
        self.agents = agents
        self.greedy = greedy
        self.generator = torch.Generator().manual_seed(seed)
        self.memory = policy.initial_memory(fleets, agents).to(device)
        self._lean: dict | None = None
        self._lean_condition = None

    # ------------------------------------------------------------------ memory
    def reset(self, fleets: np.ndarray | torch.Tensor | None = None) -> None:
        """Zero the memory of these fleets (all when None)."""
        if fleets is None:
            self.memory.zero_()
            return
        worlds = torch.as_tensor(np.asarray(fleets, dtype=np.int64), device=self.memory.device)
        self.memory[self.variant.rows(worlds, self.agents)] = 0.0

    def reset_agents(self, agents: Sequence[int] | None = None) -> None:
        """Zero these agents' memory in fleet 0 (all of it for a centralized variant)."""
        if agents is None or self.variant.centralized:
            self.memory.zero_()
        else:
            self.memory[list(agents)] = 0.0

    # ------------------------------------------------------------------ choice
    def choose(self, probs: torch.Tensor, greedy_by: torch.Tensor | None = None) -> torch.Tensor:
        """Actions (...) from probabilities (..., actions): the most likely (of ``greedy_by``
        when given: the logits the probabilities come from), or one draw each."""
        if self.greedy:
            return (probs if greedy_by is None else greedy_by).argmax(-1)
        flat = torch.multinomial(probs.reshape(-1, probs.shape[-1]), 1, generator=self.generator)
        return flat.view(probs.shape[:-1])

    # ------------------------------------------------------------------ batched worlds
    @torch.no_grad()
    def step(self, obs: torch.Tensor, cond: torch.Tensor | None) -> torch.Tensor:
        """obs (B, A, V, V, C) uint8, cond (B, *condition_shape) -> action probabilities
        (B, A, actions); the memory moves on one step."""
        cond = None if self.variant.reads == "nothing" else cond
        dist, _, self.memory = self.policy(obs, cond, self.memory)
        return dist.probs

    def act(self, obs: torch.Tensor, cond: torch.Tensor | None) -> torch.Tensor:
        """``step``, then the actions (B, A)."""
        return self.choose(self.step(obs, cond))

    # ------------------------------------------------------------------ a few agents
    def set_condition(self, condition: np.ndarray | None) -> None:
        """The instruction's condition for ``act_agents`` (None for a variant that reads
        nothing), prepared once per gate."""
        with torch.inference_mode():
            if self._lean is None:
                self._lean = self.variant.lean_weights(self.policy)
            c = None if condition is None else torch.from_numpy(np.array(condition, np.float32))
            self._lean_condition = None if c is None else self.variant.lean_condition(self._lean, c)

    def logits_agents(self, obs: torch.Tensor, agents: Sequence[int]) -> torch.Tensor:
        """Fleet 0's agents ``agents`` see obs (n, V, V, C) uint8 -> logits (n, actions) with
        "still" masked; their memory moves on (a centralized variant needs every agent, in
        order). Call under ``torch.inference_mode``."""
        if self._lean is None:
            self.set_condition(None)
        lean = (self._lean, self._lean_condition)
        if self.variant.centralized:
            logits, self.memory[:] = self.variant.lean_step(*lean, obs, self.memory)
        else:
            index = torch.tensor(list(agents))
            logits, memory = self.variant.lean_step(*lean, obs, self.memory.index_select(0, index))
            self.memory.index_copy_(0, index, memory)
        return logits.masked_fill(self.policy.masked_actions, float("-inf"))

    def act_agents(self, obs: torch.Tensor, agents: Sequence[int]) -> list[int]:
        """``logits_agents``, then one action per agent (the policy node's path)."""
        with torch.inference_mode(), plain_kernels():
            logits = self.logits_agents(obs, agents)
            return self.choose(torch.softmax(logits, -1), logits).view(-1).tolist()
