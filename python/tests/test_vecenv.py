"""lifters.VecEnv: spaces and dtypes, the zero-copy observations, seeding, both auto-reset
modes, episode statistics, bad input, and agreement with `lifters simulate`."""

from __future__ import annotations

import os

import numpy as np
import pytest
from conftest import ONE_BAY, cli_json, random_rollout
from gymnasium.vector import AutoresetMode

import lifters


def test_shapes_dtypes_and_spaces_hold_every_observation():
    env = lifters.VecEnv("paper-6", 4, seed=1)
    obs, info = env.reset()
    assert env.num_agents == 24 and env.num_lifters == 6 and env.obs_len == 157
    assert obs.shape == (24, 157) and obs.dtype == np.float32 and info == {}
    for t in range(20):
        obs, rewards, terminated, truncated, infos = env.step(env.action_space.sample() * np.ones(24, np.int64))
        assert rewards.shape == (24,) and rewards.dtype == np.float32
        assert terminated.dtype == bool and not terminated.any()
        assert truncated.shape == (24,) and truncated.dtype == bool
        assert all(env.observation_space.contains(o) for o in obs)
        assert infos["picks"].shape == (24,) and set(lifters.EVENT_COLUMNS) <= set(infos)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP


def test_observations_are_a_read_only_view_over_the_simulator():
    env = lifters.VecEnv("paper-6", 3, seed=2)
    obs, _ = env.reset()
    assert obs.base is env._core, "the array's base is the simulator object"
    address = obs.__array_interface__["data"][0]
    before = obs.copy()
    obs2, *_ = env.step(env.random_actions(0))
    assert obs2 is obs and obs2.__array_interface__["data"][0] == address
    assert not np.array_equal(before, obs), "the step wrote into the same buffer"
    env.reset(seed=5)
    assert obs.__array_interface__["data"][0] == address, "reset(seed) keeps the buffer"
    with pytest.raises(ValueError):
        obs[0, 0] = 1.0


def trajectory(seed: int, decisions: int = 30):
    env = lifters.VecEnv("paper-4", 2, seed=0)
    env.reset(seed=seed)
    rng = np.random.default_rng(123)
    frames = []
    for _ in range(decisions):
        obs, r, *_ = env.step(rng.integers(0, env.action_space.n, env.num_agents))
        frames.append((obs.copy(), r.copy()))
    return frames


def test_same_seed_same_trajectory_and_different_seeds_differ():
    a, b, c = trajectory(7), trajectory(7), trajectory(8)
    assert all(np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1]) for x, y in zip(a, b))
    assert any(not np.array_equal(x[0], y[0]) for x, y in zip(a, c))


def test_both_autoreset_modes_return_the_last_observation_before_the_reset():
    same = lifters.VecEnv(ONE_BAY, 3, seed=4, autoreset="same_step")
    nxt = lifters.VecEnv(ONE_BAY, 3, seed=4, autoreset="next_step")
    assert same.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    episode = same.max_decisions
    total = np.zeros(3, np.float64)
    for t in range(episode):
        a = same.random_actions(t)
        s_obs, s_r, _, s_tr, s_info = same.step(a)
        n_obs, n_r, _, n_tr, n_info = nxt.step(a)
        total += s_r
        assert np.array_equal(s_r, n_r) and np.array_equal(s_tr, n_tr)
        assert s_tr.all() == (t == episode - 1) and s_tr.any() == (t == episode - 1)
    assert np.array_equal(n_obs, s_info["final_obs"]), "next_step returns what same_step puts in final_obs"
    assert s_info["_final_obs"].all() and "final_obs" not in n_info
    assert not np.array_equal(s_obs, s_info["final_obs"]), "same_step returns the new episode's first"
    assert np.array_equal(s_info["episode"]["l"], [episode] * 3) and s_info["_episode"].all()
    np.testing.assert_allclose(s_info["episode"]["r"], total, rtol=1e-5, atol=1e-4)
    first = s_obs.copy()
    n_obs, n_r, _, n_tr, _ = nxt.step(nxt.random_actions(999))
    assert np.array_equal(n_obs, first) and not n_r.any() and not n_tr.any(), "the reset step of next_step"
    for t in range(5):
        a = same.random_actions(500 + t)
        s_obs, s_r, *_ = same.step(a)
        n_obs, n_r, *_ = nxt.step(a)
        assert np.array_equal(s_obs, n_obs) and np.array_equal(s_r, n_r), f"decision {t} of the next episode"


