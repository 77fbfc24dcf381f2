"""A training run's figures: mean action probabilities of a fixed probe rollout before and after
training (the paper's Figures 4-5) and the learning curve from progress.csv."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from findshape_sim.constants import NUM_ACTIONS
from findshape_sim.core import BatchedWorld

from .acting import FleetActing
from .instructed_policy import GateTable

if TYPE_CHECKING:
    from .train import Trainer


@torch.no_grad()
def action_probabilities(tr: Trainer, world_cfg, worlds: int = 16, steps: int = 200) -> np.ndarray:
    """Mean action probabilities over agents and steps of a fixed probe rollout (the paper's
    Figures 4-5), acting with the current policy."""
    world = BatchedWorld(worlds, world_cfg, tr.instructions.tasks, seed=2024, parallel=False)
    obs = world.reset()
    policy = tr.model.policy
    acting = FleetActing(policy, worlds, policy.cfg.num_agents, seed=0, device=tr.device)
    gates = GateTable(tr.model, tr.hidden, tr.mask)
    total = torch.zeros(NUM_ACTIONS)
    for _ in range(steps):
        task = torch.from_numpy(world.task_index).to(tr.device)
        probs = acting.step(torch.from_numpy(obs).to(tr.device), gates[task])
        total += probs.mean(dim=(0, 1)).cpu()
        obs, _, _, _, info = world.step(acting.choose(probs.cpu()).numpy())
        done = info["done_worlds"]
        if len(done):
            acting.reset(done)
    return (total / steps).numpy()


def plot_action_probabilities(before: np.ndarray, after: np.ndarray, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from findshape_sim.constants import ACTION_NAMES

    names = ACTION_NAMES[1:]
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.bar(x - 0.2, before[1:], 0.4, label="before training")
    ax.bar(x + 0.2, after[1:], 0.4, label="after training")
    ax.set_xticks(x, names)
    ax.set_ylabel("mean probability (over agents, steps)")
    ax.set_title("Action probabilities ('still' masked)")
    ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_learning_curve(csv_path: Path, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(csv_path.open()))
    if not rows:
        return
    x = np.array([float(r["agent_frames"]) for r in rows]) / 1e6
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    for ax, key, label in (
        (axes[0], "charts/success_rate", "success rate (training episodes)"),
        (axes[1], "charts/episode_return", "team return (training reward)"),
    ):
        y = np.array([float(r[key]) for r in rows])
        ax.plot(x, y)
        ax.set_xlabel("agent frames (millions)")
        ax.set_ylabel(label)
        stages = [float(r["stage"]) for r in rows]
        for i in range(1, len(stages)):
            if stages[i] != stages[i - 1]:
                ax.axvline(x[i], color="grey", ls="--", lw=0.8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
