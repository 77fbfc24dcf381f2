"""The seen-map behind the training exploration bonus."""

from __future__ import annotations

import numpy as np

from findshape_sim import BatchedWorld, Target, Task, WorldConfig
from findshape_sim.constants import BALL, BOX, CH_TYPE, CH_VISIBLE, WALL
from findshape_sim.coverage import Coverage

TASKS = [Task((Target.from_names("red", "box"),), "collect the red boxes")]
AHEAD = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]])


def _world(**kw) -> BatchedWorld:
    return BatchedWorld(4, WorldConfig(**kw), tasks=TASKS, seed=3, parallel=False)


def test_first_views_are_marked_without_credit_and_match_the_grid() -> None:
    world = _world()
    obs = world.reset()
    cov = Coverage(world)
    cov.start(obs, world)
    for n in range(world.num_worlds):
        for a in range(world.config.num_agents):
            r, c = world.pos[n, a]
            assert cov.seen[n, r, c]
            fr, fc = (r, c) + AHEAD[world.heading[n, a]]
            assert cov.seen[n, fr, fc]  # the cell ahead is always in view
        visible = obs[n, ..., CH_VISIBLE].sum()
        assert 0 < cov.seen[n].sum() <= visible  # views overlap, never more than they show
    # Each visible view cell lands on a grid cell of the kind the view shows.
    v = world.config.view_size
    expected = np.zeros_like(cov.seen)
    for n in range(world.num_worlds):
        for a in range(world.config.num_agents):
            d = world.heading[n, a]
            for i, j in zip(*np.nonzero(obs[n, a, ..., CH_VISIBLE]), strict=True):
                r, c = world.pos[n, a] + (v - 1 - i) * AHEAD[d] + (j - v // 2) * AHEAD[(d + 1) % 4]
                kind = obs[n, a, i, j, CH_TYPE]
                if kind in (WALL, BALL, BOX):
                    assert world.grid[n, r, c] == kind
                expected[n, r, c] = True
    assert np.array_equal(cov.seen, expected)


def test_fresh_cells_add_up_and_a_finished_world_starts_over() -> None:
    world = _world(max_steps=6)
    obs = world.reset()
    cov = Coverage(world)
    cov.start(obs, world)
    total = cov.seen.sum(axis=(1, 2)).astype(np.int64)
    rng = np.random.default_rng(0)
    for step in range(6):
        obs, _, _, _, info = world.step(rng.integers(1, 4, size=(4, 3)))
        fresh = cov.update(obs, world, info["done_worlds"]).copy()
        assert fresh.min() >= 0
        if step < 5:
            total += fresh.sum(axis=1)
            assert np.array_equal(cov.seen.sum(axis=(1, 2)), total)
    assert set(info["done_worlds"]) == {0, 1, 2, 3}
    assert not fresh.any()  # no credit for the first view of the next episode
    restart = Coverage(world)
    restart.start(obs, world)
    assert np.array_equal(cov.seen, restart.seen)
    assert cov.fraction().min() > 0 and cov.fraction().max() < 1
