"""Training configuration: one dataclass, every field a command-line flag."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

from findshape_sim.config import RewardConfig, WorldConfig

# Names the flags accept, here so that checking the flags needs no torch (train.py with a bad
# flag answered in 5 s of CPU, most of it importing torch): model.py uses these, and
# GATING_KINDS is findshape_language.gating.GATING_KINDS (tests/test_training.py checks it).
VARIANTS = ("gated_attention", "paper", "concat", "blind")
GATE_STAGES = ("table", "cells", "features")
GATING_KINDS = ("attention", "binding")
# What the paper variant's network sees of each agent's view (docs/paper.md): "codes", the
# paper's 6 integer channels times its spatial gate; "onehot", one-hot planes times the
# spatial gate; "table", one-hot planes and the table gate's "wanted here" plane.
PAPER_INPUTS = ("codes", "onehot", "table")
# Training rewards: "training" (TRAINING_REWARDS below: wrong pickups charged) or "paper"
# (the world's defaults, the paper's: +100 for a half match, nothing charged).
REWARD_SETS = ("training", "paper")

# Training rewards. The paper's +100 for an object that matches only a target's color or
# only its shape pays the fleet for wrong pickups, which works against "collect exactly what
# you are told"; training therefore charges for wrong pickups instead, more at each curriculum
# stage. In the end a blind pickup must be a loss: with about a quarter of the objects being
# targets, -200 still pays (+1000 x 0.27 - 200 x 0.73 > 0), and a run with -200 throughout
# learned to pick up everything (precision 0.5). But -600 from the start taught the fleet to
# pick up nothing. So the first stage learns to pick up (-200), later ones to choose (-400,
# -600). Evaluation reports the paper's reward (the world default) next to success/precision.
TRAINING_REWARDS = RewardConfig(
    target_pickup=1000.0,
    partial_pickup=-600.0,
    other_pickup=-600.0,
    move=0.0,
    bump=-5.0,
    empty_pickup=-5.0,
    turn=0.0,
    still=0.0,
)

# Curriculum stages: (grid size, balls, boxes, max_steps, share of the frame budget, charge for
# a wrong pickup). The last stage is always the full world of the run's flags, charged
# FINAL_WRONG_PICKUP.
CURRICULA = {
    "none": (),
    "default": ((10, 3, 3, 100, 0.15, -200.0), (14, 6, 6, 150, 0.25, -400.0)),
    "easy": ((10, 3, 3, 100, 1.0, -200.0),),  # small worlds only: for tests and quick checks
}
FINAL_WRONG_PICKUP = -600.0


@dataclass
class TrainConfig:
    # --- the paper's Table 1 flags -----------------------------------------------------
    instructions_path: str = "train"  # shipped name or JSON file in the paper's format
    num_episodes: int = 0  # stop after this many finished episodes (0: use the frame budget)
    max_steps: int = 200
    agent_view_size: int = 7
    num_agents: int = 3
    seed: int = 42
    train_every_n_iters: int = 32  # environment steps per rollout = truncated-BPTT length
    prob_fig_path: str = ""  # action-probability figure (default: <out>/log_probs.png)
    probe_steps: int = 200  # steps of that figure's probe rollout (16 worlds), before and after
    # --- world ------------------------------------------------------------------------
    size: int = 20
    num_balls: int = 10
    num_boxes: int = 10
    curriculum: str = "default"
    wrong_pickup: float = 0.0  # charge for a wrong pickup at every stage (0: the curriculum's)
    # --- budget and scale --------------------------------------------------------------
    frames: int = 3_600_000  # fleet frames (world steps summed over worlds), all ranks
    num_worlds: int = 64
    threads: int = 1  # torch threads; more only on an idle machine (OpenMP spins under load)
    device: str = "auto"
    # --- model --------------------------------------------------------------------------
    variant: str = "gated_attention"
    gate_stage: str = "table"  # where the gate meets the view (see ModelConfig)
    # The language module: "attention" (the paper's attention -> MLP -> mean -> sigmoid) or
    # "binding" (a BindingGate: words read alone, binding learned on placeholder sentences;
    # needs gate_stage table).
    gating: str = "attention"
    encoder: str = "default"
    # Start from this checkpoint's policy weights (not its gate, optimizer or progress); the
    # model sizes must match.
    init_from: str = ""
    # Before any acting, fit the gate to the instruction set's target tables (the same
    # labels as the target loss) for this many full-batch Adam steps.
    gate_pretrain_steps: int = 0
    hidden: int = 128
    paper_input: str = "codes"  # the paper variant's input (PAPER_INPUTS)
    # --- algorithm ----------------------------------------------------------------------
    algo: str = "ppo"  # "a2c" or "ppo"
    rewards: str = "training"  # REWARD_SETS; "paper" ignores the curriculum's charges
    lr: float = 7e-4
    anneal_lr: bool = True  # decay the learning rate linearly to 0 over --frames
    gamma: float = 0.99
    gae_lambda: float = 0.95
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    reward_scale: float = 1e-3  # brings the paper's 1000/100 magnitudes to ~1
    aux_coef: float = 1.0  # weight of the target head's loss (0: the model has no such head)
    explore_bonus: float = 2.0  # training reward per cell an agent is first in its fleet to see
    ppo_epochs: int = 2
    ppo_minibatches: int = 4
    ppo_clip: float = 0.2
    # Collect the next rollout in a second thread while the update runs, acting with the
    # weights from before that update (a policy lag of one update; PPO's ratio is taken
    # against the policy that acted). Uses a second core; off by default.
    overlap: bool = False
    # Worlds per forward/backward pass of an update (0: a whole minibatch at once). A larger
    # minibatch is replayed in parts and their gradients summed: the same step, a working set
    # that stays in the cache.
    replay_worlds: int = 64
    # --- output -------------------------------------------------------------------------
    out: str = "runs/train"
    checkpoint_every: int = 20  # updates
    snapshot_every: int = 40  # also keep a copy every N updates under snapshots/ (0: never)
    resume: bool = False
    log_every: int = 10  # console line every N updates
    progress: bool = True

    def world_config(self, stage: tuple | None = None) -> WorldConfig:
        size, balls, boxes, steps = (
            stage[:4] if stage else (self.size, self.num_balls, self.num_boxes, self.max_steps)
        )
        wrong = stage[5] if stage else FINAL_WRONG_PICKUP
        if self.wrong_pickup:
            wrong = self.wrong_pickup
        rewards = replace(TRAINING_REWARDS, partial_pickup=wrong, other_pickup=wrong)
        if self.rewards == "paper":
            rewards = RewardConfig()
        return WorldConfig(
            size=size,
            num_agents=self.num_agents,
            num_balls=balls,
            num_boxes=boxes,
            view_size=self.agent_view_size,
            max_steps=steps,
            rewards=rewards,
        )

    def stages(self) -> list[tuple[WorldConfig, int]]:
        """[(world, fleet frames)] in order; the last is the full world."""
        if self.curriculum not in CURRICULA:
            raise ValueError(
                f"unknown curriculum {self.curriculum!r}; accepted: {', '.join(CURRICULA)}"
            )
        out, used = [], 0
        for stage in CURRICULA[self.curriculum]:
            frames = int(self.frames * stage[4])
            out.append((self.world_config(stage), frames))
            used += frames
        out.append((self.world_config(), self.frames - used))
        return out

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in fields(cls)]
