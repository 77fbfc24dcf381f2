"""Evaluate a fleet actor on an instruction set: seeded, balanced, deterministic.

    result = evaluate(make_baseline("oracle"), load_instructions("paper"), episodes=500)
    print(result.format_table()); json.dump(result.to_json(), f)

Episode i runs instruction entry ``i % len(entries)`` in world i of ``BatchedWorld(seed=seed)``;
each world's generator is spawned from the seed by world index, so episode i's layout is the
same whatever ``batch`` is (chunks of ``batch`` episodes get the generators of their episode
indices). Only each world's first episode counts. A stochastic actor's own draws may depend
on the batch (it draws for the worlds it is given); the baselines re-seed at every ``start``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .config import WorldConfig
from .core import BatchedWorld
from .tasks import Task


@dataclass(frozen=True)
class Metrics:
    """Success rate and precision are fractions. ``precision`` is target pickups over all
    pickups, pooled over the episodes (0.0 when nothing was picked up); ``mean_steps`` is
    over successful episodes only (None when none succeeded)."""

    success_rate: float
    precision: float
    mean_steps: float | None
    mean_team_reward: float
    episodes: int

    @classmethod
    def of(cls, episodes: Sequence[dict]) -> Metrics:
        n = len(episodes)
        wins = [e["steps"] for e in episodes if e["success"]]
        pickups = sum(e["pickups"] for e in episodes)
        hits = sum(e["target_pickups"] for e in episodes)
        return cls(
            success_rate=len(wins) / n if n else 0.0,
            precision=hits / pickups if pickups else 0.0,
            mean_steps=float(np.mean(wins)) if wins else None,
            mean_team_reward=float(np.mean([e["team_reward"] for e in episodes])) if n else 0.0,
            episodes=n,
        )

    def to_json(self) -> dict:
        return {
            "success_rate": self.success_rate,
            "precision": self.precision,
            "mean_steps": self.mean_steps,
            "mean_team_reward": self.mean_team_reward,
            "episodes": self.episodes,
        }


@dataclass
class EvalResult:
    overall: Metrics
    per_instruction: list[tuple[str, Task, Metrics]]  # (instruction text, task, metrics)
    policy: str
    instructions: str
    seed: int
    config: WorldConfig
    episodes: list[dict] = field(default_factory=list)  # first-episode summaries, by index
    wall_s: float = 0.0

    def to_json(self) -> dict:
        """The JSON document ``scripts/evaluate.py --json`` writes (no timings: it depends
        only on the actor, the instructions, the seed and the config)."""
        return {
            "overall": self.overall.to_json(),
            "per_instruction": [
                {"instruction": text, "targets": [t.to_json() for t in task.targets]}
                | metrics.to_json()
                for text, task, metrics in self.per_instruction
            ],
            "policy": self.policy,
            "instructions": self.instructions,
            "seed": self.seed,
            "config": self.config.to_dict(),
        }

    def format_table(self) -> str:
        """A plain-text table: one row per instruction, then the overall row."""
        width = max([len(text) for text, _, _ in self.per_instruction] + [len("overall"), 11])
        width = min(width, 60)
        head = (
            f"{'instruction':<{width}}  {'success':>7}  {'precision':>9}  {'steps':>6}  "
            f"{'reward':>8}  {'n':>5}"
        )

        def row(label: str, m: Metrics) -> str:
            label = label if len(label) <= width else label[: width - 3] + "..."
            steps = "-" if m.mean_steps is None else f"{m.mean_steps:.1f}"
            return (
                f"{label:<{width}}  {m.success_rate:>7.1%}  {m.precision:>9.1%}  "
                f"{steps:>6}  {m.mean_team_reward:>8.1f}  {m.episodes:>5}"
            )

        lines = [
            f"policy {self.policy} | instructions {self.instructions} | seed {self.seed} | "
            f"{self.overall.episodes} episodes | {self.wall_s:.1f} s",
            head,
            "-" * len(head),
        ]
        lines += [row(text, m) for text, _, m in self.per_instruction]
        lines += ["-" * len(head), row("overall", self.overall)]
        return "\n".join(lines)


class _EpisodeWorlds(BatchedWorld):
    """A BatchedWorld whose world k draws from the generator of world ``first + k`` of
    ``BatchedWorld(seed=seed)``: children of ``SeedSequence(seed)`` are keyed by index."""

    def __init__(self, first: int, num_worlds: int, **kwargs) -> None:
        self._first = first
        super().__init__(num_worlds=num_worlds, **kwargs)

    def _spawn(self, seed: int | None) -> list[np.random.Generator]:
        children = np.random.SeedSequence(seed).spawn(self._first + self.num_worlds)
        return [np.random.Generator(np.random.PCG64(c)) for c in children[self._first :]]


def _entries(instruction_set) -> tuple[str, list[tuple[str, Task]]]:
    """(name, [(instruction, task)]) from an InstructionSet, a name or path, or Tasks."""
    if isinstance(instruction_set, str):
        from .instructions import load_instructions

        instruction_set = load_instructions(instruction_set)
    if hasattr(instruction_set, "entries"):
        name = str(getattr(instruction_set, "name", "instructions"))
        pairs = [(e.instruction, e.task) for e in instruction_set.entries]
    else:
        tasks = list(instruction_set)
        name = "tasks"
        pairs = [(t.instruction or t.describe(), t) for t in tasks]
    if not pairs:
        raise ValueError(f"instruction set {name!r} has no entries")
    return name, pairs


def run_episodes(
    actor, tasks: Sequence[Task], seed: int, config: WorldConfig, first: int = 0
) -> list[dict]:
    """Run world k's first episode with ``tasks[k]`` pinned, worlds ``first..``; returns
    the episode summaries in world order (``world`` is the episode index)."""
    n = len(tasks)
    world = _EpisodeWorlds(first, n, config=config, seed=seed)
    for k, task in enumerate(tasks):
        world.set_task(k, task, reset=False)
    obs = world.reset()
    actor.start(world)
    found: list[dict | None] = [None] * n
    left = n
    for _ in range(config.max_steps):
        actions = actor.act(obs, world)
        obs, _, _, _, info = world.step(actions)
        done = info["done_worlds"]
        if len(done):
            for summary in info["episodes"]:
                k = summary["world"]
                if found[k] is None:
                    found[k] = dict(summary, world=first + k)
                    left -= 1
            if left == 0:
                break
            actor.restart(done, world)
    if left:  # cannot happen: every episode ends by max_steps
        raise RuntimeError(f"{left} episodes did not end within max_steps={config.max_steps}")
    return found  # type: ignore[return-value]


def evaluate(
    actor,
    instruction_set,
    episodes: int = 500,
    seed: int = 0,
    config: WorldConfig | None = None,
    batch: int | None = None,
) -> EvalResult:
    """Run ``episodes`` first episodes, entry ``i % len(entries)`` in episode i, ``batch``
    worlds at a time (all at once by default). ``instruction_set`` is an InstructionSet,
    a name or path for ``load_instructions``, or a sequence of Tasks."""
    if not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes={episodes!r}: must be an integer >= 1")
    if batch is not None and (not isinstance(batch, (int, np.integer)) or batch < 1):
        raise ValueError(f"batch={batch!r}: must be an integer >= 1")
    config = config or WorldConfig()
    name, pairs = _entries(instruction_set)
    batch = int(batch or episodes)
    began = time.perf_counter()
    summaries: list[dict] = []
    for first in range(0, episodes, batch):
        count = min(batch, episodes - first)
        tasks = [pairs[(first + k) % len(pairs)][1] for k in range(count)]
        summaries += run_episodes(actor, tasks, seed, config, first)
    for i, s in enumerate(summaries):
        s["entry"] = i % len(pairs)
    per = [
        (text, task, Metrics.of([s for s in summaries if s["entry"] == j]))
        for j, (text, task) in enumerate(pairs)
    ]
    per = [p for p in per if p[2].episodes]  # entries beyond the episode count
    return EvalResult(
        overall=Metrics.of(summaries),
        per_instruction=per,
        policy=str(getattr(actor, "name", type(actor).__name__)),
        instructions=name,
        seed=int(seed),
        config=config,
        episodes=summaries,
        wall_s=time.perf_counter() - began,
    )
