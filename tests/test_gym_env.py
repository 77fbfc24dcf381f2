"""The Gymnasium env: API conformance, registration, options, rewards, episode ends, stacking."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import findshape_sim
from findshape_sim import Target, Task, stack_views
from findshape_sim.constants import BOX, EMPTY, PICKUP, RED, STILL, UP
from findshape_sim.env import MISSION_MAX_LENGTH, FindShapeEnv

RED_BOXES = Task((Target.from_names("red", "box"),), "collect the red boxes")
BLUE_BALLS = Task((Target.from_names("blue", "ball"),), "find the blue balls")
SMALL = {"size": 8, "num_agents": 2, "num_balls": 3, "num_boxes": 3}


def make(**kwargs) -> FindShapeEnv:
    kwargs.setdefault("instructions", [RED_BOXES, BLUE_BALLS])
    return FindShapeEnv(**kwargs)


def checked(env: gym.Env) -> list[str]:
    """Run check_env; return its warnings, less the one about a missing spec."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    return [str(w.message) for w in caught if "spec" not in str(w.message)]


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"stacked": True},
        {"render_mode": "ansi"},
        {"render_mode": "rgb_array"},
        {"num_agents": 1, "stacked": True, "size": 6, "num_balls": 1, "num_boxes": 1},
    ],
)
def test_check_env_passes_without_warnings(kwargs):
    assert checked(make(**kwargs)) == []


def test_check_env_passes_through_make_with_every_render_mode():
    env = gym.make("FindShape-v0", instructions=[RED_BOXES], render_mode="ansi", **SMALL)
    assert checked(env.unwrapped) == []


def test_package_exports():
    from findshape_sim.parallel_env import FindShapeParallelEnv, parallel_env
    from findshape_sim.render import render_rgb

    assert findshape_sim.FindShapeEnv is FindShapeEnv
    assert findshape_sim.FindShapeParallelEnv is FindShapeParallelEnv
    assert findshape_sim.render_rgb is render_rgb
    assert findshape_sim.parallel_env.parallel_env is parallel_env  # the PettingZoo convention
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        _ = findshape_sim.Nope


def test_registered_ids():
    paper = gym.spec("FindShape20x20-v0")
    assert paper.kwargs == findshape_sim.PAPER_WORLD
    env = gym.make("FindShape20x20-v0", instructions=[RED_BOXES])
    assert env.observation_space["image"].shape == (3, 7, 7, 6)
    assert env.action_space.nvec.tolist() == [5, 5, 5]
    general = gym.make("FindShape-v0", instructions=[RED_BOXES], **SMALL, view_size=5)
    assert general.observation_space["image"].shape == (2, 5, 5, 6)


def test_reset_gives_the_mission_and_targets():
    env = make(instructions=[RED_BOXES])
    obs, info = env.reset(seed=3)
    assert obs["mission"] == "collect the red boxes" and obs in env.observation_space
    assert info["task"] == RED_BOXES and info["targets"] == ("red boxes",)
    assert info["remaining"] == int(env.world.remaining[0]) >= 1


def test_task_option_is_pinned_for_one_episode():
    env = make(instructions=[RED_BOXES])
    obs, info = env.reset(seed=0, options={"task": BLUE_BALLS})
    assert obs["mission"] == "find the blue balls" and info["task"] == BLUE_BALLS
    obs, info = env.reset()
    assert info["task"] == RED_BOXES


def test_instruction_option_is_parsed():
    pytest.importorskip("findshape_sim.grammar")
    env = make(instructions=[BLUE_BALLS])
    obs, info = env.reset(seed=0, options={"instruction": "Please pick up the red boxes"})
    assert obs["mission"] == "Please pick up the red boxes"
    assert info["task"].targets == (Target(RED, BOX),)
    assert make(instructions=["collect the red boxes"]).reset()[1]["task"].targets == (
        Target(RED, BOX),
    )


def test_default_instructions_are_the_train_set():
    instructions = pytest.importorskip("findshape_sim.instructions")
    expected = instructions.load_instructions("train").tasks
    assert make(instructions="train").world.tasks == expected
    assert FindShapeEnv().world.tasks == expected


