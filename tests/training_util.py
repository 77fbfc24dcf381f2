"""Shared by the training tests: a tiny encoder and an easy level to train on quickly."""

from __future__ import annotations

import json
from pathlib import Path

from findshape_policy.cli import parse_train_args
from findshape_policy.train import Trainer

# (a short probe rollout for the action-probability figure: the figure is checked, not its
# figures)
TINY = [
    "--encoder",
    "tiny-random-bert-0",
    "--progress",
    "false",
    "--curriculum",
    "none",
    "--probe_steps",
    "20",
]
# An easy level: one agent in a 3x3 room with one ball and one box.
EASY = [
    "--size",
    "5",
    "--num_agents",
    "1",
    "--num_balls",
    "1",
    "--num_boxes",
    "1",
    "--max_steps",
    "16",
]


def easy_instructions(tmp_path: Path) -> str:
    """Two one-target instructions in the paper's JSON format; returns the file's path."""
    entries = [
        {"instruction": "collect the red ball", "targets": [{"shape": "ball", "color": "red"}]},
        {"instruction": "pick up the blue box", "targets": [{"shape": "box", "color": "blue"}]},
    ]
    path = tmp_path / "easy.json"
    path.write_text(json.dumps(entries))
    return str(path)


def easy_trainer(tmp_path: Path, *extra: str, out: str = "run") -> Trainer:
    """A Trainer on the easy level with the tiny encoder, writing to tmp_path / out."""
    args = [
        *TINY,
        *EASY,
        "--instructions_path",
        easy_instructions(tmp_path),
        "--out",
        str(tmp_path / out),
        *extra,
    ]
    return Trainer(parse_train_args(args))
