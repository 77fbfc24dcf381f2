"""The fast path (cell table, hand-written LSTM backward) against the plain modules it
replaces (nn.Conv2d on one-hot planes, the nn.LSTMCell loop): outputs and gradients."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from findshape_policy.fast import NUM_CODES, cell_codes, lstm_sequence
from findshape_policy.model import FleetPolicy, ModelConfig
from findshape_sim import BatchedWorld
from findshape_sim.instructions import load_instructions

torch.set_num_threads(1)
TOL = {"rtol": 1e-5, "atol": 1e-6}


def _rollout(steps: int, fleets: int, seed: int = 0) -> torch.Tensor:
    """(T, B, A, V, V, C) observations of random play in the full world."""
    world = BatchedWorld(fleets, tasks=load_instructions("train").tasks, seed=seed)
    rng = np.random.default_rng(seed)
    frames = [world.reset().copy()]
    for _ in range(steps - 1):
        obs, *_ = world.step(rng.integers(1, 5, (fleets, 3)))
        frames.append(obs.copy())
    return torch.from_numpy(np.stack(frames))


def _pair(cfg: ModelConfig) -> tuple[FleetPolicy, FleetPolicy]:
    fast = FleetPolicy(cfg)
    plain = copy.deepcopy(fast)
    plain.fast = False
    return fast, plain


def _condition(cfg: ModelConfig, steps: int, fleets: int) -> torch.Tensor | None:
    if cfg.variant == "gated_attention":
        # Few distinct instructions, shared by several fleets, with saturated entries: rows
        # with equal gates and cells with equal values across instructions.
        tables = torch.rand(3, *cfg.gate_shape)
        tables[0, 0, 0], tables[1, 1, 2], tables[2, 0, 0] = 1.0, 0.0, 1.0
        return tables[torch.randint(0, 3, (steps, fleets))]
    if cfg.variant == "concat":
        return torch.rand(steps, fleets, cfg.text_dim)
    return None


def _run(model: FleetPolicy, obs, gate, memory, keep, weights):
    gate = None if gate is None else gate.clone().requires_grad_(True)
    memory = memory.clone().requires_grad_(True)
    dist, value, last, targets = model.forward_sequence(obs, gate, memory, keep)
    loss = (dist.probs * weights).sum() + value.square().sum() + last.sin().sum()
    if targets is not None:
        loss = loss + targets.clamp(-8, 8).sum() * 1e-2
    model.zero_grad(set_to_none=True)
    loss.backward()
    grads = {k: p.grad for k, p in model.named_parameters() if p.grad is not None}
    inputs = {"memory": memory.grad} | ({} if gate is None else {"gate": gate.grad})
    return (dist.probs, value, last, targets), grads, inputs


@pytest.mark.parametrize("variant", ["gated_attention", "concat", "blind"])
def test_fast_sequence_matches_plain_outputs_and_gradients(variant: str) -> None:
    torch.manual_seed(0)
    cfg = ModelConfig(variant=variant, target_head=True, text_dim=16)
    fast, plain = _pair(cfg)
    steps, fleets = 6, 5
    obs = _rollout(steps, fleets)
    gate = _condition(cfg, steps, fleets)
    memory = torch.randn(plain.initial_memory(fleets).shape)
    keep = (torch.rand(steps, memory.shape[0]) > 0.2).float()
    weights = torch.rand(steps, fleets, 3, 5)
    out_f, grads_f, inputs_f = _run(fast, obs, gate, memory, keep, weights)
    out_p, grads_p, inputs_p = _run(plain, obs, gate, memory, keep, weights)
    for a, b in zip(out_f, out_p, strict=True):
        assert (a is None) == (b is None)
        if a is not None:
            torch.testing.assert_close(a, b, **TOL)
    assert set(grads_f) == set(grads_p) == {k for k, p in plain.named_parameters()}
    for k in grads_p:
        scale = float(grads_p[k].abs().max())
        torch.testing.assert_close(grads_f[k], grads_p[k], rtol=1e-4, atol=1e-5 * scale, msg=k)
    for k in inputs_p:  # per row: each fleet's own gate gets its own cells' gradient
        torch.testing.assert_close(inputs_f[k], inputs_p[k], rtol=1e-4, atol=1e-5, msg=k)


def test_fast_step_matches_plain_and_both_read_the_same_weights() -> None:
    torch.manual_seed(1)
    cfg = ModelConfig(target_head=True)
    fast, plain = _pair(cfg)
    assert fast.state_dict().keys() == plain.state_dict().keys()  # no new tensors
    obs = _rollout(1, 4, seed=3)[0]
    gate = torch.rand(4, *cfg.gate_shape)
    memory = torch.randn(fast.initial_memory(4).shape)
    (d_f, v_f, m_f), (d_p, v_p, m_p) = fast(obs, gate, memory), plain(obs, gate, memory)
    torch.testing.assert_close(d_f.probs, d_p.probs, **TOL)
    torch.testing.assert_close(v_f, v_p, **TOL)
    torch.testing.assert_close(m_f, m_p, **TOL)


def test_collection_step_through_the_acting_tables_matches_the_plain_step() -> None:
    """Training's collection acts through tables built once per rollout for every
    instruction (``act_step``); each fleet on its own instruction, as the plain forward."""
    torch.manual_seed(2)
    cfg = ModelConfig()
    fast, plain = _pair(cfg)
    gates = torch.rand(5, *cfg.gate_shape)
    gates[0, 0, 0], gates[3] = 1.0, 0.0  # saturated entries, a gate that wants nothing
    tables = fast.acting_tables(len(gates))
    assert plain.acting_tables(len(gates)) is None  # the plain path keeps forward
    tables[1].add(torch.tensor([0, 3]), gates[[0, 3]])  # added in two goes, as collection does
    tables[1].add(torch.tensor([1, 2, 4]), gates[[1, 2, 4]])
    gate_of = torch.tensor([4, 0, 3, 0, 1, 2])
    memory = torch.randn(fast.initial_memory(6).shape)
    for obs in _rollout(3, 6, seed=4):
        d_f, v_f, m_f = fast.act_step(obs, gate_of, tables, memory)
        d_p, v_p, m_p = plain(obs, gates[gate_of], memory)
        torch.testing.assert_close(d_f.probs, d_p.probs, **TOL)
        torch.testing.assert_close(v_f, v_p, **TOL)
        torch.testing.assert_close(m_f, m_p, **TOL)
        memory = m_p
    for variant in ("concat", "blind", "paper"):  # variants without tables act as before
        assert FleetPolicy(ModelConfig(variant=variant)).acting_tables(len(gates)) is None


def test_cell_codes_cover_every_channel_value() -> None:
    obs = torch.zeros(1, 7, 7, 6, dtype=torch.uint8)
    values = torch.cartesian_prod(*(torch.arange(n) for n in (6, 5, 5, 2)))
    obs.view(-1, 6)[:, :4] = values[:49].to(torch.uint8)
    codes = cell_codes(obs).flatten()
    assert int(codes.max()) < NUM_CODES and len(set(codes.tolist())) == 49
    obs = torch.zeros(NUM_CODES, 1, 1, 6, dtype=torch.uint8)
    obs[:, 0, 0, :4] = values.to(torch.uint8)
    assert torch.equal(cell_codes(obs).flatten(), torch.arange(NUM_CODES))


def test_lstm_sequence_matches_the_cell_loop_with_resets() -> None:
    torch.manual_seed(2)
    cell = torch.nn.LSTMCell(8, 6)
    steps, rows = 7, 5
    x = torch.randn(steps, rows, 8, requires_grad=True)
    memory = torch.randn(rows, 12, requires_grad=True)
    keep = (torch.rand(steps, rows) > 0.3).float()
    w_out, w_mem = torch.randn(steps, rows, 6), torch.randn(rows, 12)

    hs, last = lstm_sequence(cell, x, memory, keep)
    ((hs * w_out).sum() + (last * w_mem).sum()).backward()
    fast = [x.grad, memory.grad, *(p.grad for p in cell.parameters())]
    x.grad = memory.grad = None
    cell.zero_grad(set_to_none=True)

    h, c, outs = memory[:, :6], memory[:, 6:], []
    for t in range(steps):
        h, c = cell(x[t], (h * keep[t, :, None], c * keep[t, :, None]))
        outs.append(h)
    torch.testing.assert_close(hs, torch.stack(outs), **TOL)
    torch.testing.assert_close(last, torch.cat([h, c], 1), **TOL)
    ((torch.stack(outs) * w_out).sum() + (torch.cat([h, c], 1) * w_mem).sum()).backward()
    plain = [x.grad, memory.grad, *(p.grad for p in cell.parameters())]
    for a, b in zip(fast, plain, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)


def test_shipped_default_checkpoint_acts_identically_on_both_paths() -> None:
    """The shipped checkpoint loads (safetensors, no code run) into the fast model unchanged
    and gives the plain path's probabilities, step by step, in the full world."""
    from findshape_policy.loaded_policy import PolicyBundle

    bundle = PolicyBundle.load("default")
    fast = bundle.model.policy
    assert fast.fast
    plain = copy.deepcopy(fast)
    plain.fast = False
    gater = bundle.gater()
    texts = ["collect the red boxes", "pick up every ball except the green ones"]
    tables = torch.from_numpy(np.stack([gater.condition(t) for t in texts]))
    fleets = 4
    gate = tables[torch.arange(fleets) % len(texts)]
    world = BatchedWorld(fleets, tasks=load_instructions("train").tasks, seed=5)
    obs = world.reset()
    memory_f = memory_p = fast.initial_memory(fleets)
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for _ in range(40):
            o = torch.from_numpy(obs)
            dist_f, value_f, memory_f = fast(o, gate, memory_f)
            dist_p, value_p, memory_p = plain(o, gate, memory_p)
            torch.testing.assert_close(dist_f.probs, dist_p.probs, **TOL)
            torch.testing.assert_close(value_f, value_p, **TOL)
            assert torch.equal(dist_f.probs.argmax(-1), dist_p.probs.argmax(-1))
            action = torch.multinomial(dist_p.probs.view(-1, 5), 1, generator=gen)
            obs, *_ = world.step(action.view(fleets, -1).numpy())


