#!/usr/bin/env python3
"""Training throughput: agent-frames/s of the real trainer, fast path against the plain
torch path in the same run, and at two world counts.

    python scripts/bench_train.py [--updates 6] [--num_worlds 64] [--scale_worlds 256]
        [--variants gated_attention ...] [--json OUT] [TRAIN FLAGS]

Each contender runs the real trainer (collect + PPO update) on the full world; one warm-up
update, then ``--updates`` timed ones. The contenders take turns update by update, so a
load that comes and goes on a shared machine falls on all of them alike:

- ``fast``: the default variant (gated_attention, with the binding gate and the PPO
  settings ``make train`` trains it with: 1 epoch x 1 minibatch, lr 2e-3; ``--gating
  attention`` for the paper's gate, ``--ppo_epochs 2 --ppo_minibatches 4`` for the trainer's
  defaults) as it trains, through the fast path (``findshape_policy/fast.py``), at
  ``--num_worlds``;
- ``reference``: the same model, settings and seed through the plain torch modules
  (nn.Conv2d on one-hot planes, the nn.LSTMCell loop), at ``--num_worlds``;
- ``fast@<scale_worlds>``: the fast path at ``--scale_worlds`` worlds.

``--variants`` adds other variants (fast path where they have one), timed the same way.
``--overlap`` adds ``fast+overlap``: the fast path training with ``--overlap`` (the next
rollout collected in a second thread, with a copy of the weights from before the update,
while the update runs: a policy lag of one update), which uses the second core.
The JSON has ``agent_frames_per_s`` (fast), ``reference_agent_frames_per_s`` and their
``ratio`` (wall clock), with ``--overlap`` also ``overlap_agent_frames_per_s`` and
``overlap_ratio`` (against the same reference), the same per CPU-second (``cpu_ratio``: on a
shared machine the load inflates CPU time less than wall time), the load average before and
after, torch threads, and every contender's figures.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("OMP_WAIT_POLICY", "passive")


# make train's PPO settings (the Makefile's TRAIN_FLAGS); flags given after override them.
MAKE_TRAIN_PPO = ("--ppo_epochs", "1", "--ppo_minibatches", "1", "--lr", "0.002")


class Contender:
    """One trainer with its worlds, stepped one collect + update at a time."""

    def __init__(self, train_args: list[str], fast: bool) -> None:
        import torch

        from findshape_policy.cli import parse_train_args
        from findshape_policy.train import Trainer
        from findshape_sim.core import BatchedWorld
        from findshape_sim.coverage import Coverage

        self.cfg = cfg = parse_train_args(train_args)
        self.trainer = Trainer(cfg)
        self.trainer.model.policy.fast = fast
        tasks = self.trainer.instructions.tasks
        self.world = BatchedWorld(cfg.num_worlds, cfg.world_config(), tasks, seed=0, parallel=False)
        self.obs = self.world.reset()
        self.coverage = Coverage(self.world)
        self.coverage.start(self.obs, self.world)
        self.memory = self.trainer.model.policy.initial_memory(cfg.num_worlds)
        self.keep = torch.ones(self.memory.shape[0])
        self.timings: list[tuple[float, float]] = []
        self.cpu = 0.0  # CPU seconds (all threads) of the timed updates

    def step(self, timed: bool) -> None:
        tr = self.trainer
        c0, t0 = time.process_time(), time.perf_counter()
        rollout, self.obs, self.memory, self.keep = tr.collect(
            self.world, self.obs, self.memory, self.keep, self.coverage
        )
        self.memory = self.memory.detach()
        t1 = time.perf_counter()
        tr.update(rollout)
        t2 = time.perf_counter()
        if timed:
            self.timings.append((t1 - t0, t2 - t1))
            self.cpu += time.process_time() - c0

    def result(self) -> dict:
        cfg = self.cfg
        frames = cfg.train_every_n_iters * cfg.num_worlds * cfg.num_agents * len(self.timings)
        collect = sum(t[0] for t in self.timings)
        update = sum(t[1] for t in self.timings)
        return {
            "agent_frames_per_s": frames / (collect + update),
            "agent_frames_per_cpu_s": frames / self.cpu,
            "collect_share": collect / (collect + update),
            "num_worlds": cfg.num_worlds,
            "fast": self.trainer.model.policy.fast,
            "parameters": sum(x.numel() for x in self.trainer.model.parameters()),
        }


class OverlappedContender(Contender):
    """``Contender`` training with ``--overlap`` as the trainer does: the next rollout is
    collected in a second thread, with the weights from before the update, while the
    update runs; a turn ends when both have finished, so it never runs into another
    contender's turn."""

    def __init__(self, train_args: list[str]) -> None:
        from findshape_policy.train import OverlappedCollection

        super().__init__([*train_args, "--overlap", "true"], fast=True)
        self.overlap = OverlappedCollection(self.trainer)
        self.ahead = None

    def _collect(self):
        return self.overlap.collect(self.world, self.obs, self.memory, self.keep, self.coverage)

    def step(self, timed: bool) -> None:
        c0, t0 = time.process_time(), time.perf_counter()
        ahead, self.ahead = self.ahead, None
        rollout, self.obs, self.memory, self.keep = ahead.result() if ahead else self._collect()
        self.memory = self.memory.detach()
        self.ahead = self.overlap.submit(self.world, self.obs, self.memory, self.keep,
                                         self.coverage)  # fmt: skip
        self.trainer.update(rollout)
        self.ahead.future.exception()  # wait for the collection; its result is taken next turn
        if timed:
            self.timings.append((0.0, time.perf_counter() - t0))
            self.cpu += time.process_time() - c0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--updates", type=int, default=6)
    p.add_argument("--num_worlds", type=int, default=64)
    p.add_argument("--scale_worlds", type=int, default=256, help="0: skip")
    p.add_argument("--algo", default="ppo", choices=("ppo", "a2c"))
    p.add_argument("--variants", nargs="*", default=[], help="other variants to time too")
    p.add_argument("--overlap", action="store_true", help="also time fast+overlap")
    p.add_argument("--encoder", default="default")
    p.add_argument("--gating", default="binding", help="the shipped checkpoint's gate (make train)")
    p.add_argument("--json", default=None)
    args, train_flags = p.parse_known_args(argv)  # anything else is a training flag

    import torch

    from findshape_policy.training_log import peak_rss_mb

    def train_args(variant: str, worlds: int) -> list[str]:
        return [
            *MAKE_TRAIN_PPO,
            *("--variant", variant, "--num_worlds", str(worlds), "--algo", args.algo),
            *("--encoder", args.encoder, "--curriculum", "none"),
            # the binding gate needs the table gate of gated_attention
            *("--gating", args.gating if variant == "gated_attention" else "attention"),
            *("--progress", "false"),
            *("--out", "/tmp/bench_train", *train_flags),
        ]

    load_before = os.getloadavg()
    contenders = {
        "fast": Contender(train_args("gated_attention", args.num_worlds), fast=True),
        "reference": Contender(train_args("gated_attention", args.num_worlds), fast=False),
    }
    if args.scale_worlds:
        contenders[f"fast@{args.scale_worlds}"] = Contender(
            train_args("gated_attention", args.scale_worlds), fast=True
        )
    if args.overlap:
        contenders["fast+overlap"] = OverlappedContender(
            train_args("gated_attention", args.num_worlds)
        )
    for variant in args.variants:
        contenders[variant] = Contender(train_args(variant, args.num_worlds), fast=True)
    for i in range(args.updates + 1):  # the first update warms up
        for contender in contenders.values():
            contender.step(timed=i > 0)
    load_after = os.getloadavg()

    results = {name: c.result() for name, c in contenders.items()}
    fast, ref = results["fast"], results["reference"]
    doc = {
        "agent_frames_per_s": fast["agent_frames_per_s"],
        "reference_agent_frames_per_s": ref["agent_frames_per_s"],
        "ratio": fast["agent_frames_per_s"] / ref["agent_frames_per_s"],
        # CPU time is what a shared machine's load inflates least: the ratio that way too.
        "cpu_ratio": fast["agent_frames_per_cpu_s"] / ref["agent_frames_per_cpu_s"],
        "num_worlds": args.num_worlds,
        "scale_worlds": args.scale_worlds,
        "algo": args.algo,
        "updates": args.updates,
        "train_flags": train_flags,
        "load_average_before": load_before,
        "load_average_after": load_after,
        "torch_threads": torch.get_num_threads(),
        "peak_rss_mb": peak_rss_mb(),
        "contenders": results,
    }
    if args.scale_worlds:
        scaled = results[f"fast@{args.scale_worlds}"]["agent_frames_per_s"]
        doc["scale_ratio"] = scaled / fast["agent_frames_per_s"]
    if args.overlap:
        overlapped = results["fast+overlap"]["agent_frames_per_s"]
        doc["overlap_agent_frames_per_s"] = overlapped
        doc["overlap_ratio"] = overlapped / ref["agent_frames_per_s"]
    for name, r in results.items():
        print(
            f"{name:18s} {r['agent_frames_per_s']:8.0f} agent-frames/s "
            f"({r['agent_frames_per_cpu_s']:6.0f} per CPU-second)  "
            f"({r['num_worlds']} worlds, collect {100 * r['collect_share']:.0f}%, "
            f"{r['parameters']:,} parameters)",
            flush=True,
        )
    print(
        f"fast / reference: {doc['ratio']:.2f}x (per CPU-second {doc['cpu_ratio']:.2f}x)"
        + (
            f"; {args.scale_worlds} / {args.num_worlds} worlds: {doc['scale_ratio']:.2f}x"
            if args.scale_worlds
            else ""
        )
        + (f"; fast+overlap / reference: {doc['overlap_ratio']:.2f}x" if args.overlap else "")
        + f"; load average {load_before[0]:.2f} before, {load_after[0]:.2f} after; "
        f"{doc['torch_threads']} torch thread(s); peak RSS {doc['peak_rss_mb']:.0f} MB"
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(doc, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
