#!/usr/bin/env python3
"""``make paper``: the paper's model as written, then the smallest changes that make it use
the instruction, one at a time, each trained at one frame budget on the full world and
evaluated; writes docs/paper.md (and .json) and the paper's Figures 4-5 for the model as
written. The default budget is the small level's (``--curriculum easy``, as ``make
ablation``): on the full world from scratch no row learns to choose within a budget a
session can afford (docs/paper.md).

    python scripts/paper.py [--frames 500000] [--curriculum easy|none] [--episodes 200]
                            [--rows NAME ...] [--out runs/paper] [--doc docs/paper.md]
                            [TRAIN FLAGS]

Each row adds one change to the row above it (``ROWS``). A row whose run already finished
at this budget is not trained again, so the command resumes; ``--rows`` runs a subset (the
table then shows only those). Training flags after the study's own pass to every row.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path

from study import ROOT, cell, train_run

os.environ.setdefault("OMP_WAIT_POLICY", "passive")

SEED = 5000  # evaluation seed, never used in training

# How we read the paper (docs/paper.md says why): A2C as in Mnih et al. (n-step returns over
# the rollout, entropy bonus), the paper's rewards, no curriculum, no shaping, no auxiliary
# loss; the rollout (truncated-BPTT) length 32 for every row.
AS_WRITTEN = [
    *("--variant", "paper", "--paper_input", "codes", "--rewards", "paper"),
    *("--algo", "a2c", "--gae_lambda", "1.0", "--explore_bonus", "0", "--aux_coef", "0"),
]

# (name, what changes, the flags that change it); each row keeps the changes above it.
ROWS: list[tuple[str, str, list[str]]] = [
    ("as_written", "the paper's model as written", []),
    ("onehot", "+ one-hot cell planes", ["--paper_input", "onehot"]),
    (
        "charged",
        "+ wrong pickups charged",
        ["--rewards", "training", "--wrong_pickup", "-200"],
    ),
    ("target_loss", "+ target loss", ["--aux_coef", "1"]),
    ("table_gate", "+ table gate", ["--paper_input", "table"]),
    ("per_agent", "+ per-agent encoder (our default model), A2C", ["--variant", "gated_attention"]),
    ("per_agent_ppo", "same, PPO (our default trainer)", ["--algo", "ppo", "--gae_lambda", "0.95"]),
]


def row_flags(name: str) -> list[str]:
    """The training flags of row ``name``: the paper's, then every change down to it."""
    flags = list(AS_WRITTEN)
    for row, _, change in ROWS:
        flags += change
        if row == name:
            return flags
    raise KeyError(name)


