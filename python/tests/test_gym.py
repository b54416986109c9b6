"""lifters.gym.LiftersVectorEnv against Gymnasium's VectorEnv contract."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, VectorEnv

from lifters.gym import LiftersVectorEnv


@pytest.mark.parametrize("autoreset", ["next_step", "same_step"])
def test_vector_env_contract(autoreset):
    env = LiftersVectorEnv("paper-4", 3, seed=2, autoreset=autoreset)
    assert isinstance(env, VectorEnv) and env.num_envs == 12
    assert env.metadata["autoreset_mode"] == (
        AutoresetMode.NEXT_STEP if autoreset == "next_step" else AutoresetMode.SAME_STEP
    )
    obs, info = env.reset(seed=9)
    assert obs.shape == (12, 157) and obs.dtype == np.float32 and env.observation_space.contains(obs)
    env.action_space.seed(0)
    for _ in range(25):
        actions = env.action_space.sample()
        assert actions.shape == (12,)
        obs, rewards, terminated, truncated, infos = env.step(actions)
        assert env.observation_space.contains(obs)
        assert rewards.shape == terminated.shape == truncated.shape == (12,)
        assert isinstance(infos, dict)
    frame = env.render()
    assert frame.ndim == 3 and frame.dtype == np.uint8
    env.close()


def test_a_list_of_seeds_uses_the_first_and_seeding_reproduces():
    a = LiftersVectorEnv("paper-1", 4)
    b = LiftersVectorEnv("paper-1", 4)
    oa, _ = a.reset(seed=[5, 6, 7, 8])
    ob, _ = b.reset(seed=5)
    assert np.array_equal(oa, ob)
    with pytest.raises(ValueError, match="3 seeds for 4"):
        a.reset(seed=[1, 2, 3])
    for t in range(10):
        actions = np.full(4, t % 4)
        assert np.array_equal(a.step(actions)[0], b.step(actions)[0])