@pytest.mark.parametrize("scenario", ["paper-1", "paper-6", "shared-6", str(ONE_BAY)])
def test_python_equals_lifters_simulate_bit_for_bit(scenario, tmp_path):
    factories, steps, seed = 4, 300, 3
    obs_file = tmp_path / "obs.f32"
    ref = cli_json(
        "simulate", "--scenario", scenario, "--policy", "random", "--factories", str(factories),
        "--steps", str(steps), "--seed", str(seed), "--obs-out", str(obs_file),
    )
    # same_step is the simulator's own auto-reset (one-bay's episodes end within the 300
    # steps; next_step would spend a decision on each reset).
    env = lifters.VecEnv(scenario, factories, seed=seed, autoreset="same_step")
    rewards = random_rollout(env, ref["decisions"])
    mine = env.summary()
    for key in ["bricks_delivered", "picks", "collections_completed", "bricks_on_floor", "bricks_carried",
                "contacts", "blocked_steps", "mean_reward_per_lifter"]:
        assert mine[key] == ref[key], f"{scenario}: {key}"
    final = np.fromfile(obs_file, "<f4").reshape(env.num_agents, env.obs_len)
    assert np.array_equal(env._obs, final), f"{scenario}: the last observations, bit for bit"
    # The simulator sums rewards in f32 per decision; the summary recomputes them from
    # the event counters in f64.
    per_lifter = np.sum(rewards, dtype=np.float64) / env.num_agents
    assert per_lifter == pytest.approx(ref["mean_reward_per_lifter"], abs=1e-3)


def test_event_columns_add_up_to_the_summary():
    env = lifters.VecEnv("shared-6", 2, seed=5)
    sums = {name: 0 for name in lifters.EVENT_COLUMNS}
    for t in range(120):
        *_, infos = env.step(env.random_actions(t))
        for name in sums:
            sums[name] += int(infos[name].sum())
    s = env.summary()
    assert sums["picks"] == s["picks"] > 0
    for figure in ("contacts", "blocked_steps"):
        for kind, n in s[figure].items():
            assert sums[f"{figure}_{kind}"] == n, (figure, kind)
    assert 0 < sum(s["contacts"].values()) <= sum(s["blocked_steps"].values())


def test_bad_input_is_a_value_error_naming_the_problem(tmp_path):
    env = lifters.VecEnv("paper-1", 2)
    cases = [
        (np.zeros(3, np.int64), "shape (2,)"),
        (np.zeros(2, np.float32), "must be integers"),
        (np.array([0, 7]), "action 7 for agent 1"),
        (np.array([-1, 0]), "action -1 for agent 0"),
    ]
    for actions, needle in cases:
        with pytest.raises(ValueError, match=needle.replace("(", r"\(").replace(")", r"\)")):
            env.step(actions)
    with pytest.raises(ValueError, match="unknown scenario `no-such-factory`"):
        lifters.VecEnv("no-such-factory", 1)
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nmax_steps = "many"\n')
    with pytest.raises(ValueError, match="max_steps"):
        lifters.VecEnv(bad, 1)
    with pytest.raises(ValueError, match="num_factories must be at least 1"):
        lifters.VecEnv("paper-1", 0)
    with pytest.raises(ValueError, match="autoreset"):
        lifters.VecEnv("paper-1", 1, autoreset="sometimes")
    with pytest.raises(ValueError, match="backend"):
        lifters.VecEnv("paper-1", 1, backend="tpu")
    env.close()
    with pytest.raises(ValueError, match="closed"):
        env.step(np.zeros(2, np.int64))


def test_render_is_an_rgb_picture():
    env = lifters.VecEnv("paper-4", 2)
    env.step(env.random_actions(0))
    img = env.render(1, width=320)
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[1] == 320 and img.shape[2] == 3
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 8, "a picture, not a blank"
    with pytest.raises(ValueError, match="factory 2 does not exist"):
        env.render(2)


def test_the_gpu_backend_equals_the_cpu():
    try:
        gpu = lifters.VecEnv("paper-6", 3, backend="gpu", seed=6, autoreset="same_step")
    except ValueError as e:
        if "LIFTERS_REQUIRE_GPU" in os.environ:
            raise
        pytest.skip(f"no GPU adapter: {e}")
    cpu = lifters.VecEnv("paper-6", 3, backend="cpu", seed=6, autoreset="same_step")
    for t in range(40):
        g_obs, g_r, *_ = gpu.step(gpu.random_actions(t))
        c_obs, c_r, *_ = cpu.step(cpu.random_actions(t))
        np.testing.assert_allclose(g_obs, c_obs, atol=1e-5, err_msg=f"decision {t}: observations")
        np.testing.assert_allclose(g_r, c_r, atol=1e-5, err_msg=f"decision {t}: rewards")
    assert gpu.summary() == cpu.summary()
    with pytest.raises(ValueError, match="next_step.*CPU"):
        lifters.VecEnv("paper-6", 1, backend="gpu")
