"""The PettingZoo ParallelEnv: API conformance, per-agent data, episode ends, bad actions."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from findshape_sim import ActionError, BatchedWorld, Target, Task, stack_views
from findshape_sim.constants import STILL
from findshape_sim.parallel_env import FindShapeParallelEnv, parallel_env

RED_BOXES = Task((Target.from_names("red", "box"),), "collect the red boxes")
SMALL = {"size": 7, "num_agents": 3, "num_balls": 2, "num_boxes": 3, "instructions": [RED_BOXES]}


@pytest.mark.parametrize("kwargs", [{}, {"with_mission": False}, {"max_steps": 15}])
def test_parallel_api_test_passes_without_warnings(kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(parallel_env(**SMALL, **kwargs), num_cycles=300)
    assert [str(w.message) for w in caught] == []


def test_agents_spaces_and_observations():
    env = parallel_env(**SMALL)
    obs, infos = env.reset(seed=0)
    assert env.possible_agents == env.agents == ["agent_0", "agent_1", "agent_2"]
    for agent in env.agents:
        assert obs[agent] in env.observation_space(agent)
        assert obs[agent]["image"].shape == (7, 7, 6)
        assert obs[agent]["mission"] == "collect the red boxes"
        assert env.action_space(agent).n == 5
        assert infos[agent]["task"] == RED_BOXES
    assert env.state().shape == env.state_space.shape == (7, 7, 18)
    assert np.array_equal(env.state(), stack_views(env.world.obs[0]))


def test_per_agent_data_matches_the_core():
    env = parallel_env(**SMALL)
    obs, _ = env.reset(seed=3)
    world = BatchedWorld(1, env.config, [RED_BOXES], seed=3, auto_reset=False)
    world.reset()
    rng = np.random.default_rng(0)
    for _ in range(40):
        actions = rng.integers(0, 5, 3)
        obs, rewards, terminations, truncations, infos = env.step(
            {f"agent_{i}": int(a) for i, a in enumerate(actions)}
        )
        core_obs, core_rewards, core_term, core_trunc, core_info = world.step(actions[None])
        for i, agent in enumerate(env.possible_agents):
            assert np.array_equal(obs[agent]["image"], core_obs[0, i])
            assert rewards[agent] == core_rewards[0, i]
            assert infos[agent]["picked"] == core_info["picked"][0, i]
            assert terminations[agent] == core_term[0] and truncations[agent] == core_trunc[0]
        if not env.agents:
            break


def test_every_agent_is_truncated_together_at_max_steps():
    env = parallel_env(**SMALL, max_steps=3)
    env.reset(seed=1)
    still = dict.fromkeys(env.agents, STILL)
    for _ in range(2):
        _, _, terminations, truncations, _ = env.step(still)
        assert not any(terminations.values()) and not any(truncations.values())
    _, _, terminations, truncations, _ = env.step(still)
    assert all(truncations.values()) and not any(terminations.values())
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step(still)


def test_observations_are_fresh_arrays():
    env = parallel_env(**SMALL, with_mission=False)
    first, _ = env.reset(seed=0)
    second, *_ = env.step(dict.fromkeys(env.agents, STILL))
    assert not np.shares_memory(first["agent_0"], second["agent_0"])
    assert not np.shares_memory(second["agent_0"], env.world.obs)


def test_bad_actions_raise_action_error_naming_them():
    env = FindShapeParallelEnv(**SMALL)
    env.reset(seed=0)
    with pytest.raises(ActionError, match="agent_2"):
        env.step({"agent_0": 0, "agent_1": 0})
    with pytest.raises(ActionError, match="action 7"):
        env.step({"agent_0": 0, "agent_1": 7, "agent_2": 0})
    with pytest.raises(ActionError, match="one integer"):
        env.step({"agent_0": 0, "agent_1": [1, 2], "agent_2": 0})
