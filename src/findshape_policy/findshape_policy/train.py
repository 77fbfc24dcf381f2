"""Advantage actor-critic (A2C, or PPO's clipped update) for the FindShape fleet.

Read top to bottom: set up -> for each update: collect a rollout -> compute advantages ->
update -> log -> checkpoint. Experience collection (``collect``) is separate from the
update (``update``). Run through ``scripts/train.py``; ``torchrun --nproc_per_node N`` makes
it data-parallel (each rank its own worlds, gradients all-reduced).
"""

from __future__ import annotations

import copy
import json
import os
import signal
import time
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from findshape_language.gating import token_features
from findshape_sim.baselines.common import target_table
from findshape_sim.constants import BALL, BOX, CH_COLOR, CH_TYPE
from findshape_sim.core import BatchedWorld
from findshape_sim.coverage import Coverage
from findshape_sim.instructions import load_instructions

from .checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from .config import TrainConfig
from .distributed import Ranks
from .instructed_policy import GateTable, InstructedPolicy, make_encoder, name_gate
from .model import TABLE_COLORS, TABLE_SHAPES, ModelConfig
from .optim_state import load_optimizer, save_optimizer
from .training_figures import action_probabilities, plot_action_probabilities, plot_learning_curve
from .training_log import RunLogger, peak_rss_mb, progress_bar


@dataclass
class Rollout:
    obs: torch.Tensor  # (T, N, A, V, V, C) uint8
    task: torch.Tensor  # (T, N) long: index of each world's instruction
    keep: torch.Tensor  # (T, rows) float: 0 where memory resets before step t
    actions: torch.Tensor  # (T, N, A)
    logp: torch.Tensor  # (T, N, A)
    values: torch.Tensor  # (T, N, A)
    rewards: torch.Tensor  # (T, N, A) scaled, truncation bootstrapped
    dones: torch.Tensor  # (T, N) float: the episode ended at step t
    memory0: torch.Tensor  # (rows, M) memory before step 0
    next_value: torch.Tensor  # (N, A)


