#!/usr/bin/env python3
"""Training throughput: agent-frames/s and peak memory per variant, in one run.

    python scripts/bench_train.py [--updates 6] [--num_worlds 64] [--json OUT] [TRAIN FLAGS]

Each variant runs the real trainer (collect + PPO update) on the full world for a few updates
after one warm-up update; the ratios are against ``gated_attention`` in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("OMP_WAIT_POLICY", "passive")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--updates", type=int, default=6)
    p.add_argument("--num_worlds", type=int, default=64)
    p.add_argument("--algo", default="ppo", choices=("ppo", "a2c"))
    p.add_argument("--variants", nargs="+", default=["gated_attention", "paper", "concat", "blind"])
    p.add_argument("--encoder", default="default")
    p.add_argument("--json", default=None)
    args, train_flags = p.parse_known_args(argv)  # anything else is a training flag

    import torch

    from findshape_policy.cli import parse_train_args
    from findshape_policy.train import Trainer, peak_rss_mb
    from findshape_sim.core import BatchedWorld
    from findshape_sim.coverage import Coverage

    results = {}
    for variant in args.variants:
        cfg = parse_train_args(
            [
                "--variant",
                variant,
                "--num_worlds",
                str(args.num_worlds),
                "--algo",
                args.algo,
                "--encoder",
                args.encoder,
                "--curriculum",
                "none",
                "--progress",
                "false",
                "--out",
                "/tmp/bench_train",
                *train_flags,
            ]
        )
        tr = Trainer(cfg)
        world = BatchedWorld(
            cfg.num_worlds, cfg.world_config(), tr.instructions.tasks, seed=0, parallel=False
        )
        obs = world.reset()
        coverage = Coverage(world)
        coverage.start(obs, world)
        memory = tr.model.policy.initial_memory(cfg.num_worlds)
        keep = torch.ones(memory.shape[0])
        timings = []
        for i in range(args.updates + 1):
            t0 = time.perf_counter()
            rollout, obs, memory, keep = tr.collect(world, obs, memory, keep, coverage)
            t1 = time.perf_counter()
            tr.update(rollout)
            t2 = time.perf_counter()
            if i:  # the first update warms up
                timings.append((t1 - t0, t2 - t1))
        frames = cfg.train_every_n_iters * cfg.num_worlds * cfg.num_agents * len(timings)
        collect = sum(t[0] for t in timings)
        update = sum(t[1] for t in timings)
        results[variant] = {
            "agent_frames_per_s": frames / (collect + update),
            "collect_share": collect / (collect + update),
            "parameters": sum(x.numel() for x in tr.model.parameters()),
            "peak_rss_mb": peak_rss_mb(),
        }
        print(
            f"{variant:16s} {results[variant]['agent_frames_per_s']:8.0f} agent-frames/s  "
            f"(collect {100 * results[variant]['collect_share']:.0f}%, "
            f"{results[variant]['parameters']:,} parameters, "
            f"peak RSS {results[variant]['peak_rss_mb']:.0f} MB)",
            flush=True,
        )
    base = results.get("gated_attention", {}).get("agent_frames_per_s")
    if base:
        for r in results.values():
            r["ratio_vs_gated_attention"] = r["agent_frames_per_s"] / base
        print(
            "ratios vs gated_attention: "
            + ", ".join(f"{v} {r['ratio_vs_gated_attention']:.2f}x" for v, r in results.items())
        )
    doc = {
        "algo": args.algo,
        "num_worlds": args.num_worlds,
        "updates": args.updates,
        "train_flags": train_flags,
        "load_average": os.getloadavg(),
        "torch_threads": torch.get_num_threads(),
        "variants": results,
    }
    if args.json:
        with open(args.json, "w") as f:
            json.dump(doc, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
