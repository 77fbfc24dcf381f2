"""Policy network: shapes, masking, memory resets, learning on a fixed batch, checkpoints."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from findshape_policy.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from findshape_policy.instructed_policy import InstructedPolicy
from findshape_policy.model import VARIANTS, FleetPolicy, ModelConfig
from findshape_sim import BatchedWorld, Target, Task
from findshape_sim.constants import NUM_ACTIONS, STILL

torch.set_num_threads(1)
TASKS = [Task((Target.from_names("red", "box"),), "collect the red boxes")]


def _obs(n: int = 4, seed: int = 0) -> torch.Tensor:
    world = BatchedWorld(n, tasks=TASKS, seed=seed)
    return torch.from_numpy(world.reset().copy())


def _condition(cfg: ModelConfig, n: int) -> torch.Tensor | None:
    if cfg.uses_gate:
        return torch.rand(n, *cfg.gate_shape)
    if cfg.variant == "concat":
        return torch.rand(n, cfg.text_dim)
    return None


# Every variant, and the paper variant's other inputs (docs/paper.md).
CONFIGS = [*VARIANTS, "paper/onehot", "paper/table"]


def _config(name: str) -> ModelConfig:
    variant, _, paper_input = name.partition("/")
    return ModelConfig(variant=variant, paper_input=paper_input or "codes")


@pytest.mark.parametrize("variant", CONFIGS)
def test_shapes_and_still_is_masked(variant: str) -> None:
    cfg = _config(variant)
    model = FleetPolicy(cfg)
    obs = _obs(4)
    dist, value, memory = model(obs, _condition(cfg, 4), model.initial_memory(4))
    assert dist.probs.shape == (4, 3, NUM_ACTIONS)
    assert value.shape == (4, 3)
    assert memory.shape == model.initial_memory(4).shape
    assert torch.all(dist.probs[..., STILL] == 0)
    assert torch.allclose(dist.probs.sum(-1), torch.ones(4, 3))
    assert not torch.any(dist.sample() == STILL)


def test_per_agent_variant_runs_any_fleet_size() -> None:
    cfg = ModelConfig(variant="gated_attention", num_agents=3)
    model = FleetPolicy(cfg)
    world = BatchedWorld(2, tasks=TASKS, seed=1, config=_world(num_agents=7))
    obs = torch.from_numpy(world.reset().copy())
    dist, value, _ = model(obs, _condition(cfg, 2), model.initial_memory(2, 7))
    assert dist.probs.shape == (2, 7, NUM_ACTIONS) and value.shape == (2, 7)


def _world(**kw):
    from findshape_sim import WorldConfig

    return WorldConfig(**kw)


def test_memory_carries_information_and_zero_memory_resets() -> None:
    cfg = ModelConfig()
    model = FleetPolicy(cfg)
    obs, gate = _obs(2), torch.rand(2, *cfg.gate_shape)
    _, v0, mem = model(obs, gate, model.initial_memory(2))
    _, v1, _ = model(obs, gate, mem)
    _, v2, _ = model(obs, gate, mem * 0.0)
    assert not torch.allclose(v0, v1)  # the state changed the output
    assert torch.allclose(v0, v2)  # a reset state is the initial state


@pytest.mark.parametrize("variant", CONFIGS)
def test_sequence_forward_equals_stepwise_forward_with_resets(variant: str) -> None:
    """Training replays a rollout in one call; it must match acting step by step, including
    the memory reset of an agent whose episode ended mid-rollout."""
    torch.manual_seed(0)
    cfg = _config(variant)
    model = FleetPolicy(cfg)
    steps, fleets = 5, 3
    obs = torch.stack([_obs(fleets, seed=s) for s in range(steps)])
    cond = _condition(cfg, fleets)
    gate = None if cond is None else cond.expand(steps, *cond.shape)
    memory0 = torch.randn(model.initial_memory(fleets).shape)
    keep = torch.ones(steps, memory0.shape[0])
    keep[2, 1] = 0.0
    keep[4, 0] = 0.0
    memory, logps, values = memory0, [], []
    actions = torch.randint(0, NUM_ACTIONS - 1, (steps, fleets, 3)) + 1
    for t in range(steps):
        dist, value, memory = model(obs[t], cond, memory * keep[t][:, None])
        logps.append(dist.log_prob(actions[t]))
        values.append(value)
    seq_dist, seq_values, seq_memory, _ = model.forward_sequence(obs, gate, memory0, keep)
    assert torch.allclose(seq_dist.log_prob(actions), torch.stack(logps), atol=1e-5)
    assert torch.allclose(seq_values, torch.stack(values), atol=1e-5)
    assert torch.allclose(seq_memory, memory, atol=1e-5)


def test_loss_falls_on_a_fixed_batch() -> None:
    torch.manual_seed(0)
    cfg = ModelConfig()
    model = InstructedPolicy(cfg)
    obs = _obs(8, seed=3)
    hidden, mask = torch.randn(8, 5, cfg.text_dim), torch.ones(8, 5, dtype=torch.bool)
    target = torch.randint(1, NUM_ACTIONS, (8, 3))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)

    def loss() -> torch.Tensor:
        gate = model.conditioning(hidden, mask)
        dist, _, _ = model.policy(obs, gate, model.policy.initial_memory(8))
        return -dist.log_prob(target).mean()

    first = float(loss())
    gating_before = model.gating.fc2.weight.detach().clone()
    for _ in range(60):
        opt.zero_grad()
        loss().backward()
        opt.step()
    assert float(loss()) < 0.5 * first
    assert not torch.allclose(gating_before, model.gating.fc2.weight)  # the gate learned


def test_checkpoint_round_trip_and_mismatches(tmp_path) -> None:
    model = InstructedPolicy(ModelConfig())
    meta = {"model": model.config.to_dict(), "gating": model.gating_config(), "encoder": "x"}
    folder = save_checkpoint(tmp_path / "ck", model.state_dict(), meta)
    ckpt = load_checkpoint(folder)
    again = InstructedPolicy(ckpt.model_config, ckpt.gating_config)
    again.load_state_dict(ckpt.state_dict)
    for (k, a), b in zip(model.state_dict().items(), again.state_dict().values(), strict=True):
        assert torch.equal(a, b), k
    assert set(ckpt.gating_state_dict()) == set(model.gating.state_dict())

    with pytest.raises(CheckpointError, match="expected 'paper'"):
        load_checkpoint(folder, expect_variant="paper")
    with pytest.raises(CheckpointError, match="missing"):
        load_checkpoint(tmp_path / "nowhere")

    bigger = json.loads((folder / "config.json").read_text())
    bigger["model"]["hidden"] = 64
    (folder / "config.json").write_text(json.dumps(bigger))
    with pytest.raises(CheckpointError, match="shape"):
        load_checkpoint(folder)

    (folder / "config.json").write_text(
        json.dumps(meta | {"format": "findshape-policy", "version": 1})
    )
    data = (folder / "model.safetensors").read_bytes()
    (folder / "model.safetensors").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="truncated"):
        load_checkpoint(folder)
    (folder / "config.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="JSON"):
        load_checkpoint(folder)


def test_checkpoint_of_another_variant_is_named(tmp_path) -> None:
    paper = InstructedPolicy(ModelConfig(variant="paper"))
    meta = {"model": ModelConfig().to_dict(), "gating": paper.gating_config()}
    folder = save_checkpoint(tmp_path / "ck", paper.state_dict(), meta)
    with pytest.raises(CheckpointError, match="gated_attention"):
        load_checkpoint(folder)


def test_loading_never_unpickles(tmp_path) -> None:
    model = InstructedPolicy(ModelConfig())
    meta = {"model": model.config.to_dict(), "gating": model.gating_config()}
    folder = save_checkpoint(tmp_path / "ck", model.state_dict(), meta)
    assert not any(p.suffix in (".pt", ".pkl", ".bin") for p in folder.iterdir())
    head = (folder / "model.safetensors").read_bytes()[:8]
    assert int.from_bytes(head, "little") > 0  # safetensors header length, not a pickle
    assert np.frombuffer(head, dtype=np.uint8)[0] != 0x80  # pickle protocol marker


def test_table_gate_marks_each_object_with_its_shape_and_color_entry() -> None:
    """The default gate is a (shape, color) table; the encoder's extra plane holds the entry of
    the object in each cell and 0 where there is none, and it is what the target loss sees."""
    from findshape_policy.model import TABLE_SHAPE, one_hot_cells, wanted_plane
    from findshape_sim.constants import BALL, BLUE, BOX, CH_COLOR, CH_TYPE, EMPTY, RED

    assert ModelConfig().gate_shape == TABLE_SHAPE == (2, 4)
    obs = torch.zeros(1, 7, 7, 6, dtype=torch.uint8)
    obs[..., CH_TYPE] = EMPTY
    obs[0, 2, 3, CH_TYPE], obs[0, 2, 3, CH_COLOR] = BOX, RED
    obs[0, 5, 1, CH_TYPE], obs[0, 5, 1, CH_COLOR] = BALL, BLUE
    obs[0, 4, 4, CH_TYPE], obs[0, 4, 4, CH_COLOR] = BALL, RED
    table = torch.full((1, 2, 4), 0.1)
    table[0, 1, RED - 1] = 0.9  # boxes row, red column
    plane = wanted_plane(one_hot_cells(obs), table)[0]
    assert plane[2, 3] == pytest.approx(0.9)
    assert plane[5, 1] == pytest.approx(0.1) and plane[4, 4] == pytest.approx(0.1)
    plane[2, 3] = plane[5, 1] = plane[4, 4] = 0.0
    assert not plane.any()

    cfg = ModelConfig(target_head=True)
    model = FleetPolicy(cfg)
    assert not hasattr(model, "target_head")  # the plane is the prediction: no extra head
    seq = obs.expand(1, 1, 3, 7, 7, 6)  # (T, B, A, ...)
    *_, logits = model.forward_sequence(seq, table[None], model.initial_memory(1), torch.ones(1, 3))
    assert torch.sigmoid(logits[0, 0, 0, 2, 3]) == pytest.approx(0.9, abs=1e-4)
    table = table.clone().requires_grad_(True)
    *_, logits = model.forward_sequence(seq, table[None], model.initial_memory(1), torch.ones(1, 3))
    logits[0, 0, 0, 2, 3].backward()
    assert table.grad[0, 1, RED - 1] > 0 and table.grad.count_nonzero() == 1
