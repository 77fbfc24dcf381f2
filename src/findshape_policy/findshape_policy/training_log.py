"""What a training run writes as it goes: progress.csv and TensorBoard scalars (``RunLogger``),
the console progress bar and the peak resident memory."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import TYPE_CHECKING

from .config import TrainConfig

if TYPE_CHECKING:
    from .train import Trainer


def progress_bar(cfg: TrainConfig, start: int):
    if not cfg.progress:
        return None
    from tqdm import tqdm

    return tqdm(
        total=cfg.frames,
        initial=start,
        unit="frame",
        unit_scale=True,
        dynamic_ncols=True,
        mininterval=1.0,
    )


def peak_rss_mb() -> float:
    """Peak resident memory of this process (VmHWM), in MB."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


class RunLogger:
    """progress.csv (one row per update) and TensorBoard scalars, named by area."""

    COLUMNS = (
        "update",
        "frames",
        "agent_frames",
        "stage",
        "charts/agent_fps",
        "charts/success_rate",
        "charts/episode_return",
        "charts/episode_length",
        "charts/precision",
        "losses/policy",
        "losses/value",
        "losses/entropy",
        "losses/target",
        "losses/grad_norm",
        "losses/clipfrac",
        "charts/rss_mb",
    )

    def __init__(self, out: Path, enabled: bool, resume: bool) -> None:
        self.enabled = enabled
        self.writer = None
        if not enabled:
            return
        path = out / "progress.csv"
        fresh = not (resume and path.exists())
        self.file = path.open("w" if fresh else "a", newline="")
        self.csv = csv.writer(self.file)
        if fresh:
            self.csv.writerow(self.COLUMNS)
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(str(out / "tb"))
        except ImportError:  # tensorboard is optional
            self.writer = None

    def row(self, tr: Trainer, stats: dict, losses: dict, fps: float, stage: int) -> dict:
        a = tr.cfg.num_agents
        return {
            "update": tr.updates,
            "frames": tr.frames,
            "agent_frames": tr.frames * a,
            "stage": stage,
            "charts/agent_fps": fps * a,
            "charts/success_rate": stats["success"],
            "charts/episode_return": stats["return"],
            "charts/episode_length": stats["length"],
            "charts/precision": stats["precision"],
            "losses/policy": losses["policy"],
            "losses/value": losses["value"],
            "losses/entropy": losses["entropy"],
            "losses/target": losses["target"],
            "losses/grad_norm": losses["grad_norm"],
            "losses/clipfrac": losses["clipfrac"],
            "charts/rss_mb": peak_rss_mb(),
        }

    def log(self, tr: Trainer, stats: dict, losses: dict, fps: float, stage: int) -> None:
        if not self.enabled:
            return
        row = self.row(tr, stats, losses, fps, stage)
        self.csv.writerow([_fmt(row[c]) for c in self.COLUMNS])
        if tr.updates % 10 == 0:
            self.file.flush()
        if self.writer is not None:
            for k, v in row.items():
                if "/" in k and not (isinstance(v, float) and math.isnan(v)):
                    self.writer.add_scalar(k, v, row["agent_frames"])

    def line(self, tr: Trainer, stats: dict, losses: dict, fps: float, stage: int) -> str:
        return (
            f"U {tr.updates} | F {tr.frames * tr.cfg.num_agents:,}"
            f" | AFPS {fps * tr.cfg.num_agents:.0f}"
            f" | stage {stage} | success {stats['success']:.2f} | R {stats['return']:.0f}"
            f" | len {stats['length']:.0f} | prec {stats['precision']:.2f}"
            f" | pL {losses['policy']:.3f} vL {losses['value']:.3f} H {losses['entropy']:.2f}"
            f" tL {losses['target']:.3f}"
        )

    def close(self) -> None:
        if self.enabled:
            self.file.close()
            if self.writer is not None:
                self.writer.close()


def _fmt(v) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)