def at_wall(run: Path, seconds: float) -> dict:
    """The training statistics of ``run`` at ``seconds`` of its wall clock (its progress.csv
    row nearest before): for comparing two trainers at equal wall time."""
    rows = list(csv.DictReader((run / "progress.csv").open()))
    best, wall = rows[0], 0.0
    for r in rows:  # the logged rate is the run's mean so far, so frames / rate is its wall
        t = float(r["agent_frames"]) / max(float(r["charts/agent_fps"]), 1e-9)
        if t <= seconds:
            best, wall = r, t
    return {
        "wall_s": wall,
        "agent_frames": float(best["agent_frames"]),
        "success": float(best["charts/success_rate"]),
        "precision": float(best["charts/precision"]),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=500_000, help="fleet frames per row")
    p.add_argument(
        "--curriculum",
        default="easy",
        choices=("easy", "none"),
        help="easy: all on the small level (10x10, 3 + 3 objects, 100 steps); none: the full world",
    )
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--rows", nargs="+", default=[r[0] for r in ROWS], choices=[r[0] for r in ROWS])
    p.add_argument("--out", default="runs/paper")
    p.add_argument("--doc", default="docs/paper.md")
    p.add_argument(
        "--prose",
        default=str(ROOT / "docs" / "paper_prose.md"),
        help="the page's text around the table, split at '<!-- table -->'",
    )
    args, train_flags = p.parse_known_args(argv)

    import torch

    torch.set_num_threads(1)
    from findshape_policy.actor import load_actor
    from findshape_policy.config import TrainConfig
    from findshape_sim.config import RewardConfig
    from findshape_sim.constants import ACTION_NAMES
    from findshape_sim.evaluation import evaluate

    # Evaluated in the world the budget ends in, with the paper's reward.
    stages = TrainConfig(curriculum=args.curriculum, frames=args.frames).stages()
    trained = next(w for w, frames in reversed(stages) if frames > 0)
    world = replace(trained, rewards=RewardConfig())
    out, doc_path = Path(args.out), Path(args.doc)
    results: dict[str, dict] = {}
    for name, what, _ in ROWS:
        if name not in args.rows:
            continue
        run = out / name
        flags = [*row_flags(name), "--curriculum", args.curriculum, *train_flags]
        summary = train_run(run, args.frames, flags)
        if summary is None:
            print(f"paper.py: error: training row {name} failed", file=sys.stderr)
            return 1
        t0 = time.time()
        actor = load_actor(run / "checkpoint", seed=SEED)
        result = evaluate(actor, "train", episodes=args.episodes, seed=SEED, config=world)
        print(f"{name:14s} {cell(result.overall)}  ({time.time() - t0:.0f}s)", flush=True)
        results[name] = {
            "what": what,
            "flags": flags,
            "summary": summary,
            "metrics": result.overall,
            **result.to_json(),
        }

    from findshape_sim.baselines import make_baseline

    chance = evaluate(
        make_baseline("random", seed=SEED), "train", episodes=args.episodes, seed=SEED, config=world
    )
    prose = Path(args.prose).read_text().split("<!-- table -->")
    lines = [
        "<!-- generated by `make paper` (scripts/paper.py); the prose around the table is in",
        f"     {Path(args.prose).name}, read by the script; do not edit this file by hand -->",
        prose[0].rstrip(),
        "",
        f"Every row: `scripts/train.py --frames {args.frames}` ({3 * args.frames:,} "
        f"agent-frames, seed 42, `--curriculum {args.curriculum}`) in a {world.size}x"
        f"{world.size} world with {world.num_balls} balls + {world.num_boxes} boxes, "
        f"{world.max_steps} steps and 3 agents, then {args.episodes} evaluation episodes in "
        f"that world (sampled actions, `train` instructions, seed {SEED}, the paper's "
        "reward).",
        "",
        "| row | change | success | precision | mean steps | training wall | agent-frames/s |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        s = r["summary"]
        lines.append(
            f"| `{name}` | {r['what']} | {cell(r.pop('metrics'))} | {s['wall_s'] / 60:.0f} min "
            f"| {s['agent_frames'] / s['wall_s']:,.0f} |"
        )
    lines.append(f"| random baseline | – | {cell(chance.overall)} | – | – |")
    if "per_agent" in results and "per_agent_ppo" in results:
        a2c = results["per_agent"]["summary"]["wall_s"]
        same = {k: at_wall(out / k, a2c) for k in ("per_agent", "per_agent_ppo")}
        results["equal_wall"] = same
        lines += [
            "",
            f"A2C against PPO at equal wall time (the training episodes' statistics after "
            f"{a2c / 60:.0f} min, the A2C run's whole budget):",
            "",
            "| trainer | agent-frames | training success | training precision |",
            "|---|---|---|---|",
            *(
                f"| {'A2C' if k == 'per_agent' else 'PPO'} | {v['agent_frames']:,.0f} "
                f"| {100 * v['success']:.1f}% | {100 * v['precision']:.1f}% |"
                for k, v in same.items()
            ),
        ]
    if "as_written" in results:
        probs = results["as_written"]["summary"].get("action_probabilities")
        figure = doc_path.parent / doc_path.stem / "figures_4_5.png"
        figure.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out / "as_written" / "log_probs.png", figure)
        lines += [
            "",
            "The paper's Figures 4-5 for the model as written: mean action probabilities over "
            "the agents and 200 steps of a probe rollout (16 worlds), before and after "
            "training.",
            "",
            f"![Figures 4-5]({figure.relative_to(doc_path.parent)})",
        ]
        if probs:
            names = ACTION_NAMES[1:]
            lines += [
                "",
                "| | " + " | ".join(names) + " |",
                "|---" * (len(names) + 1) + "|",
                *(
                    f"| {when} | " + " | ".join(f"{x:.3f}" for x in probs[when][1:]) + " |"
                    for when in ("before", "after")
                ),
            ]
    if len(prose) > 1:
        lines += ["", prose[1].strip()]
    doc_path.parent.mkdir(parents=True, exist_ok=True)
    doc_path.write_text("\n".join(lines) + "\n")
    doc = {
        "frames": args.frames,
        "episodes": args.episodes,
        "seed": SEED,
        "rows": results,
        "random": chance.to_json(),
    }
    doc_path.with_suffix(".json").write_text(json.dumps(doc, indent=2, default=str) + "\n")
    print(f"wrote {doc_path} and {doc_path.with_suffix('.json')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
