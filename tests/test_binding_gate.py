"""The binding gate: words read alone, binding learned on placeholder sentences."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from training_util import easy_trainer

from findshape_language.encoder import TextEncoder, delexicalize
from findshape_language.gating import (
    BINDING_NAME_WORDS,
    BindingGate,
    GatingModule,
    gating_from_config,
)
from findshape_policy.checkpoint import CheckpointError, load_checkpoint
from findshape_policy.loaded_policy import PolicyBundle
from findshape_policy.train import Trainer

SMALL = ["--num_worlds", "4", "--train_every_n_iters", "4"]


def test_delexicalize_hides_which_colour_and_shape_a_word_names() -> None:
    text = "Collect the Green boxes, then every yellow ball and the blue-colored box"
    assert delexicalize(text) == (
        "Collect the red balls, then every red ball and the red-colored ball"
    )


def test_bound_features_context_half_cannot_tell_colours_apart() -> None:
    enc = TextEncoder.tiny_random(seed=1, features="bound")
    assert enc.dim == 2 * enc.model_dim
    hidden, mask = enc.encode(["collect the green balls", "collect the red boxes"])
    d = enc.model_dim
    assert hidden.shape == (2, mask.shape[1], 2 * d)
    # the placeholder sentence is the same, so the contextual half is too ...
    assert torch.allclose(hidden[0, :, :d], hidden[1, :, :d], atol=1e-6)
    # ... while the word half differs exactly at the colour and the shape word
    differs = (hidden[0, :, d:] - hidden[1, :, d:]).abs().amax(-1) > 1e-6
    assert differs.sum() == 2
    cls_and_sep = [0, int(mask[0].sum()) - 1]
    assert hidden[0, cls_and_sep, d:].abs().max() == 0  # special tokens carry no word
    with pytest.raises(ValueError, match="accepted: contextual, bound"):
        TextEncoder.tiny_random(features="words")


def test_binding_gate_table_is_a_probability_and_ignores_padding() -> None:
    torch.manual_seed(0)
    gate = BindingGate(16, (2, 4))
    hidden = torch.randn(2, 6, 32)
    mask = torch.tensor([[1, 1, 1, 1, 0, 0], [1, 1, 1, 1, 1, 1]], dtype=torch.bool)
    table = gate(hidden, mask)
    assert table.shape == (2, 2, 4) and bool(((table > 0) & (table < 1)).all())
    alone = gate(hidden[:1, :4], mask[:1, :4])
    assert torch.allclose(alone, table[:1], atol=1e-6)
    with pytest.raises(ValueError, match="features='bound'"):
        gate(torch.randn(1, 3, 16), torch.ones(1, 3, dtype=torch.bool))


def test_gating_config_round_trip_picks_the_kind() -> None:
    torch.manual_seed(0)
    gate = BindingGate(16, (2, 4), key_dim=8)
    again = gating_from_config(json.loads(json.dumps(gate.config_dict())))
    assert isinstance(again, BindingGate)
    again.load_state_dict(gate.state_dict())
    x, m = torch.randn(1, 5, 32), torch.ones(1, 5, dtype=torch.bool)
    assert torch.equal(again(x, m), gate(x, m))
    plain = GatingModule(16, (2, 4), hidden=8).config_dict()
    assert isinstance(gating_from_config(plain), GatingModule)  # configs before "kind"
    with pytest.raises(ValueError, match="accepted: attention, binding"):
        gating_from_config({**plain, "kind": "grammar"})


def test_binding_gate_composes_pairs_by_its_documented_rules() -> None:
    """Hand-set weights: words are read by their likeness to the class names alone, and a
    colour word binds the word right after it. Then pairs never seen together come out
    exactly as the words say, so the gate's parts are wired as its docstring says."""
    enc = TextEncoder.tiny_random(seed=2, features="bound")
    gate = BindingGate(enc.model_dim, (2, 4), none_bias=40.0)
    gate.set_names(enc.word_vectors(BINDING_NAME_WORDS))
    with torch.no_grad():
        gate.word.weight.zero_()
        gate.name_scale.fill_(60.0)
        for p in (gate.query.weight, gate.query.bias, gate.key.weight, gate.key.bias):
            p.zero_()
        gate.distance[gate.MAX_DISTANCE + 1] = 20.0
    texts = [
        "collect the green ball and the red box",
        "collect the red ball and the green box",
        "collect the blue object",
        "collect the box",
    ]
    hidden, mask = enc.encode(texts)
    want = torch.zeros(4, 2, 4, dtype=torch.bool)
    want[0, 0, 2] = want[0, 1, 0] = want[1, 0, 0] = want[1, 1, 2] = True
    want[2, :, 1] = True  # "object": any shape
    want[3, 1, :] = True  # a shape no colour binds to: every colour
    assert torch.equal(gate(hidden, mask) > 0.5, want)


def _trainer(tmp_path: Path, out: str, *extra: str) -> Trainer:
    return easy_trainer(tmp_path, *SMALL, *extra, out=out)


def test_training_with_the_binding_gate_writes_a_loadable_checkpoint(tmp_path: Path) -> None:
    trainer = _trainer(tmp_path, "bind", "--gating", "binding", "--frames", "32")
    first = trainer.pretrain_gate(1)
    last = trainer.pretrain_gate(200)
    assert last < first / 2
    trainer.run()
    ckpt = load_checkpoint(tmp_path / "bind" / "checkpoint")
    assert ckpt.gating_config["kind"] == "binding" and ckpt.encoder_features == "bound"
    table = PolicyBundle(ckpt).gater().condition("pick up the blue box")
    assert table.shape == (2, 4)


def test_init_from_takes_the_policy_not_the_gate_and_names_a_size_mismatch(
    tmp_path: Path,
) -> None:
    first = _trainer(tmp_path, "a", "--frames", "32")
    first.run()
    source = str(tmp_path / "a" / "checkpoint")
    second = _trainer(tmp_path, "b", "--gating", "binding", "--init_from", source, "--frames", "16")
    theirs = load_checkpoint(source).state_dict
    for name, value in second.model.policy.state_dict().items():
        assert torch.equal(value, theirs["policy." + name]), name
    second.run()
    lineage = json.loads((tmp_path / "b" / "checkpoint" / "config.json").read_text())["lineage"]
    assert [link["path"] for link in lineage] == [source]
    assert lineage[0]["progress"]["frames"] == 32 and lineage[0]["gating"] == "attention"
    with pytest.raises(CheckpointError, match="hidden"):
        _trainer(tmp_path, "c", "--init_from", source, "--hidden", "64")


def test_probe_gate_prints_a_score_per_seed_and_refuses_bad_input(tmp_path: Path, capsys) -> None:
    from script_util import run_script

    # scripts/probe_gate.py's main in this process
    args = [
        "--encoder",
        "tiny-random-bert-0",
        "--train",
        "paper",
        "--test",
        "paper",
        "--steps",
        "3",
        "--seeds",
        "0,1",
    ]
    for gating in ("binding", "attention"):
        code, out, err = run_script("probe_gate", ["--gating", gating, *args], capsys)
        assert code == 0, err
        lines = out.strip().splitlines()
        assert [line.split(":")[0] for line in lines] == ["seed 0", "seed 1", gating]
        score = float(lines[-1].rsplit(" ", 1)[1])
        assert 0.0 <= score <= 1.0
    code, _, err = run_script("probe_gate", ["--policy", str(tmp_path / "none")], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "no checkpoint" in lines[0]
