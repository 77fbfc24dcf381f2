"""Generate the corpus and train the reader's word tagger (supervised, not RL).

    python -m findshape_language.train_reader          (make reader; --help lists the flags)

The encoder stays frozen: each corpus sentence is encoded once, then ``--members`` taggers
train on the stored word states, one seed each; the reader reads their mean. Prints, per
epoch, the loss, the tag accuracy and the exact-match share of readings on the validation
split, and at the end the figures of the validation and held-out splits (``corpus.py`` says
what is held out), for the ensemble and each member, written to ``training.json`` beside
the weights.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from . import lexicon as lx
from .corpus import Example, generate
from .encoder import TextEncoder
from .reader import (
    SHIPPED_DIR,
    TaggerEnsemble,
    WordTagger,
    decide,
    pad,
    unlisted_words,
    word_states,
)


@dataclass
class ReaderTrainConfig:
    train_sentences: int = 16000
    val_sentences: int = 800
    heldout_sentences: int = 1200
    seed: int = 1  # the corpus's seed, and the first member's
    members: int = 4  # taggers from seeds seed, seed + 1, ...; the reader reads their mean
    epochs: int = 14
    batch: int = 128
    lr: float = 2e-3
    hidden: int = 128
    heads: int = 4
    layers: int = 1
    ambiguity: float = 0.25
    hint_dropout: float = 0.2  # share of listed words whose lexicon hint is hidden in training
    encoder: str = "default"
    encoder_layers: int = 2  # the lower blocks of the encoder: a third of its cost
    max_tokens: int = 256
    threads: int = 2


def encode(encoder: TextEncoder, examples: list[Example], batch: int = 64) -> list[torch.Tensor]:
    """Word states of every example, encoded in batches of similar length (less padding)."""
    order = sorted(range(len(examples)), key=lambda i: len(examples[i].words))
    out: list[torch.Tensor | None] = [None] * len(examples)
    for i in range(0, len(order), batch):
        idx = order[i : i + batch]
        for j, s in zip(idx, word_states(encoder, [examples[j].words for j in idx]), strict=True):
            out[j] = s
    return out


def tensors(examples: list[Example], states: list[torch.Tensor]):
    hints = [torch.tensor(lx.hint_features(e.words)) for e in examples]
    labels = [torch.tensor([lx.TAG_INDEX[t] for t in e.tags]) for e in examples]
    return states, hints, labels


def drop_hints(h: torch.Tensor, p: float, rng: np.random.Generator) -> torch.Tensor:
    """Hide the lexicon hint of a share ``p`` of the words that have one (they look like
    words the lexicon does not list), so the tagger also learns to read words from the
    encoder's states: what it needs for synonyms the lexicon lacks."""
    if p <= 0:
        return h
    classes = 2 * len(lx.HINT_CLASSES)
    listed = h[..., :classes].sum(-1) > 0
    drop = listed & torch.from_numpy(rng.random(listed.shape) < p)
    h = h.clone()
    h[..., :classes][drop] = 0.0
    h[..., -1][drop] = 1.0
    return h


def batches(n: int, size: int, rng: np.random.Generator | None):
    order = rng.permutation(n) if rng is not None else np.arange(n)
    for i in range(0, n, size):
        yield order[i : i + size]


def predict(tagger: nn.Module, data, idx) -> list[np.ndarray]:
    states, hints, _ = data
    x, mask = pad([states[i] for i in idx])
    h, _ = pad([hints[i] for i in idx])
    with torch.inference_mode():
        p = tagger(x, h, mask).softmax(-1)
    return [p[j, : len(states[i])].numpy() for j, i in enumerate(idx)]


def score(tagger: nn.Module, examples: list[Example], data, ambiguity: float) -> dict:
    """The figures ``evaluate_language.py`` reports, over generated examples."""
    tagger.eval()
    right = refused_ok = false_ref = misread = valid = refuse = 0
    tag_right = tag_total = 0
    for idx in batches(len(examples), 256, None):
        for i, probs in zip(idx, predict(tagger, data, idx), strict=True):
            ex = examples[i]
            comp, _ = decide(ex.words, probs, ambiguity, unlisted_words(ex.words))
            pred = probs.argmax(1)
            tag_right += int((pred == data[2][i].numpy()).sum())
            tag_total += len(pred)
            if ex.kinds is None:
                refuse += 1
                refused_ok += comp.refused
                misread += not comp.refused
            else:
                valid += 1
                right += comp.kinds == ex.kinds
                false_ref += comp.refused
                misread += (not comp.refused) and comp.kinds != ex.kinds
    return {
        "entries": len(examples),
        "exact_match": right / max(valid, 1),
        "refused_when_expected": refused_ok / max(refuse, 1),
        "false_refusals": false_ref / max(valid, 1),
        "misread": misread / max(len(examples), 1),
        "tag_accuracy": tag_right / max(tag_total, 1),
    }


