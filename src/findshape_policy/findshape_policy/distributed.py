"""Data-parallel training over torch.distributed: gloo on CPU, nccl on GPU.

Started by ``torchrun`` (which sets RANK, WORLD_SIZE, MASTER_ADDR, MASTER_PORT); a plain
``python`` run is a single rank and touches nothing here.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import torch
import torch.distributed as dist
from torch import nn


@dataclass
class Ranks:
    rank: int = 0
    size: int = 1
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @classmethod
    def from_env(cls, device: str = "auto") -> Ranks:
        size = int(os.environ.get("WORLD_SIZE", "1"))
        cuda = torch.cuda.is_available() and device in ("auto", "cuda")
        if size <= 1:
            return cls(0, 1, torch.device("cuda" if cuda else "cpu"))
        local = int(os.environ.get("LOCAL_RANK", "0"))
        if cuda:
            torch.cuda.set_device(local)
        if not dist.is_initialized():
            dist.init_process_group(backend="nccl" if cuda else "gloo")
        return cls(
            dist.get_rank(), dist.get_world_size(), torch.device(f"cuda:{local}" if cuda else "cpu")
        )

    def broadcast_parameters(self, model: nn.Module) -> None:
        if self.size > 1:
            for tensor in model.state_dict().values():
                dist.broadcast(tensor, src=0)

    def average_gradients(self, model: nn.Module) -> None:
        if self.size <= 1:
            return
        grads = [p.grad for p in model.parameters() if p.grad is not None]
        if not grads:
            return
        flat = torch.cat([g.reshape(-1) for g in grads])
        dist.all_reduce(flat)
        flat /= self.size
        offset = 0
        for g in grads:
            g.copy_(flat[offset : offset + g.numel()].view_as(g))
            offset += g.numel()

    gathered_checksums: list[float] | None = None

    def checksums(self, model: nn.Module) -> list[float]:
        """Every rank's parameter checksum (collective: all ranks must call it). Equal
        values mean the ranks stayed in step."""
        mine = torch.stack([p.detach().double().sum() for p in model.parameters()]).sum()
        if self.size <= 1:
            return [float(mine)]
        out = [torch.zeros_like(mine) for _ in range(self.size)]
        dist.all_gather(out, mine)
        self.gathered_checksums = [float(t) for t in out]
        return self.gathered_checksums

    def close(self) -> None:
        if self.size > 1 and dist.is_initialized():
            dist.barrier()
            dist.destroy_process_group()
