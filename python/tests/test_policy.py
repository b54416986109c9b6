"""lifters.Policy: a policy that `lifters train` made, loaded and run from Python, acts as
`lifters simulate --run R --greedy` does."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ONE_BAY, cli, cli_json

import lifters

CONFIG = """\
behaviors:
  L:
    trainer_type: ppo
    hyperparameters: {batch_size: 64, buffer_size: 256}
    network_settings:
      hidden_units: 32
      num_layers: 1
      memory: {memory_size: 16, sequence_length: 8}
    max_steps: 1024
"""


def train(tmp_path_factory, config: str):
    d = tmp_path_factory.mktemp("policy")
    (d / "tiny.yaml").write_text(config)
    cli("train", "--config", str(d / "tiny.yaml"), "--scenario", str(ONE_BAY), "--run-id", "tiny",
        "--runs-dir", str(d / "runs"), "--factories", "4")
    return d / "runs" / "tiny"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return train(tmp_path_factory, CONFIG)


@pytest.fixture(scope="module")
def masked_run(tmp_path_factory):
    return train(tmp_path_factory, CONFIG.replace("      num_layers: 1\n", "      num_layers: 1\n      mask_unsafe_moves: true\n"))


@pytest.mark.parametrize("greedy,masked", [(True, False), (False, False), (False, True)])
def test_a_trained_policy_acts_in_python_as_on_the_command_line(run, masked_run, greedy, masked):
    seed = 4
    run = masked_run if masked else run
    policy = lifters.Policy.load(run / "policy.bin", seed=seed)
    assert policy.recurrent and policy.obs_len > 0 and "one-bay" in policy.scenario
    factories, steps = 3, 400
    ref = cli_json("simulate", "--scenario", str(ONE_BAY), "--run", str(run), "--factories", str(factories),
                   "--steps", str(steps), "--seed", str(seed), *(["--greedy"] if greedy else []))
    env = lifters.VecEnv(ONE_BAY, factories, seed=seed, autoreset="same_step")
    obs, _ = env.reset()
    ended = np.zeros(env.num_agents, bool)
    for _ in range(ref["decisions"]):
        masks = env.action_masks() if masked else None
        obs, _, _, ended, _ = env.step(policy.act(obs, deterministic=greedy, ended=ended, action_masks=masks))
    mine = env.summary()
    for key in ["bricks_delivered", "picks", "contacts", "blocked_steps", "mean_reward_per_lifter"]:
        assert mine[key] == ref[key], key
    # Something to agree on: the greedy policy drives into the truck, the sampled one
    # also picks bricks (after 1024 decisions of training).
    assert sum(ref["blocked_steps"].values()) + ref["picks"] > 0


def test_action_masks_allow_all_but_the_unsafe_moves_and_a_masking_policy_needs_them(masked_run):
    env = lifters.VecEnv(ONE_BAY, 2, seed=1)
    obs, _ = env.reset()
    masks = env.action_masks()
    assert masks.shape == (env.num_agents, env.action_space.n) and masks.dtype == bool
    # At the spawn points some lifter stands by a wall or a rack; no row masks everything.
    masked = [~masks]
    for t in range(50):
        obs, *_ = env.step(env.random_actions(t))
        masked.append(~env.action_masks())
    assert np.any(masked) and not np.any(np.all(np.concatenate(masked), axis=1))
    policy = lifters.Policy.load(masked_run / "policy.bin")
    with pytest.raises(ValueError, match="no mask came with the observations"):
        policy.act(obs)
    with pytest.raises(ValueError, match=r"action_masks must be bool\[2"):
        policy.act(obs[:2], action_masks=np.ones((2, 3), bool))
    # Twice without `ended`: the memory carries on (it once got lost and the second call
    # panicked).
    for _ in range(2):
        acts = policy.act(obs, deterministic=False, action_masks=env.action_masks())
        assert env.action_masks()[np.arange(env.num_agents), acts].all()


def test_bad_policy_input(run, tmp_path):
    policy = lifters.Policy.load(run / "policy.bin")
    with pytest.raises(ValueError, match=f"takes {policy.obs_len} observation floats per agent, got 157"):
        policy.act(np.zeros((2, 157), np.float32))
    with pytest.raises(FileNotFoundError, match="no policy file"):
        lifters.Policy.load(tmp_path / "missing.bin")
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"not a policy at all")
    with pytest.raises(ValueError, match="junk.bin"):
        lifters.Policy.load(junk)
