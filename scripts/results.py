#!/usr/bin/env python3
"""``make evaluate``: the README's results table, regenerated from the shipped checkpoint.

    python scripts/results.py [--policy default] [--compositional CHECKPOINT]
                              [--episodes 500] [--out docs/results.md]

Evaluates the learned policy next to the random, explorer and oracle baselines on each
generalization split, in the full paper world, and writes a Markdown table and a JSON file.
Evaluation seeds are never used by training (training derives its layouts from --seed 42).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
from pathlib import Path
from types import SimpleNamespace

os.environ.setdefault("OMP_WAIT_POLICY", "passive")

SPLITS = (
    # (label, instruction set, evaluation seed, which checkpoint)
    ("seen instructions, unseen layouts", "train", 1000, "main"),
    ("the paper's 20 target sets", "paper", 3000, "main"),
    ("unseen phrasings", "heldout_phrasings", 2000, "main"),
    ("unseen target combinations", "compositional_test", 4000, "compositional"),
)
BASELINES = ("random", "explorer", "oracle")


def _cell(m) -> str:
    steps = "–" if m.mean_steps is None else f"{m.mean_steps:.1f}"
    return f"{100 * m.success_rate:.1f}% / {100 * m.precision:.1f}% / {steps}"


def _weights_id(spec: str) -> str:
    """The first 12 hex digits of the SHA-256 of a checkpoint's weights file."""
    from findshape_policy.checkpoint import WEIGHTS, resolve

    return hashlib.sha256((resolve(spec) / WEIGHTS).read_bytes()).hexdigest()[:12]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy", default="default")
    p.add_argument(
        "--compositional",
        default=None,
        help="checkpoint trained without the reserved pairs (compositional split)",
    )
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument("--out", default="docs/results.md")
    p.add_argument(
        "--reuse",
        action="store_true",
        help="keep the baselines' cells of the existing JSON that match (same split, "
        "policy, seed and episodes) instead of evaluating them again",
    )
    args = p.parse_args(argv)

    import torch

    torch.set_num_threads(1)
    from findshape_policy.actor import load_actor
    from findshape_policy.checkpoint import CheckpointError, load_checkpoint
    from findshape_sim.baselines import make_baseline
    from findshape_sim.evaluation import evaluate

    try:
        meta = load_checkpoint(args.policy).meta
        weights = {c: _weights_id(c) for c in (args.policy, args.compositional) if c}
    except CheckpointError as exc:
        print(f"results.py: error: {exc}", file=sys.stderr)
        return 2
    rows, doc = [], {"policy": args.policy, "episodes": args.episodes, "splits": []}
    out = Path(args.out)
    previous = {}
    if args.reuse and out.with_suffix(".json").exists():
        old = json.loads(out.with_suffix(".json").read_text())
        if old.get("episodes") == args.episodes:
            previous = {(e["split"], e["policy"], e["seed"]): e for e in old["splits"]}
    for label, split, seed, which in SPLITS:
        ckpt = args.policy if which == "main" else args.compositional
        cells = {}
        for name in ("ours", *BASELINES):
            if name == "ours" and ckpt is None:
                cells[name] = None
                continue
            # A checkpoint cell is never kept: it acts on what the reader reads, and the
            # reader's code and weights change without the checkpoint's.
            policy = f"{ckpt}@{weights[ckpt]}" if name == "ours" else name
            kept = previous.get((label, policy, seed)) if name != "ours" else None
            if kept is not None:
                cells[name] = SimpleNamespace(**kept["overall"])
                doc["splits"].append(kept)
                print(f"{label:36s} {name:9s} {_cell(cells[name])}  (kept)", flush=True)
                continue
            actor = load_actor(ckpt, seed=seed) if name == "ours" else make_baseline(name, seed)
            t0 = time.time()
            result = evaluate(actor, split, episodes=args.episodes, seed=seed)
            cells[name] = result.overall
            print(
                f"{label:36s} {name:9s} {_cell(result.overall)}  ({time.time() - t0:.1f}s)",
                flush=True,
            )
            doc["splits"].append(
                {
                    **result.to_json(),
                    "split": label,
                    "instructions": split,
                    "seed": seed,
                    "policy": policy,
                }
            )
        rows.append((label, split, cells))

    progress = meta.get("progress", {})
    frames = [link.get("progress", {}).get("agent_frames", 0) for link in meta.get("lineage", [])]
    frames.append(progress.get("agent_frames", 0))
    trained = f"{frames[0]:,} training agent-frames"
    if len(frames) > 1:
        trained = (
            f"{sum(frames):,} training agent-frames in {len(frames)} runs, each started "
            f"from the one before: {' + '.join(f'{f:,}' for f in frames)}"
        )
    gating = (meta.get("gating") or {}).get("kind", "attention")
    lines = [
        "<!-- generated by `make evaluate` (scripts/results.py); do not edit by hand -->",
        f"Policy: `{args.policy}` (variant `{meta['model']['variant']}`, {gating} gate, "
        f"{trained}). Full world: 20x20, "
        f"3 agents, 7x7 views, 10 balls + 10 boxes, 200 steps; {args.episodes} episodes per "
        "cell. Each cell: success / precision / mean steps on success.",
        "",
        "| split | instructions | ours | random | explorer | oracle |",
        "|---|---|---|---|---|---|",
    ]
    for label, split, cells in rows:
        ours = "not trained yet" if cells["ours"] is None else _cell(cells["ours"])
        lines.append(
            f"| {label} | `{split}` | {ours} | "
            + " | ".join(_cell(cells[b]) for b in BASELINES)
            + " |"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    Path(out.with_suffix(".json")).write_text(json.dumps(doc, indent=2) + "\n")
    print(f"wrote {out} and {out.with_suffix('.json')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