def encode_instructions(
    encoder_spec: str, texts: list[str], features: str = "contextual", encoder=None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Token states of every instruction, computed once without gradients."""
    encoder = encoder or make_encoder(encoder_spec, features)
    hidden, mask = encoder.encode(texts, grad=False)
    return hidden.detach().float(), mask.bool()


def table_labels(wanted: torch.Tensor) -> torch.Tensor:
    """(N, types, colors) target tables -> (N, *TABLE_SHAPE) float: what a table gate
    should say for each instruction."""
    return wanted[:, list(TABLE_SHAPES)][:, :, list(TABLE_COLORS)].float()


def adam(params: list[nn.Parameter], **kwargs) -> torch.optim.Adam:
    """Adam, through torch's fused kernel where it has one: the same update in one pass over
    the parameters instead of a dozen (the 1.0M parameters' step: ~3 ms instead of ~11 ms
    on the development machine)."""
    try:
        return torch.optim.Adam(params, fused=True, **kwargs)
    except (RuntimeError, TypeError, ValueError):
        return torch.optim.Adam(params, **kwargs)


def fit_gate(
    gating: nn.Module,
    hidden: torch.Tensor,
    mask: torch.Tensor,
    labels: torch.Tensor,
    steps: int,
    lr: float = 1e-3,
) -> float:
    """Full-batch Adam on the BCE of a table gate against ``labels``; the last loss."""
    opt = torch.optim.Adam([p for p in gating.parameters() if p.requires_grad], lr=lr)
    loss = torch.zeros(())
    for _ in range(steps):
        table = gating(hidden, mask).clamp(1e-6, 1 - 1e-6)
        loss = nn.functional.binary_cross_entropy(table, labels)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return float(loss.detach())


_STOP = False


def _request_stop(signum, frame) -> None:
    """SIGTERM/SIGINT: finish the current update, then save and write the figures."""
    global _STOP
    if _STOP:
        raise KeyboardInterrupt
    _STOP = True
    print(f"\nsignal {signum}: stopping after this update (again to abort)", flush=True)


def train(cfg: TrainConfig) -> Path:
    os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")
    previous = {s: signal.signal(s, _request_stop) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        return Trainer(cfg).run()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


class Trainer:
    def __init__(self, cfg: TrainConfig) -> None:
        self.cfg = cfg
        self.ranks = Ranks.from_env(cfg.device)
        self.device = self.ranks.device
        torch.set_num_threads(max(1, cfg.threads))
        torch.manual_seed(cfg.seed)
        self.out = Path(cfg.out)
        self.instructions = load_instructions(cfg.instructions_path)
        self.texts = [e.instruction for e in self.instructions.entries]
        encoder = make_encoder(cfg.encoder, token_features(cfg.gating))
        self.hidden, self.mask = encode_instructions(cfg.encoder, self.texts, encoder=encoder)
        self.hidden, self.mask = self.hidden.to(self.device), self.mask.to(self.device)
        # wanted[i, type, color]: instruction i asks for objects of that type and color.
        self.wanted = torch.from_numpy(target_table(self.instructions.tasks)).to(self.device)
        model_cfg = ModelConfig(
            variant=cfg.variant,
            num_agents=cfg.num_agents,
            view_size=cfg.agent_view_size,
            hidden=cfg.hidden,
            text_dim=int(self.hidden.shape[-1]),
            gate_stage=cfg.gate_stage,
            paper_input=cfg.paper_input,
            target_head=cfg.aux_coef > 0,
        )
        self.model = InstructedPolicy(model_cfg, gating_kind=cfg.gating).to(self.device)
        self.lineage: list[dict] = []
        name_gate(self.model.gating, encoder)
        if cfg.init_from:
            self._init_policy(cfg.init_from)
        if cfg.gate_pretrain_steps and not (cfg.resume and (self.out / "checkpoint").exists()):
            self.pretrain_gate(cfg.gate_pretrain_steps)
        self.ranks.broadcast_parameters(self.model)
        self.optimizer = adam(list(self.model.parameters()), lr=cfg.lr, eps=1e-5)
        self.frames = 0  # fleet frames on all ranks
        self.updates = 0
        self.episodes = 0
        self.stage = 0
        if cfg.resume and (self.out / "checkpoint" / "config.json").exists():
            self._resume()
        self.recent: deque[dict] = deque(maxlen=400)

    # ------------------------------------------------------------------ state
    def checkpoint_meta(self, world_cfg) -> dict:
        return {
            "model": self.model.config.to_dict(),
            "gating": self.model.gating_config(),
            "encoder": self.cfg.encoder,
            "world": {k: v for k, v in world_cfg.to_dict().items() if k != "rewards"},
            "train": self.cfg.to_dict(),
            "instructions": self.instructions.name,
            "lineage": self.lineage,
            "progress": {
                "frames": self.frames,
                "agent_frames": self.frames * self.cfg.num_agents,
                "updates": self.updates,
                "episodes": self.episodes,
                "stage": self.stage,
            },
        }

    def save(self, world_cfg, name: str = "checkpoint") -> None:
        if not self.ranks.is_main:
            return
        folder = save_checkpoint(
            self.out / name, self.model.state_dict(), self.checkpoint_meta(world_cfg)
        )
        if name == "checkpoint":  # snapshots are for evaluation, not for resuming
            save_optimizer(self.optimizer, folder / "optimizer.safetensors")

    def _resume(self) -> None:
        ckpt = load_checkpoint(self.out / "checkpoint", expect_variant=self.cfg.variant)
        self.model.load_state_dict(ckpt.state_dict)
        self.lineage = ckpt.meta.get("lineage", self.lineage)
        load_optimizer(self.optimizer, ckpt.path / "optimizer.safetensors")
        prog = ckpt.meta["progress"]
        self.frames, self.updates = prog["frames"], prog["updates"]
        self.episodes, self.stage = prog["episodes"], prog["stage"]

    def _init_policy(self, path: str) -> None:
        ckpt = load_checkpoint(path, expect_variant=self.cfg.variant)
        ours, theirs = self.model.config.to_dict(), ckpt.model_config.to_dict()
        # The gate is not taken over, so its input width may differ, except for a policy that
        # reads the instruction embedding itself (concat).
        reads_text = self.model.config.kind.reads == "embedding"
        skip = ("target_head",) if reads_text else ("text_dim", "target_head")
        diff = [k for k in ours if k not in skip and ours[k] != theirs.get(k)]
        if diff:
            raise CheckpointError(
                f"--init_from {path}: model differs in "
                + ", ".join(f"{k} ({theirs.get(k)!r} there, {ours[k]!r} here)" for k in diff)
            )
        policy = {k[7:]: v for k, v in ckpt.state_dict.items() if k.startswith("policy.")}
        self.model.policy.load_state_dict(policy)
        # Where the weights come from, earlier links first: the checkpoint's training history.
        self.lineage = [
            *ckpt.meta.get("lineage", []),
            {
                "path": str(path),
                "instructions": ckpt.meta.get("instructions"),
                "gating": (ckpt.gating_config or {}).get("kind", "attention"),
                "progress": ckpt.meta.get("progress", {}),
            },
        ]

    def pretrain_gate(self, steps: int) -> float:
        """Fit the gate to the target tables of the instruction set; returns the last loss."""
        if self.model.gating is None or not self.model.config.uses_table:
            raise ValueError("--gate_pretrain_steps needs a table gate")
        labels = table_labels(self.wanted)
        return fit_gate(self.model.gating, self.hidden, self.mask, labels, steps)

    # ------------------------------------------------------------------ acting
    def conditioning(self, tasks: torch.Tensor) -> tuple[torch.Tensor | None, torch.Tensor]:
        return self.model.conditioning_of(self.hidden, self.mask, tasks)

    def _rows(self, worlds: torch.Tensor) -> torch.Tensor:
        """Memory rows of the given worlds."""
        return self.model.policy.variant.rows(worlds, self.cfg.num_agents)

    def acting(self, model: InstructedPolicy | None = None):
        """The policy's step for collection, ``act(obs, task, memory) -> (dist, value,
        memory)``, the weights fixed: through ``act_step``'s tables (an instruction's rows
        built when a world first meets it) where the variant has them, else ``forward`` with
        each world's gate (computed on first use, ``GateTable``). ``model``: another copy
        of the model to act with (the overlapped collection's)."""
        model = model or self.model
        policy = model.policy
        gates = GateTable(model, self.hidden, self.mask)
        tables = policy.acting_tables(len(self.hidden))
        if tables is None:
            return lambda obs, task, memory: policy(obs, gates[task], memory)
        cells = tables[1]

        def act(obs, task, memory):
            new = ~cells.known[task]
            if bool(new.any()):  # instructions met for the first time in this rollout
                missing = torch.unique(task[new])
                cells.add(missing, gates[missing])
            return policy.act_step(obs, task, tables, memory)

        return act

    @torch.no_grad()
    def collect(
        self,
        world: BatchedWorld,
        obs: np.ndarray,
        memory: torch.Tensor,
        keep: torch.Tensor,
        coverage: Coverage | None = None,
        model: InstructedPolicy | None = None,
        generator: torch.Generator | None = None,
        finished: list[dict] | None = None,
    ) -> tuple[Rollout, np.ndarray, torch.Tensor, torch.Tensor]:
        """One rollout of ``train_every_n_iters`` steps of every world. ``model``,
        ``generator`` and ``finished``: the weights to act with, the random stream to
        sample actions from and where to put the episodes that end, where not the
        trainer's own (the overlapped collection runs beside the update and its logging,
        so it must not draw from the global stream the update uses nor touch the counts)."""
        cfg, dev = self.cfg, self.device
        T, N, A = cfg.train_every_n_iters, world.num_worlds, cfg.num_agents
        act = self.acting(model)
        buf_obs = torch.empty((T, N, *obs.shape[1:]), dtype=torch.uint8, device=dev)
        buf = {
            k: torch.zeros((T, N, A), device=dev) for k in ("actions", "logp", "values", "rewards")
        }
        buf_task = torch.zeros((T, N), dtype=torch.long, device=dev)
        buf_keep = torch.zeros((T, memory.shape[0]), device=dev)
        buf_done = torch.zeros((T, N), device=dev)
        memory0 = (memory * keep[:, None]).clone()
        for t in range(T):
            memory = memory * keep[:, None]
            buf_keep[t] = keep
            o = torch.from_numpy(obs).to(dev)
            task = torch.from_numpy(world.task_index.copy()).to(dev)
            dist, value, memory = act(o, task, memory)
            action = _sample(dist, generator)
            buf_obs[t], buf_task[t] = o, task
            buf["actions"][t], buf["logp"][t], buf["values"][t] = (
                action,
                dist.log_prob(action),
                value,
            )
            obs, rewards, terminated, truncated, info = world.step(action.cpu().numpy())
            done = np.flatnonzero(terminated | truncated)
            if coverage is not None and cfg.explore_bonus:
                # Training-only shaping: credit each agent for the cells it saw first.
                fresh = coverage.update(obs, world, done)
                rewards = (rewards + cfg.explore_bonus * fresh).astype(np.float32)
            r = torch.from_numpy(rewards).to(dev) * cfg.reward_scale
            if len(done):
                cut = np.flatnonzero(truncated)
                if len(cut):  # a timeout is not terminal: bootstrap from the last observation
                    pos = np.searchsorted(done, cut)
                    w = torch.from_numpy(cut).to(dev)
                    last = torch.from_numpy(info["final_obs"][pos]).to(dev)
                    _, v_last, _ = act(last, task[w], memory[self._rows(w)])
                    r[w] += cfg.gamma * v_last
                if finished is not None:
                    finished.extend(info["episodes"])
                else:
                    self.count_episodes(info["episodes"])
            buf["rewards"][t] = r
            d = torch.zeros(N, device=dev)
            d[torch.from_numpy(done).to(dev)] = 1.0
            buf_done[t] = d
            keep = torch.ones(memory.shape[0], device=dev)
            if len(done):
                keep[self._rows(torch.from_numpy(done).to(dev))] = 0.0
        o = torch.from_numpy(obs).to(dev)
        task = torch.from_numpy(world.task_index).to(dev)
        _, next_value, _ = act(o, task, memory * keep[:, None])
        rollout = Rollout(
            buf_obs,
            buf_task,
            buf_keep,
            buf["actions"],
            buf["logp"],
            buf["values"],
            buf["rewards"],
            buf_done,
            memory0,
            next_value,
        )
        return rollout, obs, memory, keep

    # ------------------------------------------------------------------ learning
    def advantages(self, ro: Rollout) -> tuple[torch.Tensor, torch.Tensor]:
        """GAE(lambda) per agent; an episode's end cuts the bootstrap (timeouts were already
        bootstrapped into their last reward)."""
        cfg = self.cfg
        adv = torch.zeros_like(ro.rewards)
        last = torch.zeros_like(ro.next_value)
        next_value = ro.next_value
        for t in reversed(range(ro.rewards.shape[0])):
            alive = (1.0 - ro.dones[t])[:, None]
            delta = ro.rewards[t] + cfg.gamma * next_value * alive - ro.values[t]
            last = delta + cfg.gamma * cfg.gae_lambda * alive * last
            adv[t] = last
            next_value = ro.values[t]
        return adv, adv + ro.values

    def replay(self, ro: Rollout, worlds: torch.Tensor):
        """Re-run the rollout of the given worlds with gradients (truncated BPTT)."""
        cond, inverse = self.conditioning(ro.task[:, worlds])
        rows = self._rows(worlds)
        gate = None if cond is None else cond[inverse]
        obs = ro.obs[:, worlds]
        dist, values, _, targets = self.model.policy.forward_sequence(
            obs, gate, ro.memory0[rows], ro.keep[:, rows]
        )
        target_loss = torch.zeros((), device=self.device)
        if targets is not None:
            target_loss = self.target_loss(targets, obs, ro.task[:, worlds])
        return dist.log_prob(ro.actions[:, worlds]), values, dist.entropy(), target_loss

    def target_loss(self, logits: torch.Tensor, obs: torch.Tensor, task: torch.Tensor):
        """Binary cross-entropy of the target head over the view cells that hold an object:
        does the instruction ask for it? (T, B, A, V, V) logits; labels from the views."""
        kind, color = obs[..., CH_TYPE].long(), obs[..., CH_COLOR].long()
        label = self.wanted[task[:, :, None, None, None], kind, color].float()
        cells = _object_mask(obs)
        if not cells.any():
            return logits.sum() * 0.0
        return nn.functional.binary_cross_entropy_with_logits(logits[cells], label[cells])

    def update(self, ro: Rollout) -> dict:
        cfg = self.cfg
        adv, returns = self.advantages(ro)
        n = ro.obs.shape[1]
        if cfg.algo == "a2c":
            epochs, batches = 1, 1
        else:
            epochs, batches = cfg.ppo_epochs, min(cfg.ppo_minibatches, n)
        keys = ("policy", "value", "entropy", "target", "grad_norm", "clipfrac")
        stats = dict.fromkeys(keys, 0.0)
        count = 0
        for _ in range(epochs):
            order = torch.randperm(n, device=self.device)
            for worlds in order.chunk(batches):
                a = adv[:, worlds]
                # Normalised advantages keep the policy gradient from drowning in the entropy
                # bonus when rewards are rare (a +1000 pickup is most steps' only signal).
                scale = (a.mean(), a.std() + 1e-8)
                # A minibatch over more worlds than --replay_worlds is replayed part by part,
                # the gradients summed (the same gradient, in a working set that fits the
                # cache): each part's means weighted by its share of the minibatch.
                parts = worlds.split(cfg.replay_worlds) if cfg.replay_worlds else (worlds,)
                cells = [1]  # only the parts' shares of the object cells are needed
                if len(parts) > 1:
                    cells = [int(_object_mask(ro.obs[:, p]).sum()) for p in parts]
                self.optimizer.zero_grad(set_to_none=True)
                for part, part_cells in zip(parts, cells, strict=True):
                    share, target_share = len(part) / len(worlds), part_cells / max(sum(cells), 1)
                    losses = self._losses(ro, part, adv, returns, scale)
                    loss = share * (
                        losses["policy"]
                        + cfg.vf_coef * losses["value"]
                        - cfg.ent_coef * losses["entropy"]
                    )
                    loss = loss + cfg.aux_coef * target_share * losses["target"]
                    loss.backward()
                    for k, v in losses.items():
                        stats[k] += float(v.detach()) * (target_share if k == "target" else share)
                self.ranks.average_gradients(self.model)
                norm = nn.utils.clip_grad_norm_(self.model.parameters(), cfg.max_grad_norm)
                self.optimizer.step()
                stats["grad_norm"] += float(norm)
                count += 1
        return {k: v / count for k, v in stats.items()}

    def _losses(self, ro: Rollout, worlds: torch.Tensor, adv, returns, scale) -> dict:
        """The update's loss terms (means) on the given worlds of the rollout, the
        advantages normalised by ``scale`` (the minibatch's mean and std)."""
        cfg = self.cfg
        logp, value, entropy, target_loss = self.replay(ro, worlds)
        a = (adv[:, worlds] - scale[0]) / scale[1]
        if cfg.algo == "a2c":
            policy_loss = -(a * logp).mean()
            clipfrac = torch.zeros(())
        else:
            ratio = torch.exp(logp - ro.logp[:, worlds])
            clipped = ratio.clamp(1 - cfg.ppo_clip, 1 + cfg.ppo_clip)
            policy_loss = -torch.min(ratio * a, clipped * a).mean()
            clipfrac = ((ratio - 1).abs() > cfg.ppo_clip).float().mean()
        return {
            "policy": policy_loss,
            "value": 0.5 * (returns[:, worlds] - value).pow(2).mean(),
            "entropy": entropy.mean(),
            "target": target_loss,
            "clipfrac": clipfrac,
        }

    # ------------------------------------------------------------------ the loop
    def episode_stats(self) -> dict:
        eps = list(self.recent)
        if not eps:
            return {
                "success": float("nan"),
                "return": float("nan"),
                "length": float("nan"),
                "precision": float("nan"),
            }
        picks = sum(e["pickups"] for e in eps)
        return {
            "success": float(np.mean([e["success"] for e in eps])),
            "return": float(np.mean([e["team_reward"] for e in eps])),
            "length": float(np.mean([e["steps"] for e in eps])),
            "precision": sum(e["target_pickups"] for e in eps) / picks if picks else float("nan"),
        }

    def run(self) -> Path:
        cfg = self.cfg
        self.out.mkdir(parents=True, exist_ok=True)
        stages = cfg.stages()
        fig_path = Path(cfg.prob_fig_path or self.out / "log_probs.png")
        probe_before = (
            action_probabilities(self, stages[-1][0], steps=cfg.probe_steps)
            if self.ranks.is_main
            else None
        )
        logger = RunLogger(self.out, enabled=self.ranks.is_main, resume=cfg.resume)
        start_frames, t0 = self.frames, time.time()
        bar = progress_bar(cfg, self.frames) if self.ranks.is_main else None
        world_cfg = stages[-1][0]
        stage_end = 0
        step_frames = cfg.train_every_n_iters * cfg.num_worlds * self.ranks.size
        overlap = OverlappedCollection(self) if cfg.overlap else None
        for index, (world_cfg, budget) in enumerate(stages):
            stage_end += budget
            if index < self.stage or self.frames >= stage_end:
                continue
            self.stage = index
            world = BatchedWorld(
                cfg.num_worlds,
                world_cfg,
                self.instructions.tasks,
                parallel=False,
                seed=cfg.seed + 7919 * self.ranks.rank + 104729 * index + self.updates,
            )
            obs = world.reset()
            coverage = Coverage(world)
            coverage.start(obs, world)
            memory = self.model.policy.initial_memory(cfg.num_worlds).to(self.device)
            keep = torch.ones(memory.shape[0], device=self.device)
            ahead = None  # the next rollout, being collected (--overlap)
            while self.frames < stage_end and not self._enough_episodes() and not _STOP:
                if cfg.anneal_lr:  # linear decay to 0 over the whole budget (as CleanRL's PPO)
                    for group in self.optimizer.param_groups:
                        group["lr"] = cfg.lr * max(0.0, 1.0 - self.frames / cfg.frames)
                if ahead is not None:
                    rollout, obs, memory, keep = ahead.result()
                    ahead = None
                elif cfg.overlap:
                    rollout, obs, memory, keep = overlap.collect(world, obs, memory, keep, coverage)
                else:
                    rollout, obs, memory, keep = self.collect(world, obs, memory, keep, coverage)
                memory = memory.detach()
                if cfg.overlap and self.frames + step_frames < stage_end:
                    ahead = overlap.submit(world, obs, memory, keep, coverage)
                losses = self.update(rollout)
                self.updates += 1
                self.frames += step_frames
                fps = (self.frames - start_frames) / max(time.time() - t0, 1e-9)
                stats = self.episode_stats()
                logger.log(self, stats, losses, fps, index)
                if bar is not None:
                    bar.update(step_frames)
                    bar.set_postfix(
                        stage=index,
                        fps=f"{fps * cfg.num_agents:.0f}",
                        success=f"{stats['success']:.2f}",
                        reward=f"{stats['return']:.0f}",
                    )
                if self.ranks.is_main and self.updates % cfg.log_every == 0 and bar is None:
                    print(logger.line(self, stats, losses, fps, index), flush=True)
                if self.updates % cfg.checkpoint_every == 0:
                    self.save(world_cfg)
                if cfg.snapshot_every and self.updates % cfg.snapshot_every == 0:
                    self.save(world_cfg, f"snapshots/update_{self.updates:06d}")
            if ahead is not None:  # stopped early: that rollout is not learned from
                ahead.result()
            if self._enough_episodes() or _STOP:
                break
        if overlap is not None:
            overlap.close()
        if bar is not None:
            bar.close()
        self.save(world_cfg)
        if self.ranks.size > 1 and self.ranks.is_main:
            self.ranks.checksums(self.model)
        if self.ranks.is_main:
            probe_after = action_probabilities(self, stages[-1][0], steps=cfg.probe_steps)
            plot_action_probabilities(probe_before, probe_after, fig_path)
            plot_learning_curve(self.out / "progress.csv", self.out / "learning_curve.png")
            summary = {
                "frames": self.frames,
                "agent_frames": self.frames * cfg.num_agents,
                "updates": self.updates,
                "episodes": self.episodes,
                "wall_s": time.time() - t0,
                "peak_rss_mb": peak_rss_mb(),
                **{f"final_{k}": v for k, v in self.episode_stats().items()},
                # the paper's Figures 4-5: mean action probabilities of the probe rollout
                "action_probabilities": {
                    "before": [float(p) for p in probe_before],
                    "after": [float(p) for p in probe_after],
                },
            }
            if self.ranks.size > 1:
                summary["rank_checksums"] = self.ranks.gathered_checksums
            (self.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
            print(
                f"done: {summary['agent_frames']:,} agent-frames in {summary['wall_s']:.0f} s "
                f"({summary['agent_frames'] / summary['wall_s']:,.0f} agent-frames/s), peak RSS "
                f"{summary['peak_rss_mb']:.0f} MB, success {summary['final_success']:.3f}, "
                f"precision {summary['final_precision']:.3f}",
                flush=True,
            )
        elif self.ranks.size > 1:
            self.ranks.checksums(self.model)
        logger.close()
        self.ranks.close()
        return self.out / "checkpoint"

    def _enough_episodes(self) -> bool:
        return self.cfg.num_episodes > 0 and self.episodes >= self.cfg.num_episodes

    def count_episodes(self, episodes: list[dict]) -> None:
        self.recent.extend(episodes)
        self.episodes += len(episodes) * self.ranks.size


def _object_mask(obs: torch.Tensor) -> torch.Tensor:
    """View cells holding a ball or a box: what the target loss averages over."""
    kind = obs[..., CH_TYPE]
    return (kind == BALL) | (kind == BOX)


def _sample(dist: torch.distributions.Categorical, generator: torch.Generator | None):
    if generator is None:
        return dist.sample()
    probs = dist.probs
    flat = torch.multinomial(probs.reshape(-1, probs.shape[-1]), 1, generator=generator)
    return flat.reshape(probs.shape[:-1])


class OverlappedCollection:
    """``--overlap``: rollouts collected in a second thread with a copy of the weights
    taken before each update, so the collection of rollout k+1 runs while update k does
    (torch's kernels and the world's step free the interpreter for most of a step).
    Actions are sampled from a stream of their own, so a run is the same whatever the
    threads' timing."""

    def __init__(self, trainer: Trainer) -> None:
        self.trainer = trainer
        self.model = copy.deepcopy(trainer.model)
        self.generator = torch.Generator().manual_seed(trainer.cfg.seed + 1)
        self.pool = ThreadPoolExecutor(1, thread_name_prefix="collect")

    def collect(self, world, obs, memory, keep, coverage):
        """A rollout now (the caller waits for it)."""
        return self.submit(world, obs, memory, keep, coverage).result()

    def submit(self, world, obs, memory, keep, coverage) -> _Counted:
        """A rollout with the weights as they are now, collected in the second thread; the
        episodes it ends are counted when its result is taken."""
        self.model.load_state_dict(self.trainer.model.state_dict())

        def run() -> tuple[tuple, list[dict]]:
            finished: list[dict] = []
            out = self.trainer.collect(world, obs, memory, keep, coverage, model=self.model,
                                       generator=self.generator, finished=finished)  # fmt: skip
            return out, finished

        future = self.pool.submit(run)
        return _Counted(future, self.trainer)

    def close(self) -> None:
        self.pool.shutdown(wait=True)


class _Counted:
    """A collection's future whose result counts its episodes, in the caller's thread."""

    def __init__(self, future: Future, trainer: Trainer) -> None:
        self.future, self.trainer = future, trainer

    def result(self):
        out, finished = self.future.result()
        self.trainer.count_episodes(finished)
        return out
