#!/usr/bin/env python3
"""Evaluate a baseline or a learned policy on an instruction set; print a table, write JSON.

    python scripts/evaluate.py --policy oracle --instructions paper --episodes 500 --seed 0
    python scripts/evaluate.py --policy runs/x/checkpoint --json out/eval.json

``--policy`` is a baseline name (random, explorer, oracle) or a checkpoint folder / "default",
loaded with ``findshape_policy.actor.load_actor``. Any file in the paper's format works,
whatever its wording: episodes are scored against the file's targets, while a learned policy
acts on what the reader read from the text (a refused instruction counts as a failure).
``{"instruction": ..., "expect": "refuse"}`` entries are skipped, with a count. Any bad input
exits 2 with one line. See docs/evaluation.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, no usage block
        self.exit(2, f"evaluate.py: error: {message}\n")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = _Parser(description="Evaluate a fleet policy on an instruction set.")
    p.add_argument(
        "--policy",
        default="explorer",
        help="random | explorer | oracle | a checkpoint folder | default",
    )
    p.add_argument("--instructions", default="paper", help="a shipped set name or a JSON file")
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", dest="json_out", default=None, help="write the results here")
    p.add_argument("--batch", type=int, default=None, help="worlds stepped at once (all)")
    p.add_argument("--greedy", action="store_true", help="learned policy: argmax actions")
    for name in ("max_steps", "size", "num_agents", "num_balls", "num_boxes", "view_size"):
        p.add_argument(f"--{name}", type=int, default=None, help="world parameter")
    return p.parse_args(argv)


def _fail(message: str) -> int:
    print(f"evaluate.py: error: {message}", file=sys.stderr)
    return 2


def _make_actor(args: argparse.Namespace):
    from findshape_sim.baselines import BASELINES, make_baseline

    if args.policy in BASELINES:
        return make_baseline(args.policy, seed=args.seed)
    try:
        from findshape_policy.actor import load_actor
    except ImportError as err:
        raise RuntimeError(
            f"--policy {args.policy!r} is not a baseline ({', '.join(BASELINES)}) and learned "
            f"policies need findshape_policy.actor.load_actor, which is not available ({err})"
        ) from None
    try:
        return load_actor(args.policy, greedy=args.greedy, seed=args.seed)
    except Exception as err:
        raise RuntimeError(f"cannot load policy {args.policy!r}: {err}") from None


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    from findshape_sim.config import ConfigError, WorldConfig

    if args.episodes < 1:
        return _fail(f"--episodes {args.episodes}: must be >= 1")
    if args.batch is not None and args.batch < 1:
        return _fail(f"--batch {args.batch}: must be >= 1")
    world = {
        k: getattr(args, k)
        for k in ("max_steps", "size", "num_agents", "num_balls", "num_boxes", "view_size")
    }
    try:
        config = WorldConfig(**{k: v for k, v in world.items() if v is not None})
    except ConfigError as err:
        return _fail(f"bad world parameter: {err}")
    try:
        from findshape_sim.instructions import InstructionFileError, load_instructions
    except ImportError as err:
        return _fail(f"findshape_sim.instructions is not available: {err}")
    try:
        instructions = load_instructions(args.instructions)
    except (InstructionFileError, OSError, ValueError) as err:
        return _fail(f"--instructions {args.instructions!r}: {err}")
    skipped = len(instructions.refusals)
    if not instructions.entries:
        return _fail(
            f"--instructions {args.instructions!r}: no entries with targets to play "
            f"({skipped} 'expect: refuse' entries; score those with "
            "scripts/evaluate_language.py)"
        )
    try:
        actor = _make_actor(args)
    except RuntimeError as err:
        return _fail(str(err))

    from findshape_sim.evaluation import evaluate

    out = Path(args.json_out) if args.json_out else None
    if out is not None:
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            return _fail(f"--json {args.json_out!r}: cannot create its folder: {err}")
    try:
        result = evaluate(
            actor,
            instructions,
            episodes=args.episodes,
            seed=args.seed,
            config=config,
            batch=args.batch,
        )
    except (ConfigError, ValueError) as err:  # e.g. a task this world cannot hold
        return _fail(str(err))
    print(result.format_table())
    if skipped:
        print(f"skipped {skipped} 'expect: refuse' entries (nothing to play)")
    refused = list(getattr(actor, "refused", []))
    if refused:
        print(
            f"the reader refused {len(refused)} of {len(instructions.entries)} instructions "
            f"with targets (their episodes count as failures): {refused[:5]}"
        )
    data = result.to_json()
    data["skipped_refusal_entries"] = skipped
    data["reader_refused"] = refused
    if out is not None:
        try:
            out.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        except OSError as err:
            return _fail(f"--json {args.json_out!r}: cannot write: {err}")
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
