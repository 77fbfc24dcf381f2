"""Bad input to the world and its APIs fails loudly, naming the value and what is accepted."""

from __future__ import annotations

import numpy as np
import pytest

from findshape_sim import ActionError, BatchedWorld, ConfigError, Target, Task, WorldConfig
from findshape_sim.env import FindShapeEnv
from findshape_sim.parallel_env import FindShapeParallelEnv

RED_BOXES = Task((Target.from_names("red", "box"),), "collect the red boxes")
SMALL = {"size": 6, "num_agents": 2, "num_balls": 2, "num_boxes": 2}


# --- world configuration -----------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, named, accepted",
    [
        (
            {"size": 5, "num_agents": 3, "num_balls": 4, "num_boxes": 4},
            "5x5 grid has 9 free cells",
            "3 agents + 4 balls + 4 boxes = 11",
        ),
        ({"view_size": 6}, "view_size=6", "must be odd and >= 3"),
        ({"view_size": 1}, "view_size=1", "must be odd and >= 3"),
        ({"num_balls": -1}, "num_balls=-1", "must be >= 0"),
        ({"num_boxes": -3}, "num_boxes=-3", "must be >= 0"),
        ({"num_agents": 0}, "num_agents=0", "at least 1"),
        ({"size": 3}, "size=3", "at least 4"),
        ({"max_steps": 0}, "max_steps=0", "must be >= 1"),
        ({"size": 20.0}, "size=20.0", "not an integer"),
        ({"num_balls": 0, "num_boxes": 0}, "num_balls + num_boxes", ">= 1"),
    ],
)
def test_world_config_errors_name_the_value_and_the_range(kwargs, named, accepted):
    with pytest.raises(ConfigError) as raised:
        WorldConfig(**kwargs)
    assert named in str(raised.value) and accepted in str(raised.value)


def test_config_errors_reach_the_envs_unchanged():
    with pytest.raises(ConfigError, match="view_size=4"):
        FindShapeEnv(view_size=4, instructions=[RED_BOXES])
    with pytest.raises(ConfigError, match="num_boxes=-1"):
        FindShapeParallelEnv(num_boxes=-1, instructions=[RED_BOXES])


def test_bad_env_options():
    with pytest.raises(ConfigError, match=r"render_mode='human'.*ansi, rgb_array"):
        FindShapeEnv(render_mode="human", instructions=[RED_BOXES])
    with pytest.raises(ConfigError, match="unknown reward fields \\['target'\\]"):
        FindShapeEnv(rewards={"target": 5.0}, instructions=[RED_BOXES])
    with pytest.raises(ConfigError, match="instructions is empty"):
        FindShapeEnv(instructions=[])
    with pytest.raises(TypeError, match="Task or an instruction string"):
        FindShapeEnv(instructions=[42])
    with pytest.raises(ConfigError, match=r"1 ball target\(s\) but the world holds num_balls=0"):
        FindShapeEnv(num_balls=0, instructions=[Task((Target.from_names("red", "ball"),))])
    env = FindShapeEnv(**SMALL, instructions=[RED_BOXES])
    with pytest.raises(TypeError, match="options\\['task'\\] must be a Task"):
        env.reset(options={"task": "red boxes"})
    with pytest.raises(TypeError, match="options\\['instruction'\\] must be a str"):
        env.reset(options={"instruction": 3})


def test_rewards_may_be_given_as_a_dict():
    env = FindShapeEnv(**SMALL, rewards={"bump": -5.0}, instructions=[RED_BOXES])
    assert env.config.rewards.bump == -5.0 and env.config.rewards.target_pickup == 1000.0


# --- actions -----------------------------------------------------------------------------
def world() -> BatchedWorld:
    w = BatchedWorld(2, WorldConfig(**SMALL), [RED_BOXES], seed=0)
    w.reset()
    return w


@pytest.mark.parametrize(
    "actions, message",
    [
        (np.zeros((2, 3), dtype=np.int64), r"shape \(2, 3\); expected \(2, 2\)"),
        (np.zeros(4, dtype=np.int64), r"shape \(4,\); expected \(2, 2\)"),
        ([[0, 5], [0, 0]], r"action 5 for world 0 agent 1 is out of range; accepted: 0\.\.4"),
        ([[0, 0], [-1, 0]], r"action -1 for world 1 agent 0"),
        ([[0, 0], [0, 1.5]], r"integers 0\.\.4"),
        ([[0, 0], [0, np.nan]], r"integers 0\.\.4"),
        ([["a", "b"], ["c", "d"]], r"integers 0\.\.4"),
    ],
)
def test_bad_world_actions_raise_action_error(actions, message):
    with pytest.raises(ActionError, match=message):
        world().step(actions)


def test_whole_float_actions_are_accepted():
    world().step(np.array([[3.0, 1.0], [0.0, 4.0]]))


@pytest.mark.parametrize(
    "action, message",
    [
        ([0, 1, 2], r"shape \(3,\); expected \(2,\)"),
        ([[0, 1]], r"shape \(1, 2\); expected \(2,\)"),
        ([0, 9], r"action 9 .* agent 1 is out of range"),
        ([-2, 0], r"action -2 .* agent 0 is out of range"),
    ],
)
def test_bad_env_actions_raise_action_error(action, message):
    env = FindShapeEnv(**SMALL, instructions=[RED_BOXES])
    env.reset(seed=0)
    with pytest.raises(ActionError, match=message):
        env.step(action)


def test_single_agent_env_takes_a_bare_int():
    env = FindShapeEnv(size=5, num_agents=1, num_balls=1, num_boxes=1, instructions=[RED_BOXES])
    env.reset(seed=0)
    env.step(2)
    assert env.world.steps[0] == 1


def test_failed_step_changes_nothing():
    w = world()
    before = (w.grid.copy(), w.pos.copy(), w.steps.copy())
    with pytest.raises(ActionError):
        w.step([[3, 3], [3, 7]])
    assert all(np.array_equal(a, b) for a, b in zip(before, (w.grid, w.pos, w.steps), strict=True))


# --- instructions ------------------------------------------------------------------------
def test_env_given_a_bad_instruction_raises_the_grammars_error():
    grammar = pytest.importorskip("findshape_sim.grammar")
    env = FindShapeEnv(**SMALL, instructions=[RED_BOXES])
    with pytest.raises(grammar.InstructionError):
        env.reset(options={"instruction": "collect the purple unicorns"})
    with pytest.raises(grammar.InstructionError):
        FindShapeEnv(**SMALL, instructions=["fly to the moon"])
    with pytest.raises(grammar.InstructionError):
        FindShapeParallelEnv(**SMALL, instructions=[RED_BOXES]).reset(
            options={"instruction": "collect the red"}
        )


@pytest.mark.parametrize("dtype", [np.int32, np.uint8])
def test_envs_take_any_integer_dtype(dtype):
    env = FindShapeEnv(**SMALL, instructions=[RED_BOXES])
    env.reset(seed=0)
    assert env.step(np.array([3, 1], dtype=dtype))[4]["steps"] == 1
    penv = FindShapeParallelEnv(**SMALL, instructions=[RED_BOXES])
    penv.reset(seed=0)
    penv.step({"agent_0": dtype(3), "agent_1": dtype(1)})
    assert penv.world.steps[0] == 1
