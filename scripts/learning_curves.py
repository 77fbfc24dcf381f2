#!/usr/bin/env python3
"""Learning curves of several training runs on one figure: success and precision of the
training episodes against agent-frames and against wall-clock seconds, from each run's
``progress.csv``.

    python scripts/learning_curves.py RUN[=LABEL] ... --out FIGURE.png [--smooth 5]

A run is a ``scripts/train.py --out`` folder. Runs made under different machine loads
compare by frames, not by seconds (the figure's right-hand panels).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

PANELS = (("charts/success_rate", "success rate"), ("charts/precision", "precision"))


def read_run(folder: Path) -> dict[str, np.ndarray]:
    path = folder / "progress.csv"
    if not path.is_file():
        raise SystemExit(f"error: {path} not found (a run is a train.py --out folder)")
    rows = list(csv.DictReader(path.open()))
    if not rows:
        raise SystemExit(f"error: {path} has no rows yet")
    frames = np.array([float(r["agent_frames"]) for r in rows])
    fps = np.array([float(r["charts/agent_fps"]) for r in rows])
    out = {"agent_frames": frames, "seconds": frames / np.maximum(fps, 1e-9)}
    for key, _ in PANELS:
        out[key] = np.array([float(r[key]) if r[key] not in ("", "nan") else np.nan for r in rows])
    return out


def smooth(y: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return y
    kernel = np.ones(n) / n
    padded = np.concatenate([np.full(n - 1, y[0]), y])
    return np.convolve(np.nan_to_num(padded, nan=0.0), kernel, mode="valid")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", help="RUN folder, optionally =LABEL")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--smooth", type=int, default=5, help="moving average over N updates")
    a = p.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), squeeze=False)
    for spec in a.runs:
        folder, _, label = spec.partition("=")
        run = read_run(Path(folder))
        for row, (key, name) in enumerate(PANELS):
            y = smooth(run[key], a.smooth)
            for col, (x, xlabel) in enumerate(
                ((run["agent_frames"] / 1e6, "agent frames (millions)"),
                 (run["seconds"], "seconds (at that run's own speed)"))
            ):  # fmt: skip
                axes[row][col].plot(x, y, label=label or Path(folder).name)
                axes[row][col].set_xlabel(xlabel)
                axes[row][col].set_ylabel(name)
                axes[row][col].set_ylim(0, 1.02)
    axes[0][0].legend()
    fig.tight_layout()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=110)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
