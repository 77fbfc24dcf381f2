"""Command-line front ends: flags from the config dataclass, one readable line on error."""

from __future__ import annotations

import argparse
import sys
from dataclasses import MISSING, fields

from .config import TrainConfig


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a bad flag as a single line and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see --help)\n")
        raise SystemExit(2)


def _bool(text: str) -> bool:
    low = text.lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true/false, got {text!r}")


def train_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="train.py",
        description="Train the FindShape fleet policy (A2C/PPO). Every TrainConfig field is a "
        "flag; the paper's Table 1 flags keep their names.",
    )
    for f in fields(TrainConfig):
        default = f.default if f.default is not MISSING else None
        kind = {bool: _bool, int: int, float: float}.get(type(default), str)
        names = [f"--{f.name}"]
        if "_" in f.name:
            names.append(f"--{f.name.replace('_', '-')}")
        parser.add_argument(
            *names, dest=f.name, type=kind, default=default, help=f"(default: {default!r})"
        )
    return parser


def parse_train_args(argv: list[str] | None = None) -> TrainConfig:
    args = train_parser().parse_args(argv)
    cfg = TrainConfig(**vars(args))
    problems = validate(cfg)
    if problems:
        sys.stderr.write(f"train.py: error: {problems[0]}\n")
        raise SystemExit(2)
    return cfg


def validate(cfg: TrainConfig) -> list[str]:
    from .config import GATE_STAGES, GATING_KINDS, PAPER_INPUTS, REWARD_SETS, VARIANTS

    out = []
    if cfg.variant not in VARIANTS:
        out.append(f"--variant {cfg.variant!r} is unknown; accepted: {', '.join(VARIANTS)}")
    if cfg.gate_stage not in GATE_STAGES:
        out.append(
            f"--gate_stage {cfg.gate_stage!r} is unknown; accepted: {', '.join(GATE_STAGES)}"
        )
    if cfg.gating not in GATING_KINDS:
        out.append(f"--gating {cfg.gating!r} is unknown; accepted: {', '.join(GATING_KINDS)}")
    elif cfg.gating == "binding" and (cfg.variant, cfg.gate_stage) != ("gated_attention", "table"):
        out.append("--gating binding needs --variant gated_attention --gate_stage table")
    if cfg.paper_input not in PAPER_INPUTS:
        out.append(
            f"--paper_input {cfg.paper_input!r} is unknown; accepted: {', '.join(PAPER_INPUTS)}"
        )
    if cfg.rewards not in REWARD_SETS:
        out.append(f"--rewards {cfg.rewards!r} is unknown; accepted: {', '.join(REWARD_SETS)}")
    if cfg.gate_pretrain_steps < 0:
        out.append(f"--gate_pretrain_steps {cfg.gate_pretrain_steps} must be >= 0")
    if cfg.algo not in ("a2c", "ppo"):
        out.append(f"--algo {cfg.algo!r} is unknown; accepted: a2c, ppo")
    for name in (
        "frames",
        "num_worlds",
        "train_every_n_iters",
        "max_steps",
        "num_agents",
        "threads",
        "checkpoint_every",
        "probe_steps",
    ):
        if getattr(cfg, name) < 1:
            out.append(f"--{name} {getattr(cfg, name)} must be >= 1")
    for name in ("aux_coef", "explore_bonus", "snapshot_every"):
        if getattr(cfg, name) < 0:
            out.append(f"--{name} {getattr(cfg, name)} must be >= 0")
    if cfg.num_episodes < 0:
        out.append(f"--num_episodes {cfg.num_episodes} must be >= 0 (0: use --frames)")
    if cfg.agent_view_size < 3 or cfg.agent_view_size % 2 == 0:
        out.append(f"--agent_view_size {cfg.agent_view_size} must be odd and >= 3")
    if not 0 < cfg.gamma <= 1 or not 0 <= cfg.gae_lambda <= 1:
        out.append("--gamma must be in (0, 1] and --gae_lambda in [0, 1]")
    return out
