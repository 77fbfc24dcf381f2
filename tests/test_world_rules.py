"""The world's rules, checked on hand-built worlds: moves, turns, pickups, rewards, move order,
episode ends, occlusion, reset guarantees, determinism and per-world independence."""

from __future__ import annotations

import numpy as np
import pytest

from findshape_sim import BatchedWorld, Target, Task, WorldConfig
from findshape_sim.constants import (
    AGENT,
    BALL,
    BLUE,
    BOX,
    CH_AGENT_DIR,
    CH_AGENT_ID,
    CH_COLOR,
    CH_SELF,
    CH_TYPE,
    CH_VISIBLE,
    DOWN,
    EMPTY,
    FORWARD,
    GREEN,
    LEFT,
    PICKUP,
    RED,
    RIGHT,
    STILL,
    TURN_LEFT,
    TURN_RIGHT,
    UNSEEN,
    UP,
    WALL,
    YELLOW,
)

PICKED_NOTHING, PICKED_TARGET, PICKED_PARTIAL, PICKED_OTHER = 0, 1, 2, 3
_COLOR_LETTERS = {"r": RED, "b": BLUE, "g": GREEN, "y": YELLOW}


def task(*pairs: tuple[str | None, str | None], text: str = "") -> Task:
    return Task(tuple(Target.from_names(c, s) for c, s in pairs), text or f"collect {pairs}")


RED_BOXES = task(("red", "box"))


def build_world(
    layout: list[str], agents: list[tuple[int, int, int]], the_task: Task, max_steps: int = 50
) -> BatchedWorld:
    """A one-world BatchedWorld laid out by hand. ``layout`` rows: '#' wall, '.' floor,
    r/b/g/y a ball of that color, R/B/G/Y a box; ``agents`` (row, col, heading) in index order."""
    size = len(layout)
    config = WorldConfig(
        size=size, num_agents=len(agents), num_balls=1, num_boxes=1, max_steps=max_steps
    )
    world = BatchedWorld(1, config, [the_task], seed=0, auto_reset=False)
    world.reset()
    world.occupant[0] = 0
    for r, row in enumerate(layout):
        assert len(row) == size, f"layout row {r} is not {size} wide"
        for c, ch in enumerate(row):
            kind = WALL if ch == "#" else EMPTY
            if ch.lower() in _COLOR_LETTERS:
                kind = BOX if ch.isupper() else BALL
            world.grid[0, r, c] = kind
            world.color[0, r, c] = _COLOR_LETTERS.get(ch.lower(), 0)
    for a, (r, c, heading) in enumerate(agents):
        world.pos[0, a] = (r, c)
        world.heading[0, a] = heading
        world.occupant[0, r, c] = a + 1
    world.targets[0] = the_task.as_array(world.max_targets)
    world.remaining[0] = count_matching(world, the_task)
    world.steps[0] = 0
    observe(world)
    return world


def observe(world: BatchedWorld) -> None:
    """Recompute every world's observation after writing the state arrays."""
    world._observe_kernel(
        world.grid,
        world.color,
        world.occupant,
        world.pos,
        world.heading,
        np.arange(world.num_worlds, dtype=np.int64),
        world.obs,
    )


def count_matching(world: BatchedWorld, the_task: Task, n: int = 0) -> int:
    objects = np.argwhere((world.grid[n] == BALL) | (world.grid[n] == BOX))
    return sum(
        the_task.matches(int(world.color[n, r, c]), int(world.grid[n, r, c])) for r, c in objects
    )


def step(world: BatchedWorld, *actions: int):
    return world.step(np.array([actions], dtype=np.int64))


OPEN_5 = ["#####", "#...#", "#...#", "#...#", "#####"]


# --- moves and turns ---------------------------------------------------------------------
def test_forward_moves_one_cell_and_pays_move():
    world = build_world(OPEN_5, [(3, 2, UP)], RED_BOXES)
    _, rewards, *_ = step(world, FORWARD)
    assert tuple(world.pos[0, 0]) == (2, 2)
    assert world.occupant[0, 2, 2] == 1 and world.occupant[0, 3, 2] == 0
    assert rewards[0, 0] == world.config.rewards.move


