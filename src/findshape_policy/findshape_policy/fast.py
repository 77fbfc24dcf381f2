"""Fast paths for the per-agent model: the same functions as the plain modules, computed
with fewer and cheaper operations. The plain modules (``nn.Conv2d`` on one-hot planes, the
``nn.LSTMCell`` loop) stay the reference; tests check outputs and gradients against them.

**The cell table.** A cell of a view is one of 300 codes (type x colour x agent direction x
self). On one-hot planes the 1x1 convolution of a cell is the sum of 4 weight columns, so
``ReLU(1x1 conv)`` takes one value per code, and the first 3x3 convolution is a sum, over the
9 cells of a neighbourhood, of ``W[:, :, dy, dx] @ ReLU(1x1)[code]``. So the encoder builds,
once per call, a table ``taps[key, tap] = W_tap @ ReLU(1x1[key])`` over the keys present (a
few hundred rows) and gathers 9 rows per output position (``embedding_bag``, mode "sum"):
at the default sizes about 40x fewer multiply-adds than the two dense convolutions.

With the table gate, a ball or box cell also carries its instruction's "wanted" value (the
gate's (shape, colour) entry) as a 19th plane, so a cell's key is (wanted value, code). The
backward gives every cell its own gradient for its wanted value, so each row's gate gets
exactly the plain path's gradient, whichever rows share a value.

**Acting.** Without gradients and with the weights fixed (the policy node's instruction, a
rollout's collection) the table is built once per gate for all 300 codes (``CellTables``),
so a step is a gather and a sum per position, with no ``unique`` over the cells; the second
convolution is a gather of each window and one matmul. Collection of a 64-world rollout:
1.27x faster than through the training path (749 against 949 ms, load 3.5, same process).

**The LSTM recurrence.** ``lstm_sequence`` runs T steps of ``nn.LSTMCell`` with the input
projection of all steps done before the loop (one matmul), and a hand-written backward
(``torch.autograd.Function``): per step one matmul and a few element-wise products, no
autograd graph of T x 10 nodes.
"""

from __future__ import annotations

import functools

import torch
from torch import nn
from torch.nn import functional

from findshape_sim.constants import COLOR_NAMES

from .fast_kernels import scatter_taps, wanted_grad

# Code of a cell: ((type * 5 + colour) * 5 + agent_dir) * 2 + self, from channels 0..3.
CODE_SIZES = (6, len(COLOR_NAMES), 5, 2)
NUM_CODES = 6 * len(COLOR_NAMES) * 5 * 2


def code_tables(offsets: tuple[int, ...], shapes: tuple[int, ...], colors: tuple[int, ...]):
    """Per code: its 4 one-hot plane indices (NUM_CODES, 4), and its slot in the flattened
    (shapes, colors) table gate (NUM_CODES,), ``len(shapes) * len(colors)`` for cells the
    gate never marks."""
    t, c, d, s = torch.meshgrid(*(torch.arange(n) for n in CODE_SIZES), indexing="ij")
    fields = torch.stack([t, c, d, s], -1).reshape(-1, 4)
    planes = fields + torch.tensor(offsets)
    none = len(shapes) * len(colors)
    slot = torch.full((NUM_CODES,), none, dtype=torch.long)
    for i, shape in enumerate(shapes):
        for j, color in enumerate(colors):
            hit = (fields[:, 0] == shape) & (fields[:, 1] == color)
            slot[hit] = i * len(colors) + j
    return planes, slot


def cell_codes(obs: torch.Tensor) -> torch.Tensor:
    """(M, V, V, C) uint8 observations -> (M, V, V) long cell codes."""
    o = obs[..., :4].long()
    return ((o[..., 0] * CODE_SIZES[1] + o[..., 1]) * CODE_SIZES[2] + o[..., 2]) * 2 + o[..., 3]


