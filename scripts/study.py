"""What the studies (``scripts/ablation.py``, ``scripts/paper.py``) share: train a run
through ``scripts/train.py`` unless it already finished, and one table cell of metrics."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def cell(m) -> str:
    """success | precision | mean steps, for a markdown table."""
    steps = "–" if m.mean_steps is None else f"{m.mean_steps:.1f}"
    return f"{100 * m.success_rate:.1f}% | {100 * m.precision:.1f}% | {steps}"


def train_run(run: Path, frames: int, flags: list[str]) -> dict | None:
    """``scripts/train.py --frames frames --out run flags`` unless ``run`` already holds a
    finished run of that budget (so a study resumes); its summary.json, or None if the
    training failed."""
    summary_path = run / "summary.json"
    finished = summary_path.exists() and json.loads(summary_path.read_text())["frames"] >= frames
    if not finished:
        cmd = [
            sys.executable,
            str(ROOT / "scripts" / "train.py"),
            *("--frames", str(frames), "--snapshot_every", "0", "--progress", "false"),
            *("--out", str(run), *flags),
        ]
        print("+ " + " ".join(cmd), flush=True)
        if subprocess.call(cmd) != 0:
            return None
    return json.loads(summary_path.read_text())
