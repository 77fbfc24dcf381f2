#!/usr/bin/env python3
"""Benchmark the language pipeline: load time, instruction -> gate latency, training memory.

    python scripts/bench_language.py [--json OUT] [--encoder NAME_OR_PATH] [--steps 1000]

Memory is measured as RSS growth per 100 training-like steps for
(a) ours: token states from the cache (encoder run once, no grad); each step computes the gate
    with grad, multiplies a fake observation, runs a small MLP; 200-step rollout, then
    backward + Adam. RSS must stay flat.
(b) the original pattern: each step encodes with gradients on (encoder in train mode) and
    writes the fused state into a preallocated buffer in place, so the buffer joins the graph
    and every step's graph stays alive. RSS grows; stopped early past --original-limit-mb.
It also reports the peak-RSS cost of fine-tuning the encoder's top 2 layers vs a frozen one.
RSS is read from /proc/self/status (Linux).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import os
import random
import sys
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

GATE_SHAPE = (7, 7, 18)  # the paper's gate: 7x7 view, 6 channels x 3 agents
ROLLOUT = 200


def rss_mb() -> tuple[float, float]:
    """(VmRSS, VmHWM) of this process in MiB."""
    values = {}
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(("VmRSS:", "VmHWM:")):
            key, kb, _ = line.split()
            values[key[:-1]] = int(kb) / 1024
    return values["VmRSS"], values["VmHWM"]


def reset_peak() -> None:
    """Reset VmHWM to the current RSS (Linux >= 4.0); harmless where not permitted."""
    with contextlib.suppress(OSError):
        Path("/proc/self/clear_refs").write_text("5")


def slope_per_100(samples: list[tuple[int, float]]) -> float:
    """Least-squares slope of RSS (MiB) over steps, per 100 steps."""
    if len(samples) < 2:
        return float("nan")
    xs, ys = [s for s, _ in samples], [r for _, r in samples]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    return 100 * sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sxx


def ten_word_instructions(n: int, seed: int = 0) -> list[str]:
    """n distinct ten-word instructions."""
    rng = random.Random(seed)
    lead = ["please", "now", "team", "agents", "robots", "everyone"]
    verbs = ["collect", "find", "locate", "gather", "fetch", "grab", "retrieve"]
    dets = ["the", "a", "each", "any", "every", "all", "some"]
    colors = ["red", "blue", "green", "yellow"]
    shapes = ["box", "ball", "boxes", "balls", "object", "objects"]
    joins = [("and", "then"), ("and", "also"), ("then", "also"), ("plus", "also")]
    out: set[str] = set()
    while len(out) < n:
        j = rng.choice(joins)
        words = [rng.choice(lead), rng.choice(verbs), rng.choice(dets), rng.choice(colors)]
        words += [rng.choice(shapes), *j, rng.choice(dets), rng.choice(colors)]
        words.append(rng.choice(shapes))
        assert len(words) == 10
        out.add(" ".join(words))
    return sorted(out, key=lambda _: rng.random())


def percentile(values: list[float], q: float) -> float:
    import numpy as np

    return float(np.percentile(values, q))


def bench_latency(gater, texts: list[str], warmup: list[str]) -> dict[str, float]:
    for text in warmup:
        gater.gate(text)
    cold, warm = [], []
    for text in texts:
        t0 = time.perf_counter()
        gater.gate(text)  # cache miss: normalise, tokenize, encoder, gate
        cold.append((time.perf_counter() - t0) * 1e3)
    for text in texts:
        t0 = time.perf_counter()
        gater.gate(text)  # hit: gate cached (the gating weights did not change)
        warm.append((time.perf_counter() - t0) * 1e3)
    import torch

    # Token states cached, gate recomputed: what a gate-cache miss after an update costs.
    recompute = []
    for text in texts:
        t0 = time.perf_counter()
        hidden, mask = gater.cache.get_batch([text])
        with torch.inference_mode():
            gater.gating(hidden, mask).numpy()
        recompute.append((time.perf_counter() - t0) * 1e3)
    return {
        "warm_gating_ms_median": percentile(recompute, 50),
        "warm_gating_ms_p99": percentile(recompute, 99),
        "cold_ms_median": percentile(cold, 50),
        "cold_ms_p99": percentile(cold, 99),
        "warm_ms_median": percentile(warm, 50),
        "warm_ms_p99": percentile(warm, 99),
    }


def _head(torch):
    from torch import nn

    n = 1
    for s in GATE_SHAPE:
        n *= s
    return nn.Sequential(nn.Flatten(), nn.Linear(n, 256), nn.ReLU(), nn.Linear(256, 9))


def run_ours(gater, texts: list[str], steps: int, seed: int = 0) -> dict[str, object]:
    """Cached no-grad token states; gate with grad per step; update every ROLLOUT steps."""
    import torch

    torch.manual_seed(seed)
    head = _head(torch)
    params = [*gater.gating.parameters(), *head.parameters(), *gater.encoder.trainable_parameters()]
    optim = torch.optim.Adam(params, lr=1e-4)
    gc.collect()
    start, _ = rss_mb()
    reset_peak()
    peak = start
    after_update: list[tuple[int, float]] = []
    losses = []
    t0 = time.perf_counter()
    for t in range(1, steps + 1):
        text = texts[(t - 1) // ROLLOUT % len(texts)]  # constant within an episode
        hidden, mask = gater.embed([text])
        gate = gater.gating(hidden, mask)
        obs = torch.rand(1, *GATE_SHAPE)
        losses.append(head(obs * gate).pow(2).mean())
        if t % ROLLOUT == 0:
            optim.zero_grad(set_to_none=True)
            torch.stack(losses).sum().backward()
            optim.step()
            losses.clear()
            after_update.append((t, rss_mb()[0]))
        if t % 10 == 0:
            peak = max(peak, rss_mb()[0])
    elapsed = time.perf_counter() - t0
    peak = max(peak, rss_mb()[1])
    return {
        "growth": slope_per_100(after_update),
        "samples": after_update,
        "peak_growth_mb": peak - start,
        "ms_per_step": elapsed / steps * 1e3,
    }


def run_original(encoder, gating, texts: list[str], steps: int, limit_mb: float) -> dict:
    """Per step: encode with grad in train mode, write the fused state into a buffer in place."""
    import torch

    saved_k = encoder.finetune_top_layers
    encoder.model.train()
    encoder.model.requires_grad_(True)
    buffer = torch.zeros(steps, *GATE_SHAPE)  # the preallocated replay buffer
    gc.collect()
    start, _ = rss_mb()
    samples = [(0, start)]
    t0 = time.perf_counter()
    done = 0
    for t in range(1, steps + 1):
        text = texts[(t - 1) // ROLLOUT % len(texts)]
        hidden, mask = encoder.encode([text], grad=True)
        fused = torch.rand(*GATE_SHAPE) * gating(hidden, mask)[0]
        buffer[t - 1] = fused  # in place: buffer joins the graph and chains every step
        done = t
        if t % 25 == 0:
            samples.append((t, rss_mb()[0]))
            if samples[-1][1] - start > limit_mb:
                break
    elapsed = time.perf_counter() - t0
    joined = buffer.grad_fn is not None  # the buffer did join the autograd graph
    del buffer, fused, hidden
    encoder.model.eval()
    encoder.set_finetune_top_layers(saved_k)
    return {
        "growth": slope_per_100(samples),
        "samples": samples,
        "steps": done,
        "total_growth_mb": samples[-1][1] - start,
        "buffer_joined_graph": joined,
        "ms_per_step": elapsed / max(done, 1) * 1e3,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", type=Path, help="write the figures to this JSON file")
    parser.add_argument("--encoder", default=None, help="HF name or local path (default MiniLM)")
    parser.add_argument("--steps", type=int, default=1000, help="training-like steps for (a)")
    parser.add_argument("--original-steps", type=int, default=300)
    parser.add_argument("--original-limit-mb", type=float, default=3072)
    parser.add_argument("--finetune-steps", type=int, default=ROLLOUT)
    parser.add_argument("--instructions", type=int, default=300, help="distinct, for latency")
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch intra-op threads (default 1: on a shared 2-core machine 2 OpenMP threads "
        "thrash as soon as anything else runs, 2-8x slower)",
    )
    args = parser.parse_args(argv)

    t0 = time.perf_counter()
    import torch

    from findshape_language import GatingModule, InstructionGater, TextEncoder

    torch.set_num_threads(args.threads)
    import transformers  # noqa: F401  (timed apart from the model load)

    import_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    encoder = TextEncoder(args.encoder)
    load_s = time.perf_counter() - t0
    torch.manual_seed(0)
    gater = InstructionGater(encoder, GatingModule(encoder.dim, GATE_SHAPE))
    load_avg = os.getloadavg()[0]
    print(
        f"encoder {encoder.name_or_path} (dim {encoder.dim}), {args.threads} torch threads, "
        f"{os.cpu_count()} CPUs, load average {load_avg:.1f}"
    )
    print(f"import torch+transformers {import_s:.2f} s; encoder load {load_s:.2f} s")

    texts = ten_word_instructions(args.instructions + 20, seed=0)
    lat = bench_latency(gater, texts[20:], warmup=texts[:20])
    print(
        f"gate latency over {args.instructions} distinct ten-word instructions: "
        f"cold (miss) median {lat['cold_ms_median']:.2f} ms, p99 {lat['cold_ms_p99']:.2f} ms; "
        f"warm (hit) median {lat['warm_ms_median']:.3f} ms, p99 {lat['warm_ms_p99']:.3f} ms; "
        f"token states cached, gate recomputed: median {lat['warm_gating_ms_median']:.3f} ms, "
        f"p99 {lat['warm_gating_ms_p99']:.3f} ms"
    )

    train_texts = texts[:5]
    ours = run_ours(gater, train_texts, args.steps)
    print(
        f"(a) ours, {args.steps} steps: RSS growth {ours['growth']:+.2f} MiB/100 steps "
        f"(after each update: {[round(r) for _, r in ours['samples']]} MiB), "
        f"peak +{ours['peak_growth_mb']:.1f} MiB, {ours['ms_per_step']:.2f} ms/step"
    )

    frozen = run_ours(gater, train_texts, args.finetune_steps, seed=1)
    encoder.set_finetune_top_layers(2)
    tuned = run_ours(gater, train_texts, args.finetune_steps, seed=1)
    encoder.set_finetune_top_layers(0)
    extra = tuned["peak_growth_mb"] - frozen["peak_growth_mb"]
    print(
        f"fine-tuning top 2 layers, {args.finetune_steps} steps: peak RSS growth "
        f"+{tuned['peak_growth_mb']:.1f} MiB vs frozen +{frozen['peak_growth_mb']:.1f} MiB "
        f"(extra {extra:+.1f} MiB); {tuned['ms_per_step']:.2f} vs {frozen['ms_per_step']:.2f} "
        "ms/step"
    )

    orig = run_original(encoder, gater.gating, train_texts, args.original_steps,
                        args.original_limit_mb)  # fmt: skip
    print(
        f"(b) original pattern, {orig['steps']} steps: RSS growth {orig['growth']:+.1f} MiB/100 "
        f"steps (total +{orig['total_growth_mb']:.0f} MiB), {orig['ms_per_step']:.1f} ms/step"
    )

    bars = {
        "cold_le_30ms": lat["cold_ms_median"] <= 30,
        "warm_le_1ms": lat["warm_ms_median"] <= 1,
        "ours_flat": abs(ours["growth"]) < 5,
        "original_grows": orig["growth"] > 20,
    }
    print("bars: " + ", ".join(f"{k} {'PASS' if v else 'FAIL'}" for k, v in bars.items()))
    result = {
        "encoder": encoder.name_or_path,
        "dim": encoder.dim,
        "threads": args.threads,
        "cpus": os.cpu_count(),
        "load_average_start": load_avg,
        "load_average_end": os.getloadavg()[0],
        "import_s": import_s,
        "encoder_load_s": load_s,
        "instructions": args.instructions,
        **lat,
        "steps": args.steps,
        "rss_growth_mb_per_100_steps": ours["growth"],
        "rss_after_updates_mb": ours["samples"],
        "peak_rss_growth_mb": ours["peak_growth_mb"],
        "ms_per_step": ours["ms_per_step"],
        "original_steps": orig["steps"],
        "original_rss_growth_mb_per_100_steps": orig["growth"],
        "original_rss_samples_mb": orig["samples"],
        "original_ms_per_step": orig["ms_per_step"],
        "finetune_steps": args.finetune_steps,
        "frozen_peak_rss_growth_mb": frozen["peak_growth_mb"],
        "finetune_top2_peak_rss_growth_mb": tuned["peak_growth_mb"],
        "finetune_top2_extra_peak_mb": extra,
        "bars": bars,
    }
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0 if all(bars.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