@pytest.mark.parametrize(
    "heading, start, end",
    [
        (RIGHT, (2, 1), (2, 2)),
        (DOWN, (1, 3), (2, 3)),
        (LEFT, (3, 3), (3, 2)),
    ],
)
def test_forward_follows_heading(heading, start, end):
    world = build_world(OPEN_5, [(*start, heading)], RED_BOXES)
    step(world, FORWARD)
    assert tuple(world.pos[0, 0]) == end


@pytest.mark.parametrize(
    "layout, blocker",
    [
        (["#####", "#...#", "#...#", "#...#", "#####"], "wall"),
        (["#####", "#...#", "#.R.#", "#...#", "#####"], "object"),
    ],
)
def test_forward_into_wall_or_object_stays_and_bumps(layout, blocker):
    start = (1, 2) if blocker == "wall" else (3, 2)
    world = build_world(layout, [(*start, UP)], RED_BOXES)
    _, rewards, *_ = step(world, FORWARD)
    assert tuple(world.pos[0, 0]) == start
    assert rewards[0, 0] == world.config.rewards.bump
    if blocker == "object":
        assert world.grid[0, 2, 2] == BOX


def test_forward_into_standing_agent_stays_and_bumps():
    world = build_world(OPEN_5, [(3, 2, UP), (2, 2, LEFT)], RED_BOXES)
    _, rewards, *_ = step(world, FORWARD, STILL)
    assert tuple(world.pos[0, 0]) == (3, 2) and tuple(world.pos[0, 1]) == (2, 2)
    assert rewards[0, 0] == world.config.rewards.bump


def test_turns_rotate_in_place():
    world = build_world(OPEN_5, [(2, 2, UP)], RED_BOXES)
    step(world, TURN_LEFT)
    assert world.heading[0, 0] == LEFT
    step(world, TURN_RIGHT)
    step(world, TURN_RIGHT)
    assert world.heading[0, 0] == RIGHT
    for _ in range(4):
        _, rewards, *_ = step(world, TURN_RIGHT)
    assert world.heading[0, 0] == RIGHT
    assert tuple(world.pos[0, 0]) == (2, 2)
    assert rewards[0, 0] == world.config.rewards.turn


# --- pickups -----------------------------------------------------------------------------
def pickup_outcome(the_task: Task, obj: str) -> tuple[float, int, BatchedWorld]:
    """Put ``obj`` (a layout letter) in front of the agent and pick it up."""
    layout = ["#####", "#...#", f"#.{obj}.#", "#...#", "#####"]
    world = build_world(layout, [(3, 2, UP)], the_task)
    _, rewards, _, _, info = step(world, PICKUP)
    return float(rewards[0, 0]), int(info["picked"][0, 0]), world


def test_pickup_of_target_pays_1000_and_removes_it():
    reward, picked, world = pickup_outcome(RED_BOXES, "R")
    assert (reward, picked) == (1000.0, PICKED_TARGET)
    assert world.grid[0, 2, 2] == EMPTY and world.color[0, 2, 2] == 0


@pytest.mark.parametrize("obj", ["r", "B"])  # red ball: color only; blue box: shape only
def test_pickup_matching_color_or_shape_only_is_partial(obj):
    reward, picked, world = pickup_outcome(RED_BOXES, obj)
    assert (reward, picked) == (100.0, PICKED_PARTIAL)
    assert world.grid[0, 2, 2] == EMPTY


def test_pickup_of_other_object_pays_nothing():
    reward, picked, world = pickup_outcome(task(("red", "box")), "g")
    assert (reward, picked) == (0.0, PICKED_OTHER)
    assert world.grid[0, 2, 2] == EMPTY


def test_pickup_with_nothing_in_front_is_penalised():
    reward, picked, _ = pickup_outcome(RED_BOXES, ".")
    assert (reward, picked) == (-1.0, PICKED_NOTHING)


@pytest.mark.parametrize(
    "obj, expected",
    [
        ("R", (1000.0, PICKED_TARGET)),  # red box: the first target
        ("b", (1000.0, PICKED_TARGET)),  # blue ball: the second
        ("B", (100.0, PICKED_PARTIAL)),  # blue box: color of one, shape of the other, not 1000
        ("r", (100.0, PICKED_PARTIAL)),  # red ball: likewise
        ("g", (100.0, PICKED_PARTIAL)),  # green ball: the shape of blue balls
    ],
)
def test_conjunction_pays_only_whole_targets(obj, expected):
    red_boxes_and_blue_balls = task(("red", "box"), ("blue", "ball"))
    reward, picked, _ = pickup_outcome(red_boxes_and_blue_balls, obj)
    assert (reward, picked) == expected


