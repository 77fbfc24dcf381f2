"""GatingModule: shapes, padding invariance, end-to-end training, checkpoints."""

import json

import pytest
import torch
from torch import nn

from findshape_language.cache import EmbeddingCache
from findshape_language.encoder import TextEncoder
from findshape_language.gating import GatingModule

torch.set_num_threads(1)
SHORT, LONG = "red box", "find every yellow ball and then pick up the blue box"


@pytest.fixture(scope="module")
def cache() -> EmbeddingCache:
    return EmbeddingCache(TextEncoder.tiny_random(seed=2))


@pytest.mark.parametrize("shape", [(7, 7, 18), (16,)])
def test_gate_shapes(cache, shape):
    gating = GatingModule(32, shape, hidden=64)
    out = gating(*cache.get_batch([SHORT, LONG, "go"]))
    assert out.shape == (3, *shape) and ((out > 0) & (out < 1)).all()


@pytest.mark.parametrize("mode", ["train", "eval", "inference"])  # inference: MHA fast path
def test_padding_does_not_change_the_gate(cache, mode):
    torch.manual_seed(0)
    gating = GatingModule(32, (7, 7, 18), hidden=64).train(mode == "train")
    hidden, mask = cache.get_batch([SHORT, LONG])
    assert not mask[0].all()
    with torch.inference_mode(mode == "inference"):
        alone = gating(*cache.get_batch([SHORT]))[0]
        torch.testing.assert_close(gating(hidden, mask)[0], alone, atol=1e-6, rtol=0)
        hidden[0][~mask[0]] = 1e3  # garbage in the padding is ignored too
        torch.testing.assert_close(gating(hidden, mask)[0], alone, atol=1e-6, rtol=0)


class _ToyPolicy(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.gating = GatingModule(32, (7, 7, 6), hidden=64)
        self.head = nn.Sequential(nn.Flatten(), nn.Linear(294, 16), nn.ReLU(), nn.Linear(16, 1))

    def forward(self, hidden, mask, obs):
        return self.head(obs * self.gating(hidden, mask))


def test_gradients_reach_the_gate_and_one_step_changes_it(cache):
    torch.manual_seed(0)
    policy = _ToyPolicy()
    optim = torch.optim.Adam(policy.parameters(), lr=1e-3)
    before = {k: v.clone() for k, v in policy.gating.state_dict().items()}
    hidden, mask = cache.get_batch([SHORT, LONG])
    obs = torch.rand(2, 7, 7, 6)
    loss = (policy(hidden, mask, obs) - 1.0).pow(2).mean()
    loss.backward()
    for name, p in policy.gating.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, name
    optim.step()
    for name, value in policy.gating.state_dict().items():
        assert not torch.equal(value, before[name]), name


def test_checkpoint_round_trip_under_prefix(cache):
    policy = _ToyPolicy()
    sd = policy.state_dict()
    assert any(k.startswith("gating.") for k in sd)
    config = json.loads(json.dumps(policy.gating.config_dict()))
    gate = GatingModule.from_state_dict(sd, config, prefix="gating.")
    batch = cache.get_batch([SHORT, LONG])
    torch.testing.assert_close(gate(*batch), policy.gating(*batch))
    again = GatingModule.from_state_dict(gate.state_dict(), config)
    torch.testing.assert_close(again(*batch), gate(*batch))
    with pytest.raises(KeyError, match="prefix"):
        GatingModule.from_state_dict(sd, config, prefix="nope.")


def test_bad_arguments(cache):
    assert GatingModule(384, (4,)).heads == 8 and GatingModule(30, (4,)).heads == 2
    with pytest.raises(ValueError):
        GatingModule(32, ())
    gating = GatingModule(32, (4,), hidden=8)
    hidden, mask = cache.get_batch([SHORT])
    with pytest.raises(ValueError, match="real token"):
        gating(hidden, torch.zeros_like(mask))
    with pytest.raises(ValueError, match="hidden must be"):
        gating(hidden[..., :16], mask)
