"""Numba loops for the cell table's backward (``fast._CellConv``): a scatter of each output
position's gradient into the table rows it read, and each marked cell's gradient for its
wanted value. Torch's ``index_add_`` did the scatter at about a seventh of the speed (nine
calls over 150k rows each per update); ``fast.py`` keeps the torch expressions for tensors
that are not plain CPU float32 (a GPU).
"""

from __future__ import annotations

import numpy as np
import torch
from numba import njit


@njit(cache=True, fastmath=True)
def _scatter_taps(bags: np.ndarray, d_out: np.ndarray, d_taps: np.ndarray) -> None:
    positions, taps = bags.shape
    width = d_out.shape[1]
    for p in range(positions):
        for tap in range(taps):
            row = bags[p, tap]
            for k in range(width):
                d_taps[row, k] += d_out[p, k]


@njit(cache=True, fastmath=True)
def _wanted_grad(
    marked: np.ndarray, bags: np.ndarray, d_out: np.ndarray, per_tap: np.ndarray
) -> np.ndarray:
    m_count, v = marked.shape[0], marked.shape[1]
    n = v - 2
    width = d_out.shape[1]
    out = np.zeros(marked.shape, np.float32)
    for m in range(m_count):
        for y in range(v):
            for x in range(v):
                if not marked[m, y, x]:
                    continue
                total = 0.0
                for dy in range(3):
                    py = y - dy
                    if py < 0 or py >= n:
                        continue
                    for dx in range(3):
                        px = x - dx
                        if px < 0 or px >= n:
                            continue
                        p = (m * n + py) * n + px
                        row = bags[p, dy * 3 + dx]
                        for k in range(width):
                            total += d_out[p, k] * per_tap[row, k]
                out[m, y, x] = total
    return out


def _cpu_float(*tensors: torch.Tensor) -> bool:
    return all(t.device.type == "cpu" for t in tensors) and tensors[0].dtype == torch.float32


def scatter_taps(bags: torch.Tensor, d_out: torch.Tensor, rows: int) -> torch.Tensor:
    """(P, 9) table rows read by each output position, (P, C) gradients -> (rows, C): each
    row's summed gradient."""
    d_taps = d_out.new_zeros(rows, d_out.shape[1])
    if not _cpu_float(d_out, bags):
        for tap in range(bags.shape[1]):
            d_taps.index_add_(0, bags[:, tap], d_out)
        return d_taps
    _scatter_taps(bags.numpy(), d_out.contiguous().numpy(), d_taps.numpy())
    return d_taps


def wanted_grad(
    marked: torch.Tensor, bags: torch.Tensor, d_out: torch.Tensor, per_tap: torch.Tensor
) -> torch.Tensor:
    """(M, V, V) marked cells, (P, 9) table rows per output position, (P, C) gradients and
    (rows, C) the wanted value's direction through each row -> (M, V, V): the sum over the 9
    taps of <d_out at the position that sees the cell through that tap, per_tap[its row]>,
    0 at unmarked cells."""
    if _cpu_float(d_out, per_tap, bags):
        out = _wanted_grad(
            marked.numpy(), bags.numpy(), d_out.contiguous().numpy(), per_tap.contiguous().numpy()
        )
        return torch.from_numpy(out)
    return _wanted_grad_torch(marked, bags, d_out, per_tap)


def _wanted_grad_torch(marked, bags, d_out, per_tap) -> torch.Tensor:
    m, v = marked.shape[:2]
    n = v - 2
    d_wanted = d_out.new_zeros(m * v * v)
    cell = marked.reshape(-1).nonzero().squeeze(1)
    tap = torch.arange(9, device=cell.device)
    row, y, x = cell // (v * v), cell // v % v, cell % v
    py, px = y[:, None] - tap // 3, x[:, None] - tap % 3  # (S, 9) output positions
    valid = (py >= 0) & (py < n) & (px >= 0) & (px < n)
    pos = (row[:, None] * n + py.clamp(0, n - 1)) * n + px.clamp(0, n - 1)
    entry = bags.view(-1)[pos * 9 + tap]  # the cell's key * 9 + tap
    dots = (d_out[pos] * per_tap[entry]).sum(-1)
    d_wanted[cell] = (dots * valid.to(dots.dtype)).sum(1)
    return d_wanted.view(m, v, v)
