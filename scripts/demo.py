#!/usr/bin/env python3
"""``make demo``: the whole suite on one instruction, with a bag and a GIF under out/demo/.

    python scripts/demo.py [--instruction TEXT] [--episodes N] [fleet.py options ...]

Runs scripts/fleet.py with the shipped policy checkpoint (``findshape_policy`` "default").
Without one it says so and uses an untrained checkpoint, so the wiring still shows (the
agents then wander). Writes out/demo/bag (rosbag2, MCAP) and out/demo/demo.gif; replay the
bag's frames with ``python -m findshape_ros.tools.bag_to_gif out/demo/bag replay.gif``.
Like fleet.py it keeps ROS traffic on this machine unless ``--network`` is passed on
(docs/ros.md, "Security").
"""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "demo"
DEFAULT_INSTRUCTION = "collect the red boxes and the blue balls"


def load_fleet():
    spec = importlib.util.spec_from_file_location("fleet", ROOT / "scripts" / "fleet.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def pick_checkpoint(num_agents: int) -> str:
    """ "default" when the shipped checkpoint loads; else an untrained one, with a notice."""
    try:
        from findshape_policy.checkpoint import load_checkpoint

        load_checkpoint("default")
        return "default"
    except Exception as e:  # missing, or not loadable: say why, then carry on untrained
        reason = str(e).splitlines()[0][:200] if str(e) else type(e).__name__
    print(
        "NOTICE: no usable trained checkpoint ships with findshape_policy yet "
        f"({reason}).\nNOTICE: running with an UNTRAINED policy: the agents will wander "
        "and rarely succeed. Train one with `make train`.",
        flush=True,
    )
    from findshape_policy.untrained import make_untrained_checkpoint

    path = OUT / "untrained"
    if not (path / "model.safetensors").exists():
        make_untrained_checkpoint(path, num_agents=num_agents)
    return str(path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--instruction", default=DEFAULT_INSTRUCTION)
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--num-agents", type=int, default=3)
    parser.add_argument(
        "--step-hz",
        type=float,
        default=15.0,
        help="steps per second, slow enough to watch the progress line",
    )
    args, rest = parser.parse_known_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    bag = OUT / "bag"
    if bag.exists():
        shutil.rmtree(bag)  # the previous demo's bag; a bag is always a new folder
    checkpoint = pick_checkpoint(args.num_agents)
    fleet_args = [
        "--instruction",
        args.instruction,
        "--episodes",
        str(args.episodes),
        "--num-agents",
        str(args.num_agents),
        "--checkpoint",
        checkpoint,
        "--step-hz",
        str(args.step_hz),
        "--record",
        str(bag),
        "--gif",
        str(OUT / "demo.gif"),
        "--timeout",
        "900",
        *rest,
    ]
    shown = " ".join(repr(a) if " " in a else a for a in fleet_args)
    print(f"demo: python scripts/fleet.py {shown}", flush=True)
    return load_fleet().main(fleet_args)


if __name__ == "__main__":
    sys.exit(main())
