"""Baseline actors: success on a seeded sample, the explorer's information diet, the registry."""

from __future__ import annotations

import numpy as np
import pytest

from findshape_sim.baselines import BASELINES, FleetActor, make_baseline
from findshape_sim.baselines.explorer import ExplorerActor
from findshape_sim.config import WorldConfig
from findshape_sim.constants import AGENT, UNSEEN
from findshape_sim.core import BatchedWorld
from findshape_sim.evaluation import evaluate
from findshape_sim.tasks import Target, Task

# The paper's 20 target sets as (shape, color) pairs (ORIGINAL_IMPLEMENTATION.md, "Data").
PAPER_SETS = [
    [("box", "red")],
    [("ball", "blue")],
    [("box", "green")],
    [("na", "yellow")],
    [("ball", "red")],
    [("na", "green")],
    [("na", "blue")],
    [("box", "red")],
    [("ball", "green")],
    [("ball", "yellow")],
    [("box", "red"), ("ball", "blue")],
    [("ball", "green"), ("box", "yellow")],
    [("box", "blue"), ("ball", "red")],
    [("box", "green"), ("ball", "yellow")],
    [("box", "yellow"), ("ball", "red")],
    [("na", "red"), ("box", "blue")],
    [("ball", "blue"), ("box", "green")],
    [("ball", "yellow"), ("box", "red")],
    [("na", "green"), ("box", "red")],
    [("ball", "blue"), ("box", "yellow")],
]


def paper_tasks() -> list[Task]:
    tasks = []
    for pairs in PAPER_SETS:
        targets = tuple(Target.from_names(color, shape) for shape, color in pairs)
        tasks.append(Task(targets, "collect the " + Task(targets).describe()))
    return tasks


TASKS = paper_tasks()


class OdometryOnly:
    """A world as the explorer may see it: sizes, tasks and the agents' own poses. Any other
    attribute (grid, color, occupant, remaining, targets, ...) fails the test."""

    ALLOWED = frozenset({"num_worlds", "config", "world_tasks", "pos", "heading"})

    def __init__(self, world: BatchedWorld) -> None:
        object.__setattr__(self, "_world", world)

    def __getattr__(self, name: str):
        if name not in OdometryOnly.ALLOWED:
            raise AssertionError(f"the actor read world.{name}")
        return getattr(object.__getattribute__(self, "_world"), name)


def run_first_episodes(actor, n: int, seed: int, view_of=lambda w: w) -> list[dict]:
    """Each world's first episode, the actor seeing ``view_of(world)``."""
    world = BatchedWorld(n, seed=seed)
    for k in range(n):
        world.set_task(k, TASKS[k % len(TASKS)], reset=False)
    obs = world.reset()
    seen = view_of(world)
    actor.start(seen)
    first: dict[int, dict] = {}
    for _ in range(world.config.max_steps):
        obs, _, _, _, info = world.step(actor.act(obs, seen))
        for summary in info.get("episodes", []):
            first.setdefault(summary["world"], summary)
        if len(first) == n:
            break
        actor.restart(info["done_worlds"], seen)
    return [first[k] for k in range(n)]


def test_registry() -> None:
    assert set(BASELINES) == {"random", "explorer", "oracle"}
    for name in BASELINES:
        actor = make_baseline(name, seed=1)
        assert isinstance(actor, FleetActor) and actor.name == name
    with pytest.raises(ValueError, match="accepted"):
        make_baseline("genius")


def test_oracle_always_succeeds() -> None:
    result = evaluate(make_baseline("oracle"), TASKS, episodes=40, seed=11)
    assert result.overall.success_rate == 1.0
    assert result.overall.precision == 1.0


def test_explorer_succeeds_and_picks_only_targets() -> None:
    result = evaluate(make_baseline("explorer"), TASKS, episodes=40, seed=12)
    assert result.overall.success_rate >= 0.9
    assert result.overall.precision == 1.0
    oracle = evaluate(make_baseline("oracle"), TASKS, episodes=40, seed=12)
    assert oracle.overall.mean_steps <= result.overall.mean_steps  # knowing helps


def test_random_is_much_worse() -> None:
    result = evaluate(make_baseline("random"), TASKS, episodes=40, seed=13)
    assert result.overall.success_rate <= 0.3
    assert result.overall.precision < 0.6


def test_explorer_reads_only_observations_and_odometry() -> None:
    episodes = run_first_episodes(make_baseline("explorer"), 20, seed=14, view_of=OdometryOnly)
    assert sum(e["success"] for e in episodes) >= 18
    with pytest.raises(AssertionError, match=r"world\.grid"):  # the guard does bite
        run_first_episodes(make_baseline("oracle"), 2, seed=14, view_of=OdometryOnly)


def test_explorer_map_agrees_with_the_world() -> None:
    world = BatchedWorld(8, seed=15, tasks=TASKS)
    obs = world.reset()
    actor = ExplorerActor(seed=0)
    actor.start(world)
    rng = np.random.default_rng(0)
    for _ in range(15):
        actor.act(obs, world)
        known = actor.known != UNSEEN  # the grid is static here: turns and steps only
        assert np.array_equal(actor.known[known], world.grid[known])
        assert np.array_equal(actor.known_color[known], world.color[known])
        assert AGENT not in actor.known
        assert known[_visible_cells(world)].all()
        obs = world.step(rng.integers(1, 4, size=(8, world.config.num_agents)))[0]


def _visible_cells(world: BatchedWorld) -> np.ndarray:
    """(N, H, W) bool: cells some agent sees now, computed here independently."""
    out = np.zeros(world.grid.shape, dtype=bool)
    deltas = np.array([(-1, 0), (0, 1), (1, 0), (0, -1)])
    v = world.config.view_size
    for n in range(world.num_worlds):
        for a in range(world.config.num_agents):
            h = int(world.heading[n, a])
            fwd, right = deltas[h], deltas[(h + 1) % 4]
            for i, j in zip(*np.nonzero(world.obs[n, a, :, :, 5]), strict=True):
                r, c = world.pos[n, a] + (v - 1 - i) * fwd + (j - v // 2) * right
                if 0 <= r < world.config.size and 0 <= c < world.config.size:
                    out[n, r, c] = True
    return out


def test_oracle_copes_with_crowds_and_walled_in_targets() -> None:
    config = WorldConfig(size=10, num_agents=4, num_balls=15, num_boxes=15)
    result = evaluate(make_baseline("oracle"), TASKS, episodes=40, seed=16, config=config)
    assert result.overall.success_rate == 1.0


def test_planners_are_deterministic() -> None:
    for name in ("explorer", "oracle"):
        a = run_first_episodes(make_baseline(name, seed=3), 10, seed=17)
        b = run_first_episodes(make_baseline(name, seed=3), 10, seed=17)
        assert a == b