@pytest.mark.parametrize(
    "the_task, obj, expected",
    [
        (task(("red", None)), "R", PICKED_TARGET),  # "red objects"
        (task(("red", None)), "b", PICKED_OTHER),  # any shape: only color can match
        (task((None, "ball")), "y", PICKED_TARGET),  # "balls"
        (task((None, "ball")), "Y", PICKED_OTHER),
        (task((None, None)), "G", PICKED_TARGET),  # "everything"
    ],
)
def test_any_color_or_shape(the_task, obj, expected):
    assert pickup_outcome(the_task, obj)[1] == expected


# --- order of moves within a step --------------------------------------------------------
def test_contested_cell_goes_to_agent_0():
    # Agent 0 left of the free cell, agent 1 right of it; both step in.
    world = build_world(OPEN_5, [(2, 1, RIGHT), (2, 3, LEFT)], RED_BOXES)
    _, rewards, *_ = step(world, FORWARD, FORWARD)
    assert tuple(world.pos[0, 0]) == (2, 2) and tuple(world.pos[0, 1]) == (2, 3)
    assert list(rewards[0]) == [1.0, -1.0]


def test_contested_cell_goes_to_agent_0_from_either_side():
    world = build_world(OPEN_5, [(2, 3, LEFT), (2, 1, RIGHT)], RED_BOXES)
    step(world, FORWARD, FORWARD)
    assert tuple(world.pos[0, 0]) == (2, 2) and tuple(world.pos[0, 1]) == (2, 1)


def test_later_agent_may_follow_into_a_cell_just_left():
    world = build_world(OPEN_5, [(2, 2, UP), (3, 2, UP)], RED_BOXES)
    step(world, FORWARD, FORWARD)
    assert tuple(world.pos[0, 0]) == (1, 2) and tuple(world.pos[0, 1]) == (2, 2)


def test_earlier_agent_is_blocked_by_one_that_moves_later():
    world = build_world(OPEN_5, [(3, 2, UP), (2, 2, UP)], RED_BOXES)
    _, rewards, *_ = step(world, FORWARD, FORWARD)
    assert tuple(world.pos[0, 0]) == (3, 2) and tuple(world.pos[0, 1]) == (1, 2)
    assert list(rewards[0]) == [-1.0, 1.0]


def test_contested_object_goes_to_agent_0():
    layout = ["#####", "#...#", "#.R.#", "#...#", "#####"]
    world = build_world(layout, [(2, 1, RIGHT), (2, 3, LEFT)], RED_BOXES)
    _, rewards, _, _, info = step(world, PICKUP, PICKUP)
    assert list(info["picked"][0]) == [PICKED_TARGET, PICKED_NOTHING]
    assert list(rewards[0]) == [1000.0, -1.0]


# --- episode ends ------------------------------------------------------------------------
def test_collecting_the_last_target_terminates():
    layout = ["#####", "#.R.#", "#...#", "#..R#", "#####"]
    world = build_world(layout, [(2, 2, UP), (2, 3, DOWN)], RED_BOXES)
    assert world.remaining[0] == 2
    _, _, terminated, truncated, _ = step(world, PICKUP, STILL)
    assert not terminated[0] and not truncated[0] and world.remaining[0] == 1
    _, _, terminated, truncated, info = step(world, STILL, PICKUP)
    assert terminated[0] and not truncated[0]
    assert info["episodes"][0]["success"] is True


def test_running_out_of_steps_truncates():
    world = build_world(
        ["#####", "#.R.#", "#...#", "#...#", "#####"], [(3, 2, UP)], RED_BOXES, max_steps=3
    )
    ends = [step(world, STILL)[2:4] for _ in range(3)]
    assert [(bool(t[0]), bool(u[0])) for t, u in ends] == [(False, False)] * 2 + [(False, True)]


