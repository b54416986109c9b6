"""lifters.pettingzoo.parallel_env through PettingZoo's own API and seed tests."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ONE_BAY
from pettingzoo.test import parallel_api_test, parallel_seed_test

from lifters.pettingzoo import parallel_env

SCENARIOS = ["paper-1", "paper-6", str(ONE_BAY)]


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_parallel_api(scenario):
    parallel_api_test(parallel_env(scenario), num_cycles=300)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_parallel_seed(scenario):
    parallel_seed_test(lambda: parallel_env(scenario), num_cycles=60)


def test_agents_state_and_episode_end():
    env = parallel_env(str(ONE_BAY))
    obs, infos = env.reset(seed=3)
    assert env.agents == ["lifter_0"] and set(obs) == {"lifter_0"}
    assert env.state().shape == env.state_space.shape
    steps = 0
    while env.agents:
        obs, rewards, terms, truncs, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
        steps += 1
        assert not any(terms.values())
    assert steps == 40 and all(truncs.values()), "one-bay's episode is 200 steps, 40 decisions"
    assert np.array_equal(env.state(), obs["lifter_0"]), "state() is the agents' observations"
    with pytest.raises(ValueError, match="reset"):
        env.step({"lifter_0": 0})
