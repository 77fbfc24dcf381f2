#!/usr/bin/env python3
"""Benchmark the path the language node runs: instruction text -> reading and table gate.

    python scripts/bench_language.py [--json OUT] [--n 300] [--threads 1]

Per instruction it times what ``LanguageNode.serve`` does before publishing:
``Reader.read`` (normalise, split into words, encoder, tagger, composer), the reading's
JSON and the ``gating`` message. ``cold``: every instruction new to the reader's cache
(distinct generated operator sentences); ``cached``: the same ones again. As a reference it
times the encoder's forward pass alone on the same sentences in the same run (the floor of
a cold reading) and prints the ratio. The machine's load average is printed with the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "passive")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")


def _ms(xs: list[float]) -> dict:
    xs = sorted(xs)
    return {"median_ms": 1e3 * statistics.median(xs), "p90_ms": 1e3 * xs[int(0.9 * len(xs))],
            "n": len(xs)}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=300, help="distinct instructions")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", dest="json_out", default=None)
    a = ap.parse_args(argv)

    import torch

    from findshape_language.corpus import generate
    from findshape_language.reader import load_reader, word_states
    from findshape_ros import ros_common as rc

    t0 = time.perf_counter()
    reader = load_reader(threads=a.threads)
    load_s = time.perf_counter() - t0
    texts = [e.text for e in generate(a.n, seed=11, split="heldout")]
    for t in texts[:5]:  # warm up, then forget them
        reader.read(t)
    reader._cache.clear()

    def serve(text: str) -> None:
        r = reader.read(text)
        r.to_json()
        if not r.refused:
            rc.gating_to_msg(r.table(), rc.TABLE_LABELS, stamp=r.id)

    timings: dict[str, list[float]] = {"cold": [], "cached": [], "encoder_only": []}
    for phase in ("cold", "cached"):
        for t in texts:
            s = time.perf_counter()
            serve(t)
            timings[phase].append(time.perf_counter() - s)
    from findshape_language.lexicon import words

    for t in texts:
        ws = [words(t)]
        s = time.perf_counter()
        word_states(reader.encoder, ws)
        timings["encoder_only"].append(time.perf_counter() - s)
    res = {k: _ms(v) for k, v in timings.items()}
    res["cold_over_encoder"] = res["cold"]["median_ms"] / res["encoder_only"]["median_ms"]
    res["load_s"] = load_s
    res["threads"] = torch.get_num_threads()
    res["loadavg"] = os.getloadavg()
    res["command"] = "python scripts/bench_language.py"
    print(
        f"reader loaded in {load_s:.1f} s; {a.n} distinct instructions, "
        f"{res['threads']} torch thread(s), load average {res['loadavg'][0]:.2f}"
    )
    for k in ("cold", "cached", "encoder_only"):
        print(f"  {k:13s} median {res[k]['median_ms']:8.3f} ms   p90 {res[k]['p90_ms']:8.3f} ms")
    print(f"  cold / encoder forward alone: {res['cold_over_encoder']:.2f}x")
    if a.json_out:
        out = Path(a.json_out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(res, indent=2) + "\n")
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