def test_collecting_the_last_target_on_the_last_step_is_termination_only():
    world = build_world(
        ["#####", "#...#", "#.R.#", "#...#", "#####"], [(3, 2, UP)], RED_BOXES, max_steps=2
    )
    step(world, STILL)
    _, _, terminated, truncated, _ = step(world, PICKUP)
    assert terminated[0] and not truncated[0]


def test_partial_pickups_do_not_end_the_episode():
    layout = ["#####", "#...#", "#.r.#", "#..R#", "#####"]
    world = build_world(layout, [(3, 2, UP)], RED_BOXES)
    _, _, terminated, truncated, _ = step(world, PICKUP)
    assert not terminated[0] and not truncated[0] and world.remaining[0] == 1


# --- observations ------------------------------------------------------------------------
def test_own_cell_is_bottom_centre_and_objects_are_egocentric():
    layout = [
        "#########",
        "#.......#",
        "#.......#",
        "#.......#",
        "#..g....#",
        "#.......#",
        "#...B...#",
        "#.......#",
        "#########",
    ]
    # Agent 0 faces right from (4, 4): the green ball (4, 3) is behind it (out of view), the
    # blue box (6, 4) two cells to its right. Agent 1 at (4, 6), two ahead, faces down.
    world = build_world(layout, [(4, 4, RIGHT), (4, 6, DOWN)], RED_BOXES)
    view = world.obs[0, 0]
    v, half = world.config.view_size, world.config.view_size // 2
    assert view[v - 1, half, CH_TYPE] == AGENT and view[v - 1, half, CH_SELF] == 1
    assert view[v - 1, half, CH_AGENT_ID] == 1 and view[v - 1, half, CH_AGENT_DIR] == 1
    assert tuple(view[v - 1, half + 2, [CH_TYPE, CH_COLOR]]) == (BOX, BLUE)
    assert tuple(view[v - 3, half, [CH_TYPE, CH_AGENT_ID, CH_SELF]]) == (AGENT, 2, 0)
    assert view[v - 3, half, CH_AGENT_DIR] == 1 + 1  # down is a right turn from right
    assert not ((view[..., CH_TYPE] == BALL) & (view[..., CH_COLOR] == GREEN)).any()


def test_walls_hide_what_is_behind_them():
    open_layout = [
        "#########",
        "#.......#",
        "#...r...#",
        "#.......#",
        "#.......#",
        "#.......#",
        "#.......#",
        "#.......#",
        "#########",
    ]
    walled = list(open_layout)
    walled[4] = "#########"  # a wall across the room, two cells ahead of the agent
    v, half = 7, 3
    seen = build_world(open_layout, [(6, 4, UP)], RED_BOXES).obs[0, 0]
    assert tuple(seen[v - 5, half, [CH_TYPE, CH_COLOR, CH_VISIBLE]]) == (BALL, RED, 1)
    hidden = build_world(walled, [(6, 4, UP)], RED_BOXES).obs[0, 0]
    assert tuple(hidden[v - 3, half, [CH_TYPE, CH_VISIBLE]]) == (WALL, 1)  # the wall is seen
    assert (hidden[: v - 3, :, CH_TYPE] == UNSEEN).all()  # everything beyond it is not
    assert (hidden[: v - 3, :, CH_VISIBLE] == 0).all()
    assert (hidden[: v - 3] == 0).all()


def test_cells_outside_the_grid_are_unseen():
    world = build_world(OPEN_5, [(1, 1, UP)], RED_BOXES)
    view = world.obs[0, 0]
    assert tuple(view[6, 0]) == (0,) * view.shape[-1]  # column -2: off the grid, not seen
    assert tuple(view[6, 2, [CH_TYPE, CH_VISIBLE]]) == (WALL, 1)  # the border wall beside it


# --- resets ------------------------------------------------------------------------------
RESET_TASKS = [
    task(("red", "box")),
    task(("yellow", "ball")),
    task(("green", None)),
    task((None, "box")),
    task((None, None)),
    task(("red", "box"), ("blue", "ball")),
    task(("green", "ball"), ("yellow", "box"), ("blue", None), ("red", "ball")),
]


WORLDS = [(20, 10, 10), (6, 2, 2), (5, 1, 1)]