def fit(cfg: ReaderTrainConfig, seed: int, dim: int, data: dict, splits: dict):
    """One tagger trained from ``seed``: (tagger, per-epoch history)."""
    torch.manual_seed(seed)
    tagger = WordTagger(dim, cfg.hidden, cfg.heads, cfg.layers)
    opt = torch.optim.AdamW(tagger.parameters(), lr=cfg.lr, weight_decay=1e-4)
    n = len(splits["train"])
    steps = cfg.epochs * ((n + cfg.batch - 1) // cfg.batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, cfg.lr, total_steps=steps, pct_start=0.1)
    rng = np.random.default_rng(seed)
    loss_fn = nn.CrossEntropyLoss()
    history = []
    states, hints, labels = data["train"]
    for epoch in range(cfg.epochs):
        tagger.train()
        t2, total = time.perf_counter(), 0.0
        for idx in batches(n, cfg.batch, rng):
            x, mask = pad([states[i] for i in idx])
            h, _ = pad([hints[i] for i in idx])
            h = drop_hints(h, cfg.hint_dropout, rng)
            y, _ = pad([labels[i][:, None] for i in idx])
            logits = tagger(x, h, mask)
            loss = loss_fn(logits[mask], y[..., 0].long()[mask])
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss.detach()) * len(idx)
        val = score(tagger, splits["validation"], data["validation"], cfg.ambiguity)
        history.append({"seed": seed, "epoch": epoch + 1, "loss": total / n, **val})
        print(f"[train] seed {seed} epoch {epoch + 1:2d} loss {total / n:.4f} tags "
              f"{val['tag_accuracy']:.4f} exact {val['exact_match']:.4f} refused "
              f"{val['refused_when_expected']:.4f} misread {val['misread']:.4f} "
              f"({time.perf_counter() - t2:.1f} s)", flush=True)  # fmt: skip
    return tagger.eval(), history


def train(cfg: ReaderTrainConfig, out: Path) -> dict:
    torch.set_num_threads(cfg.threads)
    t0 = time.perf_counter()
    splits = {
        "train": generate(cfg.train_sentences, cfg.seed, "train"),
        "validation": generate(cfg.val_sentences, cfg.seed + 1000, "train"),
        "heldout": generate(cfg.heldout_sentences, cfg.seed, "heldout"),
    }
    train_texts = {e.text for e in splits["train"]}
    for name in ("validation", "heldout"):
        splits[name] = [e for e in splits[name] if e.text not in train_texts]
    print(f"[corpus] {', '.join(f'{k} {len(v)}' for k, v in splits.items())} sentences "
          f"({time.perf_counter() - t0:.1f} s)", flush=True)  # fmt: skip
    encoder = TextEncoder(None if cfg.encoder == "default" else cfg.encoder,
                          max_tokens=cfg.max_tokens, layers=cfg.encoder_layers)  # fmt: skip
    t1 = time.perf_counter()
    data = {k: tensors(v, encode(encoder, v)) for k, v in splits.items()}
    n_words = sum(len(e.words) for v in splits.values() for e in v)
    print(f"[encode] {n_words} words through {encoder.name_or_path} in "
          f"{time.perf_counter() - t1:.1f} s", flush=True)  # fmt: skip

    fits = [fit(cfg, cfg.seed + k, encoder.model_dim, data, splits)
            for k in range(cfg.members)]  # fmt: skip
    tagger = TaggerEnsemble([t for t, _ in fits])
    history = [row for _, h in fits for row in h]
    results = {k: score(tagger, splits[k], data[k], cfg.ambiguity)
               for k in ("validation", "heldout")}  # fmt: skip
    if cfg.members > 1:  # what reading the mean adds over each member alone
        for k in ("validation", "heldout"):
            results[f"{k}_per_member"] = [score(m, splits[k], data[k], cfg.ambiguity)
                                          for m in tagger.members]  # fmt: skip
    wall = time.perf_counter() - t0
    for k, rows in results.items():
        for v in rows if isinstance(rows, list) else [rows]:
            print(f"[result] {k}: " + ", ".join(f"{m} {x:.4f}" if isinstance(x, float) else
                                                f"{m} {x}" for m, x in v.items()))  # fmt: skip
    print(f"[done] {wall:.0f} s wall; weights in {out}", flush=True)

    from safetensors.torch import save_file

    out.mkdir(parents=True, exist_ok=True)
    save_file({k: v.contiguous() for k, v in tagger.state_dict().items()},
              str(out / "tagger.safetensors"))  # fmt: skip
    config = {"encoder": {"name_or_path": cfg.encoder, "max_tokens": cfg.max_tokens,
                          "dim": encoder.dim, "layers": encoder.layers},
              "tagger": tagger.config_dict(), "ambiguity": cfg.ambiguity,
              "train_config": asdict(cfg)}  # fmt: skip
    (out / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    summary = {"command": "make reader", "wall_s": round(wall, 1), "history": history,
               "results": results, "train_config": asdict(cfg)}  # fmt: skip
    (out / "training.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=SHIPPED_DIR)
    for field, value in asdict(ReaderTrainConfig()).items():
        ap.add_argument(f"--{field}", type=type(value), default=value)
    a = vars(ap.parse_args(argv))
    out = a.pop("out")
    train(ReaderTrainConfig(**a), out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