class _CellConv(torch.autograd.Function):
    """The first 3x3 convolution of ``ReLU(1x1 conv)`` over one-hot cell planes (and the
    wanted plane), through the cell table. Inputs: cell codes (M, V, V), wanted values
    (M, V, V) or None, the 1x1 weights (K, P [+1]) and bias, the 3x3 weights (c1, K, 3, 3)
    and bias, the plane table (NUM_CODES, 4). Returns the convolution (M * (V-2)^2, c1),
    before its ReLU, positions row-major.

    A cell's key is (its wanted value's bits, its code): cells with equal keys have equal
    1x1 outputs. The backward gives each weight the gradient summed over a key's cells, and
    each cell its own gradient for its wanted value (a dot product per tap with a per-key
    table), so the result is exact, whichever rows share a gate."""

    @staticmethod
    def forward(ctx, codes, wanted, w1, b1, w2, b2, planes, marked):  # type: ignore[override]
        key = codes if wanted is None else wanted.view(torch.int32).long() * NUM_CODES + codes
        keys, index = torch.unique(key, return_inverse=True)
        code = keys % NUM_CODES
        cols = planes[code]  # (U, 4) plane of each one-hot field
        pre = w1.t().index_select(0, cols.flatten()).view(*cols.shape, -1).sum(1) + b1
        value = None
        if wanted is not None:  # the wanted value's bits are the key's high part
            value = (keys // NUM_CODES).to(torch.int32).view(torch.float32)
            pre = pre + value[:, None] * w1[:, -1]
        hidden = torch.relu(pre)
        c1, k = w2.shape[:2]
        w_taps = w2.permute(1, 2, 3, 0).reshape(k, 9 * c1)  # (K, tap * c1 + out)
        taps = (hidden @ w_taps).view(-1, c1)  # row key * 9 + tap
        tap = torch.arange(9, dtype=torch.int32, device=codes.device)
        bags = ((_windows(index.int()) * 9).view(-1, 9) + tap).long()  # int64: index_add_
        out = functional.embedding_bag(bags, taps, mode="sum") + b2
        ctx.save_for_backward(bags, cols, pre, value, w1, w_taps)
        ctx.sizes = (c1, k)
        ctx.marked = marked
        return out

    @staticmethod
    def backward(ctx, d_out):  # type: ignore[override]
        bags, cols, pre, value, w1, w_taps = ctx.saved_tensors
        c1, k = ctx.sizes
        u = pre.shape[0]
        d_taps = scatter_taps(bags, d_out, u * 9).view(u, 9 * c1)
        active = (pre > 0).to(pre.dtype)
        d_pre = (d_taps @ w_taps.t()) * active
        d_w_taps = torch.relu(pre).t() @ d_taps
        d_w2 = d_w_taps.view(k, 3, 3, c1).permute(3, 0, 1, 2)
        d_w1 = d_out.new_zeros(w1.shape[1], k)
        d_w1.index_add_(0, cols.flatten(), d_pre.repeat_interleave(cols.shape[1], 0))
        d_w1 = d_w1.t()
        d_wanted = None
        if value is not None:
            d_w1[:, -1] = value @ d_pre
            direction = active * w1[:, -1]  # d pre / d wanted of each key
            per_tap = (direction @ w_taps).view(-1, c1)  # row key * 9 + tap
            d_wanted = wanted_grad(ctx.marked, bags, d_out, per_tap)
        return None, d_wanted, d_w1, d_pre.sum(0), d_w2, d_out.sum(0), None, None


@functools.lru_cache(maxsize=32)
def _window_cells(v: int, device: torch.device) -> torch.Tensor:
    """The cells (row-major in a v x v grid) of each position's 3x3 window, positions and
    taps row-major: ((v-2)^2 * 9,). Built once per size (six small ops: a tenth of the
    policy node's forward pass for 3 agents); callers only read it. Never an inference
    tensor, whoever calls first: the training step's backward saves it."""
    with torch.inference_mode(False):
        tap = torch.arange(9, device=device)
        pos = torch.arange(v - 2, device=device)
        return ((pos[:, None, None] + tap // 3) * v + pos[None, :, None] + tap % 3).flatten()


def _windows(x: torch.Tensor) -> torch.Tensor:
    """(M, V, V) -> (M, (V-2)^2 * 9): each position's 3x3 window, row-major, taps row-major
    (a gather: cheaper than copying an unfolded view)."""
    m, v = x.shape[:2]
    return x.view(m, v * v).index_select(1, _window_cells(v, x.device))


def table_encoder(
    obs: torch.Tensor,
    gate: torch.Tensor | None,
    cells: nn.Conv2d,
    conv1: nn.Conv2d,
    conv2: nn.Conv2d,
    planes: torch.Tensor,
    slot: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """``conv(ReLU(cells(planes ++ wanted)))`` flattened, for obs (M, V, V, C), computed
    through the cell table; ``gate`` (M, shapes, colors) is the table gate (None: no wanted
    plane). Returns (features (M, c2 * (V-4)^2) in the plain path's order, wanted (M, V, V)
    or None)."""
    m, v = obs.shape[0], obs.shape[1]
    codes = cell_codes(obs)
    wanted = marked = None
    if gate is not None:  # the gate's entry at every ball and box, 0 elsewhere
        padded = torch.cat([gate.reshape(m, -1), gate.new_zeros(m, 1)], 1)
        cell_slot = slot[codes]
        marked = cell_slot < padded.shape[1] - 1
        wanted = padded.gather(1, cell_slot.view(m, -1)).view(m, v, v)
    w1 = cells.weight.flatten(1)
    x = _CellConv.apply(codes, wanted, w1, cells.bias, conv1.weight, conv1.bias, planes, marked)
    # The second 3x3 convolution, on the channels-last output.
    x = torch.relu(x).view(m, v - 2, v - 2, -1).permute(0, 3, 1, 2).contiguous()
    return torch.relu(conv2(x)).flatten(1), wanted


class _LSTMSequence(torch.autograd.Function):
    """T steps of an LSTM cell (gate order i, f, g, o, as nn.LSTMCell) from the projected
    inputs ``xw`` (T, M, 4H) = x W_ih^T + b_ih + b_hh; the state is multiplied by
    ``keep[t]`` (T, M) before step t. Returns (h of every step (T, M, H), last c (M, H)).

    Both directions write into buffers allocated once per call, a step at a time (a step's
    tensors stay in cache); the backward's step is one matmul and a dozen element-wise
    products, with no autograd graph."""

    @staticmethod
    def forward(ctx, xw, h0, c0, keep, w_hh):  # type: ignore[override]
        steps, rows, h4 = xw.shape
        h = h4 // 4
        acts = xw.new_empty(steps, rows, h4)  # sigmoid(i), sigmoid(f), tanh(g), sigmoid(o)
        h_in = xw.new_empty(steps, rows, h)  # the state entering step t (after keep)
        c_in = xw.new_empty(steps, rows, h)
        tanh_c = xw.new_empty(steps, rows, h)
        hs = xw.new_empty(steps, rows, h)
        w_t = w_hh.t()
        hc, cc = h0, c0
        for t in range(steps):
            k = keep[t].unsqueeze(1)
            hp = torch.mul(hc, k, out=h_in[t])
            cp = torch.mul(cc, k, out=c_in[t])
            a = torch.addmm(xw[t], hp, w_t, out=acts[t])
            i, f, g, o = a.chunk(4, 1)
            i.sigmoid_()
            f.sigmoid_()
            g.tanh_()
            o.sigmoid_()
            cc = torch.addcmul(f * cp, i, g)
            hc = torch.mul(o, torch.tanh(cc, out=tanh_c[t]), out=hs[t])
        ctx.save_for_backward(acts, h_in, c_in, tanh_c, keep, w_hh)
        return hs, cc

    @staticmethod
    def backward(ctx, d_hs, d_c):  # type: ignore[override]
        acts, h_in, c_in, tanh_c, keep, w_hh = ctx.saved_tensors
        steps, rows, h4 = acts.shape
        h = h4 // 4
        d_pre = torch.empty_like(acts)
        left = acts.new_empty(rows, h4)  # what multiplies each gate's derivative
        slope = acts.new_empty(rows, h4)  # each gate's derivative
        dh = torch.zeros_like(h_in[0])
        dc = torch.zeros_like(h_in[0]) if d_c is None else d_c
        for t in reversed(range(steps)):
            a, tc = acts[t], tanh_c[t]
            i, f, g, o = a.chunk(4, 1)
            if d_hs is not None:
                dh = dh + d_hs[t]
            dc = torch.addcmul(dc, dh * o, 1 - tc * tc)
            l_i, l_f, l_g, l_o = left.chunk(4, 1)
            torch.mul(dc, g, out=l_i)
            torch.mul(dc, c_in[t], out=l_f)
            torch.mul(dc, i, out=l_g)
            torch.mul(dh, tc, out=l_o)
            torch.mul(a, 1 - a, out=slope)  # sigmoid' for i, f, o
            torch.addcmul(torch.ones_like(g), g, g, value=-1, out=slope[:, 2 * h : 3 * h])
            torch.mul(left, slope, out=d_pre[t])
            dh = torch.mm(d_pre[t], w_hh).mul_(keep[t].unsqueeze(1))
            dc = dc * f * keep[t].unsqueeze(1)
        d_w = d_pre.view(-1, h4).t() @ h_in.view(-1, h)
        return d_pre, dh, dc, None, d_w


def lstm_sequence(
    cell: nn.LSTMCell, x: torch.Tensor, memory: torch.Tensor, keep: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """``cell`` over x (T, M, I) from memory (M, 2H) = [h, c], zeroing rows where keep (T, M)
    is 0 before each step -> (h of every step (T, M, H), the last memory (M, 2H))."""
    h = cell.hidden_size
    xw = torch.addmm(cell.bias_ih + cell.bias_hh, x.flatten(0, 1), cell.weight_ih.t())
    hs, c = _LSTMSequence.apply(
        xw.view(*x.shape[:2], 4 * h), memory[:, :h], memory[:, h:], keep, cell.weight_hh
    )
    return hs, torch.cat([hs[-1], c], 1)


# ----------------------------------------------------------------------------- acting
class CellTables:
    """For acting without gradients on up to ``capacity`` table gates: ``W_tap @
    ReLU(1x1[code])`` of every cell code, ``taps`` (R * 9, c1), and the row of each (gate,
    code), ``row_of`` (capacity, NUM_CODES). A code no gate marks has one row for all gates;
    each gate added gets its own rows for the 80 ball and box codes. ``cells`` are the 1x1
    convolution's (weight (Kc, planes + 1), bias), ``conv1`` the first 3x3 convolution's
    weight (c1, Kc, 3, 3). Built while the weights stay fixed: per instruction (the policy
    node) or per rollout (training's collection, gates added as their worlds appear)."""

    def __init__(self, cells, conv1, planes, slot, capacity: int) -> None:
        w1, b1 = cells
        c1, kc = conv1.shape[:2]
        self.w_taps = conv1.permute(1, 2, 3, 0).reshape(kc, 9 * c1)
        self.w_wanted = w1[:, -1]
        self.base = w1.t().index_select(0, planes.flatten()).view(*planes.shape, -1).sum(1) + b1
        # code_tables gives the codes no gate marks the slot past the last entry
        self.marked = torch.nonzero(slot < slot.max()).flatten()  # the 80 object codes
        self.slot = slot[self.marked]
        self.taps = self.w_taps.new_empty(NUM_CODES + capacity * len(self.marked), 9 * c1)
        self.taps[:NUM_CODES] = torch.relu(self.base) @ self.w_taps
        self.row_of = torch.arange(NUM_CODES, device=slot.device).repeat(capacity, 1)
        self.known = torch.zeros(capacity, dtype=torch.bool, device=slot.device)
        self.c1 = c1

    def add(self, gates: torch.Tensor, tables: torch.Tensor) -> None:
        """The rows of gates ``gates`` (n,) from their tables (n, shapes, colors)."""
        n, m = len(gates), len(self.marked)
        wanted = tables.reshape(n, -1)[:, self.slot]  # (n, 80)
        hidden = torch.relu(self.base[self.marked] + wanted[..., None] * self.w_wanted)
        rows = NUM_CODES + gates[:, None] * m + torch.arange(m, device=gates.device)
        self.taps[rows.flatten()] = hidden.flatten(0, 1) @ self.w_taps
        self.row_of[gates[:, None], self.marked] = rows
        self.known[gates] = True

    @property
    def table(self) -> torch.Tensor:
        """``taps`` as the (R * 9, c1) table that ``acting_encoder`` gathers from."""
        return self.taps.view(-1, self.c1)


def conv_taps(weight: torch.Tensor) -> torch.Tensor:
    """A 3x3 convolution's weight (out, in, 3, 3) as a (9 * in, out) matrix, rows tap-major
    (tap * in + channel): what a gather of each position's 3x3 window multiplies."""
    return weight.permute(2, 3, 1, 0).reshape(-1, weight.shape[0])


def acting_encoder(
    obs: torch.Tensor,
    tables: CellTables,
    gate_of: torch.Tensor | None,
    b1: torch.Tensor,
    w2: torch.Tensor,
    b2: torch.Tensor,
) -> torch.Tensor:
    """The encoder of ``table_encoder`` without gradients: obs (n, V, V, C) uint8, the
    ``CellTables`` of the gates and each view's gate among them ``gate_of`` (n,) (None:
    gate 0), the first 3x3 convolution's bias ``b1``, the second one's ``conv_taps`` weight
    ``w2`` and bias ``b2`` -> (n, (V-4)^2 * c2), positions major (the FC's weight must be
    ordered to match, see ``position_major``)."""
    n, v = obs.shape[0], obs.shape[1]
    codes = cell_codes(obs)
    row_of = tables.row_of
    rows = row_of[0][codes] if gate_of is None else row_of[gate_of[:, None, None], codes]
    bags = (_windows(rows) * 9).view(-1, 9) + torch.arange(9, device=obs.device)
    x = torch.relu(functional.embedding_bag(bags, tables.table, mode="sum") + b1)
    x = _windows_rows(x.view(n, (v - 2) ** 2, -1), v - 2)  # (n * (V-4)^2, 9 * c1)
    return torch.relu(torch.addmm(b2, x, w2)).view(n, -1)


def _windows_rows(x: torch.Tensor, v: int) -> torch.Tensor:
    """(n, v*v, c) channels-last -> (n * (v-2)^2, 9 * c): each position's 3x3 window."""
    n, _, c = x.shape
    return x.index_select(1, _window_cells(v, x.device)).view(n * (v - 2) ** 2, 9 * c)


def position_major(fc_weight: torch.Tensor, channels: int) -> torch.Tensor:
    """An FC weight over features flattened (channel, position) as one over (position,
    channel)."""
    h = fc_weight.shape[0]
    return fc_weight.view(h, channels, -1).permute(0, 2, 1).reshape(h, -1)