def reset_many(size: int, balls: int, boxes: int, tasks: list[Task]):
    """Yield (world, n) over 8 seeds x 15 worlds of one configuration."""
    config = WorldConfig(size=size, num_agents=3, num_balls=balls, num_boxes=boxes)
    tasks = [t for t in tasks if len(t.targets) <= balls + boxes]
    world = BatchedWorld(15, config, tasks, seed=size, auto_reset=False)
    for seed in range(8):
        world.reset(seed=seed)
        for n in range(world.num_worlds):
            yield world, n


def missing_targets(world: BatchedWorld, n: int) -> list[Target]:
    objects = [
        (int(world.color[n, r, c]), int(world.grid[n, r, c]))
        for r, c in np.argwhere(world.grid[n] >= BALL)
    ]
    return [t for t in world.world_tasks[n].targets if not any(t.matches(*o) for o in objects)]


@pytest.mark.parametrize("size, balls, boxes", WORLDS)
def test_at_least_one_target_at_reset(size, balls, boxes):
    for world, n in reset_many(size, balls, boxes, RESET_TASKS):
        assert world.remaining[n] == count_matching(world, world.world_tasks[n], n) >= 1


@pytest.mark.parametrize("size, balls, boxes", WORLDS)
def test_every_target_has_an_object_at_reset(size, balls, boxes):
    shaped = [t for t in RESET_TASKS if all(target.shape for target in t.targets)]
    for world, n in reset_many(size, balls, boxes, shaped):
        assert not missing_targets(world, n)


def test_every_any_shape_target_has_an_object_at_reset_in_a_small_world():
    # An any-shape target must not take the only ball a color-and-shape target needs.
    blue_objects_and_red_balls = task(("blue", None), ("red", "ball"))
    for world, n in reset_many(5, 1, 1, [blue_objects_and_red_balls]):
        assert not missing_targets(world, n)
    for world, n in reset_many(6, 2, 2, RESET_TASKS):
        assert not missing_targets(world, n)


def test_reset_lays_out_exactly_the_configured_world():
    config = WorldConfig(size=9, num_agents=2, num_balls=3, num_boxes=4)
    world = BatchedWorld(8, config, RESET_TASKS, seed=1)
    world.reset()
    for n in range(8):
        assert (world.grid[n] == BALL).sum() == 3 and (world.grid[n] == BOX).sum() == 4
        assert sorted(world.occupant[n][world.occupant[n] > 0]) == [1, 2]
        for a in range(2):
            r, c = world.pos[n, a]
            assert world.grid[n, r, c] == EMPTY and world.occupant[n, r, c] == a + 1


# --- determinism and independence --------------------------------------------------------
def rollout(num_worlds: int, seed: int, steps: int = 40, watch: int = 0):
    """World ``watch``'s observations and rewards, under actions that depend only on it."""
    config = WorldConfig(size=8, num_agents=2, num_balls=3, num_boxes=3, max_steps=15)
    world = BatchedWorld(num_worlds, config, RESET_TASKS, seed=seed)
    world.reset()
    rng = np.random.default_rng(99)
    seen_obs, seen_rewards = [world.obs[watch].copy()], []
    for _ in range(steps):
        actions = rng.integers(0, 5, (num_worlds, 2))
        actions[watch] = np.random.default_rng(len(seen_rewards)).integers(0, 5, 2)
        obs, rewards, *_ = world.step(actions)
        seen_obs.append(obs[watch].copy())
        seen_rewards.append(rewards[watch].copy())
    return np.stack(seen_obs), np.stack(seen_rewards)


def test_same_seed_same_episode():
    obs_1, rewards_1 = rollout(3, seed=5)
    obs_2, rewards_2 = rollout(3, seed=5)
    assert np.array_equal(obs_1, obs_2) and np.array_equal(rewards_1, rewards_2)


def test_different_seeds_differ():
    obs_1, _ = rollout(3, seed=5, steps=5)
    obs_2, _ = rollout(3, seed=6, steps=5)
    assert not np.array_equal(obs_1, obs_2)


@pytest.mark.parametrize("num_worlds", [4, 16])  # 16 runs the parallel kernels
def test_a_world_does_not_depend_on_how_many_run_beside_it(num_worlds):
    obs_1, rewards_1 = rollout(1, seed=11)
    obs_n, rewards_n = rollout(num_worlds, seed=11)
    assert np.array_equal(obs_1, obs_n) and np.array_equal(rewards_1, rewards_n)
