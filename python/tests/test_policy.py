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


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("policy")
    (d / "tiny.yaml").write_text(CONFIG)
    cli("train", "--config", str(d / "tiny.yaml"), "--scenario", str(ONE_BAY), "--run-id", "tiny",
        "--runs-dir", str(d / "runs"), "--factories", "4")
    return d / "runs" / "tiny"


@pytest.mark.parametrize("greedy", [True, False])
def test_a_trained_policy_acts_in_python_as_on_the_command_line(run, greedy):
    seed = 4
    policy = lifters.Policy.load(run / "policy.bin", seed=seed)
    assert policy.recurrent and policy.obs_len > 0 and "one-bay" in policy.scenario
    factories, steps = 3, 400
    ref = cli_json("simulate", "--scenario", str(ONE_BAY), "--run", str(run), "--factories", str(factories),
                   "--steps", str(steps), "--seed", str(seed), *(["--greedy"] if greedy else []))
    env = lifters.VecEnv(ONE_BAY, factories, seed=seed, autoreset="same_step")
    obs, _ = env.reset()
    ended = np.zeros(env.num_agents, bool)
    for _ in range(ref["decisions"]):
        obs, _, _, ended, _ = env.step(policy.act(obs, deterministic=greedy, ended=ended))
    mine = env.summary()
    for key in ["bricks_delivered", "picks", "collisions", "mean_reward_per_lifter"]:
        assert mine[key] == ref[key], key
    # Something to agree on: the greedy policy drives into the truck, the sampled one
    # also picks bricks (after 1024 decisions of training).
    assert sum(ref["collisions"].values()) + ref["picks"] > 0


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
