"""InstructionGater: text -> gate for acting, cached token states for training."""

import numpy as np
import pytest
import torch

from findshape_language.encoder import TextEncoder
from findshape_language.gating import GatingModule
from findshape_language.pipeline import InstructionGater

torch.set_num_threads(1)
TEXTS = ["pick up the red box", "find all the yellow balls and every blue box", "go"]


@pytest.fixture(scope="module")
def gater() -> InstructionGater:
    torch.manual_seed(0)
    return InstructionGater(TextEncoder.tiny_random(seed=3), GatingModule(32, (7, 7, 18), 64))


def test_gate_and_gates(gater):
    calls = gater.encoder.calls
    one = gater.gate(TEXTS[0])
    many = gater.gates(TEXTS)
    again = gater.gate(TEXTS[0])
    assert one.dtype == np.float32 and one.shape == (7, 7, 18) and many.shape == (3, 7, 7, 18)
    np.testing.assert_allclose(many[0], one, atol=1e-6)
    np.testing.assert_array_equal(again, one)
    assert gater.encoder.calls == calls + 2  # TEXTS[0] once, the other two together


def test_embed_feeds_a_trainable_gate(gater):
    hidden, mask = gater.embed(TEXTS)
    assert not hidden.requires_grad and hidden.shape[:2] == mask.shape
    gate = gater.gate_tensor(TEXTS)
    assert gate.requires_grad and gate.shape == (3, 7, 7, 18)
    gate.sum().backward()
    assert gater.gating.fc1.weight.grad is not None


def test_pooled_embedding_is_the_mean_of_real_tokens(gater):
    pooled = gater.pooled_embedding(TEXTS[2])
    hidden, _ = gater.cache.get(TEXTS[2])
    assert pooled.shape == (32,) and pooled.dtype == np.float32
    np.testing.assert_allclose(pooled, hidden.mean(0).numpy(), atol=1e-6)
    assert gater.pooled_embeddings(TEXTS).shape == (3, 32)


def test_finetuned_encoder_embeds_with_grad_once_per_distinct_text():
    enc = TextEncoder.tiny_random(seed=3, finetune_top_layers=1)
    gater = InstructionGater(enc, GatingModule(32, (5,), 16))
    calls, texts = enc.calls, enc.texts_encoded
    hidden, _ = gater.embed([TEXTS[0], TEXTS[1], TEXTS[0]])
    assert hidden.requires_grad and hidden.shape[0] == 3
    assert (enc.calls, enc.texts_encoded) == (calls + 1, texts + 2)
    torch.testing.assert_close(hidden[0], hidden[2])


def test_dimension_mismatch_and_config(gater):
    with pytest.raises(ValueError, match="embed_dim"):
        InstructionGater(gater.encoder, GatingModule(48, (4,)))
    cfg = gater.config_dict()
    assert cfg["encoder"]["dim"] == 32 and cfg["gating"]["gate_shape"] == [7, 7, 18]


def test_grammar_is_re_exported():
    pytest.importorskip("findshape_sim.grammar")
    from findshape_language import grammar

    assert callable(grammar.parse_instruction) and issubclass(grammar.InstructionError, Exception)


def test_gate_cache_follows_the_weights():
    torch.manual_seed(0)
    gating = GatingModule(32, (6,), 16)
    gater = InstructionGater(TextEncoder.tiny_random(seed=4), gating, cache_size=2)
    first = gater.gate(TEXTS[0])
    first[:] = -1.0  # callers get copies
    np.testing.assert_array_equal(gater.gate(TEXTS[0]), gater.gates([TEXTS[0]])[0])
    assert (gater.gate(TEXTS[0]) > 0).all()
    before = gater.gate(TEXTS[0])
    optim = torch.optim.Adam(gating.parameters(), lr=0.1)
    gater.gate_tensor([TEXTS[0]]).sum().backward()
    optim.step()
    after = gater.gate(TEXTS[0])
    assert not np.allclose(after, before)
    with torch.no_grad():
        np.testing.assert_allclose(gating(*gater.embed([TEXTS[0]]))[0].numpy(), after, atol=1e-6)
    gating.load_state_dict(GatingModule(32, (6,), 16).state_dict())
    assert not np.allclose(gater.gate(TEXTS[0]), after)
    gater.gates(TEXTS)  # three texts through a two-entry cache: still correct
    np.testing.assert_allclose(gater.gates(TEXTS)[1], gater.gate(TEXTS[1]))


def test_gate_tensor_runs_the_gate_once_per_distinct_text(gater):
    calls = []
    hook = gater.gating.register_forward_hook(lambda m, i, o: calls.append(o.shape[0]))
    try:
        gate = gater.gate_tensor([TEXTS[0], TEXTS[1], TEXTS[0], TEXTS[0]])
    finally:
        hook.remove()
    assert calls == [2] and gate.shape == (4, 7, 7, 18)
    torch.testing.assert_close(gate[0], gate[3])
    gate[:, 0, 0, 0].sum().backward()
    assert gater.gating.fc2.weight.grad is not None
