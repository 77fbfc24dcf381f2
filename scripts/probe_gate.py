#!/usr/bin/env python3
"""How well does a language module read instructions it was not trained on? (minutes, CPU)

    python scripts/probe_gate.py --gating binding --train compositional_train \
        --test compositional_test --seeds 0,1,2
    python scripts/probe_gate.py --policy default --test heldout_phrasings

Without ``--policy``: for each seed, a new table gate (``--gating attention``: the paper's
module; ``binding``: the BindingGate) is fitted, supervised, to the target tables of the
``--train`` set (the labels of training's target loss), with no world and no policy; then
the share of ``--test`` instructions whose whole table it gets right (each entry thresholded
at 0.5) is printed. With ``--policy CHECKPOINT``: that checkpoint's own gate is scored.
An instruction whose table is right is one the policy is told correctly; it is not success
in the world (the policy's evaluation measures that), but it is minutes instead of hours.
"""

from __future__ import annotations

import argparse
import sys

import torch

from findshape_language.gating import GATING_KINDS, token_features


def exact(gating, hidden, mask, labels) -> float:
    with torch.no_grad():
        right = (gating(hidden, mask) > 0.5) == (labels > 0.5)
    return float(right.flatten(1).all(1).float().mean())


def read_table(table) -> str:
    from findshape_policy.model import TABLE_COLORS, TABLE_SHAPES
    from findshape_sim.constants import COLOR_NAMES, OBJECT_NAMES

    on = [
        f"{COLOR_NAMES[TABLE_COLORS[c]]} {OBJECT_NAMES[TABLE_SHAPES[s]]}"
        for s in range(table.shape[0])
        for c in range(table.shape[1])
        if table[s, c] > 0.5
    ]
    return ", ".join(on) or "nothing"


def show_wrong(gating, hidden, mask, labels, entries) -> None:
    with torch.no_grad():
        tables = gating(hidden, mask)
    for table, label, entry in zip(tables, labels, entries, strict=True):
        if not torch.equal(table > 0.5, label > 0.5):
            print(f"  {entry.instruction!r}: read {read_table(table)}; asks {read_table(label)}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gating", default="binding", choices=GATING_KINDS)
    p.add_argument("--policy", default=None, help="score this checkpoint's own gate instead")
    p.add_argument("--train", default="train", help="instruction set the gate is fitted to")
    p.add_argument("--test", default="heldout_phrasings", help="instruction set it is scored on")
    p.add_argument("--encoder", default="default")
    p.add_argument("--seeds", default="0", help="comma-separated, one fitted gate each")
    p.add_argument("--steps", type=int, default=800)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--show", action="store_true", help="print the test tables it gets wrong")
    args = p.parse_args(argv)
    from findshape_policy.checkpoint import CheckpointError
    from findshape_policy.instructed_policy import build_gating, make_encoder, name_gate
    from findshape_policy.loaded_policy import PolicyBundle
    from findshape_policy.model import ModelConfig
    from findshape_policy.train import fit_gate, table_labels
    from findshape_sim.baselines.common import target_table
    from findshape_sim.instructions import InstructionFileError, load_instructions

    torch.set_num_threads(1)
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
        bundle = PolicyBundle.load(args.policy) if args.policy else None
        sets = {name: load_instructions(name) for name in {args.train, args.test}}
    except (ValueError, CheckpointError, InstructionFileError) as exc:
        print(f"probe_gate.py: error: {exc}", file=sys.stderr)
        return 2
    if bundle is not None and not bundle.config.uses_table:
        print(
            "probe_gate.py: error: --policy needs a checkpoint with the table gate "
            f"(this one: {bundle.config.variant}, {bundle.config.gate_stage})",
            file=sys.stderr,
        )
        return 2
    if bundle is not None:
        ckpt = bundle.checkpoint
        encoder = make_encoder(ckpt.encoder, ckpt.encoder_features)
    else:
        encoder = make_encoder(args.encoder, token_features(args.gating))

    def data(name):
        entries = sets[name]
        hidden, mask = encoder.encode([e.instruction for e in entries.entries], grad=False)
        return hidden, mask, table_labels(torch.from_numpy(target_table(entries.tasks)))

    test = data(args.test)
    if bundle is not None:
        print(f"{args.policy}: {args.test} exact {exact(bundle.model.gating, *test):.3f}")
        if args.show:
            show_wrong(bundle.model.gating, *test, sets[args.test].entries)
        return 0
    train = data(args.train)
    scores = []
    for seed in seeds:
        torch.manual_seed(seed)
        cfg = ModelConfig(text_dim=encoder.dim)
        gating = build_gating(cfg, None, args.gating)
        name_gate(gating, encoder)
        loss = fit_gate(gating, *train, steps=args.steps, lr=args.lr)
        scores.append(exact(gating, *test))
        print(
            f"seed {seed}: loss {loss:.4f}  {args.train} exact {exact(gating, *train):.3f}  "
            f"{args.test} exact {scores[-1]:.3f}",
            flush=True,
        )
        if args.show:
            show_wrong(gating, *test, sets[args.test].entries)
    print(
        f"{args.gating}: {args.test} exact, mean over {len(seeds)} seeds: "
        f"{sum(scores) / len(scores):.3f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