def test_numba_table_kernels_match_their_torch_expressions() -> None:
    """The cell table's backward loops (CPU float32) against the torch expressions kept for
    other devices."""
    from findshape_policy import fast_kernels

    torch.manual_seed(3)
    m, v, rows, width = 5, 7, 40, 16
    bags = torch.randint(0, rows, (m * (v - 2) ** 2, 9))
    d_out = torch.randn(len(bags), width)
    d_taps = torch.zeros(rows, width)
    for tap in range(9):
        d_taps.index_add_(0, bags[:, tap], d_out)
    assert torch.allclose(fast_kernels.scatter_taps(bags, d_out, rows), d_taps, atol=1e-5)
    marked = torch.rand(m, v, v) < 0.3
    per_tap = torch.randn(rows, width)
    want = fast_kernels._wanted_grad_torch(marked, bags, d_out, per_tap)
    got = fast_kernels.wanted_grad(marked, bags, d_out, per_tap)
    assert torch.allclose(got, want, atol=1e-4) and (got[~marked] == 0).all()


def test_window_index_cached_while_acting_still_trains() -> None:
    """The 3x3 window index is built once per size: built first under inference_mode (the
    policy node, collection), it must still be saved by a training step's backward."""
    from findshape_policy.fast import _window_cells, _windows

    _window_cells.cache_clear()
    with torch.inference_mode():
        _windows(torch.zeros(2, 7, 7))
    x = torch.randn(2, 7, 7, requires_grad=True)
    (_windows(x) * torch.arange(225.0)).sum().backward()
    assert x.grad is not None and x.grad.abs().sum() > 0