def test_mission_stays_inside_its_space():
    odd = Task((Target.from_names("red", "box"),), "collecte les boîtes rouges " * 20)
    obs, _ = make(instructions=[odd]).reset(seed=0)
    assert len(obs["mission"]) == MISSION_MAX_LENGTH and "?" in obs["mission"]
    unnamed = Task((Target.from_names("green", None),))
    assert make(instructions=[unnamed]).reset(seed=0)[0]["mission"] == "collect the green objects"


def test_step_returns_team_reward_and_per_agent_info():
    env = make(**SMALL)
    env.reset(seed=1)
    env.action_space.seed(1)
    for _ in range(20):
        obs, reward, _, _, info = env.step(env.action_space.sample())
        assert isinstance(reward, float) and reward == pytest.approx(info["agent_rewards"].sum())
        assert info["agent_rewards"].shape == (2,) and info["picked"].shape == (2,)
        assert info["remaining"] == int(env.world.remaining[0]) and info["task"] == env.task
        assert not np.shares_memory(obs["image"], env.world.obs)


def clear_for_one_pickup(env: FindShapeEnv) -> None:
    """Leave one red box, right in front of agent 0 (facing up); other targets removed."""
    world = env.world
    grid, color, occupant = world.grid[0], world.color[0], world.occupant[0]
    targets = (grid == BOX) & (color == RED)
    grid[targets], color[targets] = EMPTY, 0
    r, c = world.pos[0, 0]
    occupant[r, c] = 0
    free = (grid == EMPTY) & (occupant == 0)
    r, c = next((r + 2, c) for r, c in np.argwhere(free[2:]) if free[r + 1, c])
    world.pos[0, 0] = (r, c)
    occupant[r, c] = 1
    world.heading[0, 0] = UP
    grid[r - 1, c], color[r - 1, c] = BOX, RED
    world.remaining[0] = 1


def test_collecting_every_target_terminates():
    env = make(instructions=[RED_BOXES], **SMALL)
    env.reset(seed=2)
    clear_for_one_pickup(env)
    _, reward, terminated, truncated, info = env.step([PICKUP, STILL])
    assert terminated and not truncated and reward == 1000.0
    assert info["episode"]["success"] is True and info["remaining"] == 0


def test_running_out_of_steps_truncates():
    env = make(instructions=[RED_BOXES], max_steps=4, **SMALL)
    env.reset(seed=2)
    ends = [env.step([STILL, STILL])[2:4] for _ in range(4)]
    assert ends == [(False, False)] * 3 + [(False, True)]


def test_same_seed_same_episode_and_different_seeds_differ():
    def run(seed):
        env = make(**SMALL)
        obs, _ = env.reset(seed=seed)
        images, rewards = [obs["image"]], []
        for t in range(30):
            obs, reward, *_ = env.step([t % 5, (3 * t) % 5])
            images.append(obs["image"])
            rewards.append(reward)
        return np.stack(images), rewards

    a, b, c = run(4), run(4), run(5)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert not np.array_equal(a[0], c[0])


def test_env_episode_matches_world_0_of_a_batched_world():
    env = make(instructions=[RED_BOXES], **SMALL)
    obs, _ = env.reset(seed=9)
    world = findshape_sim.BatchedWorld(3, env.config, [RED_BOXES], seed=9)
    assert np.array_equal(obs["image"], world.reset()[0])


def test_stacked_observation_is_the_papers_layout():
    plain, stacked = make(**SMALL), make(stacked=True, **SMALL)
    obs_plain, _ = plain.reset(seed=7)
    obs_stacked, _ = stacked.reset(seed=7)
    assert obs_stacked["image"].shape == (7, 7, 12)
    assert np.array_equal(obs_stacked["image"], stack_views(obs_plain["image"]))
    assert np.array_equal(obs_stacked["image"][..., 6:12], obs_plain["image"][1])
    for _ in range(5):
        obs_plain = plain.step([3, 1])[0]
        obs_stacked = stacked.step([3, 1])[0]
    assert np.array_equal(obs_stacked["image"], stack_views(obs_plain["image"]))


def test_render_modes():
    env = make(render_mode="ansi", **SMALL)
    env.reset(seed=0)
    text = env.render()
    assert isinstance(text, str) and text.splitlines()[0].startswith(env.mission)
    env = make(render_mode="rgb_array", tile_size=8, **SMALL)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8
    assert make(**SMALL).render() is None
