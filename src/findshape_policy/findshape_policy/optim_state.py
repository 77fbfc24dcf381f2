"""Adam state to and from safetensors (so resuming never unpickles anything)."""

from __future__ import annotations

from pathlib import Path

import torch


def save_optimizer(optimizer: torch.optim.Optimizer, path: Path) -> None:
    from safetensors.torch import save_file

    tensors = {}
    for i, state in optimizer.state_dict()["state"].items():
        for key, value in state.items():
            t = value if torch.is_tensor(value) else torch.tensor(value)
            tensors[f"{i}.{key}"] = t.detach().cpu().contiguous()
    tmp = path.with_suffix(".tmp")
    save_file(tensors, str(tmp))
    tmp.replace(path)


def load_optimizer(optimizer: torch.optim.Optimizer, path: Path) -> bool:
    """Restore what was saved; False (and a fresh optimizer) when there is no file."""
    from safetensors.torch import load_file

    if not path.is_file():
        return False
    tensors = load_file(str(path))
    sd = optimizer.state_dict()
    state: dict[int, dict] = {}
    for name, tensor in tensors.items():
        i, key = name.split(".", 1)
        state.setdefault(int(i), {})[key] = tensor
    sd["state"] = state
    optimizer.load_state_dict(sd)
    return True
