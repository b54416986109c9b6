"""PPO in the style of CleanRL's ``ppo.py``, over ``lifters.gym.LiftersVectorEnv``: one
shared policy for every lifter of every factory, each lifter one Gymnasium sub-env.

Needs torch (not installed by ``python/test.sh``; ``pip install torch``):

    python python/examples/ppo_vector.py --scenario paper-1 --num-factories 64 --total-timesteps 1000000

It prints decisions per second and the mean return of the episodes that ended, as
CleanRL logs ``charts/episodic_return``. Observations are normalised by a running mean
and variance (as CleanRL's continuous-action variant and ML-Agents' ``normalize: true``),
since positions and distances are in units of the 200 m floor.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
import torch.nn as nn
from torch.distributions.categorical import Categorical

from lifters.gym import LiftersVectorEnv


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper-1")
    p.add_argument("--num-factories", type=int, default=64)
    p.add_argument("--total-timesteps", type=int, default=1_000_000, help="decisions, over all lifters")
    p.add_argument("--num-steps", type=int, default=64, help="decisions per sub-env per rollout")
    p.add_argument("--learning-rate", type=float, default=3e-4)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--num-minibatches", type=int, default=8)
    p.add_argument("--update-epochs", type=int, default=3)
    p.add_argument("--clip-coef", type=float, default=0.2)
    p.add_argument("--ent-coef", type=float, default=0.01)
    p.add_argument("--vf-coef", type=float, default=0.5)
    p.add_argument("--max-grad-norm", type=float, default=0.5)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--threads", type=int, default=2)
    return p.parse_args()


class RunningNorm:
    """Running mean and variance of the observations (Welford over batches)."""

    def __init__(self, n: int) -> None:
        self.mean, self.var, self.count = np.zeros(n), np.ones(n), 1e-4

    def __call__(self, x: np.ndarray, update: bool = True) -> np.ndarray:
        if update:
            m, v, k = x.mean(0), x.var(0), x.shape[0]
            delta, total = m - self.mean, self.count + k
            self.mean = self.mean + delta * k / total
            self.var = (self.var * self.count + v * k + delta**2 * self.count * k / total) / total
            self.count = total
        return np.clip((x - self.mean) / np.sqrt(self.var + 1e-8), -5, 5).astype(np.float32)


def layer(n_in: int, n_out: int, std: float = np.sqrt(2)) -> nn.Linear:
    lin = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(lin.weight, std)
    nn.init.constant_(lin.bias, 0.0)
    return lin


class Agent(nn.Module):
    def __init__(self, obs_len: int, actions: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(layer(obs_len, 128), nn.Tanh(), layer(128, 128), nn.Tanh(), layer(128, 1, 1.0))
        self.actor = nn.Sequential(
            layer(obs_len, 128), nn.Tanh(), layer(128, 128), nn.Tanh(), layer(128, actions, 0.01)
        )

    def value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x)

    def action_and_value(self, x: torch.Tensor, action: torch.Tensor | None = None):
        dist = Categorical(logits=self.actor(x))
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action), dist.entropy(), self.critic(x)


def main() -> None:
    args = parse_args()
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    envs = LiftersVectorEnv(args.scenario, args.num_factories, seed=args.seed)
    n, obs_len = envs.num_envs, envs.single_observation_space.shape[0]
    batch = n * args.num_steps
    minibatch = batch // args.num_minibatches
    agent = Agent(obs_len, envs.single_action_space.n)
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)
    norm = RunningNorm(obs_len)

    obs = torch.zeros((args.num_steps, n, obs_len))
    actions = torch.zeros((args.num_steps, n), dtype=torch.long)
    logprobs = torch.zeros((args.num_steps, n))
    rewards = torch.zeros((args.num_steps, n))
    dones = torch.zeros((args.num_steps, n))
    values = torch.zeros((args.num_steps, n))

    raw, _ = envs.reset(seed=args.seed)
    next_obs = torch.from_numpy(norm(raw))
    next_done = torch.zeros(n)
    updates = max(1, args.total_timesteps // batch)
    decisions, start, returns = 0, time.time(), []
    for update in range(1, updates + 1):
        optimizer.param_groups[0]["lr"] = args.learning_rate * (1.0 - (update - 1.0) / updates)
        for step in range(args.num_steps):
            decisions += n
            obs[step], dones[step] = next_obs, next_done
            with torch.no_grad():
                action, logprob, _, value = agent.action_and_value(next_obs)
            values[step], actions[step], logprobs[step] = value.flatten(), action, logprob
            raw, reward, terminated, truncated, infos = envs.step(action.numpy())
            rewards[step] = torch.from_numpy(reward)
            next_obs = torch.from_numpy(norm(raw))
            next_done = torch.from_numpy((terminated | truncated).astype(np.float32))
            if "episode" in infos:
                returns.extend(infos["episode"]["r"][infos["_episode"]].tolist())

        # Generalised advantage estimation. With next_step auto-reset, a sub-env that
        # ended returns its last observation and starts again one step later, so the
        # bootstrap is cut exactly where `done` says.
        with torch.no_grad():
            next_value = agent.value(next_obs).reshape(1, -1)
            advantages = torch.zeros_like(rewards)
            last = 0
            for t in reversed(range(args.num_steps)):
                nonterminal = 1.0 - (next_done if t == args.num_steps - 1 else dones[t + 1])
                nxt = next_value if t == args.num_steps - 1 else values[t + 1]
                delta = rewards[t] + args.gamma * nxt * nonterminal - values[t]
                advantages[t] = last = delta + args.gamma * args.gae_lambda * nonterminal * last
            target = advantages + values

        b_obs, b_logprobs, b_actions = obs.reshape(-1, obs_len), logprobs.reshape(-1), actions.reshape(-1)
        b_adv, b_target, b_values = advantages.reshape(-1), target.reshape(-1), values.reshape(-1)
        for _ in range(args.update_epochs):
            order = torch.randperm(batch)
            for begin in range(0, batch, minibatch):
                mb = order[begin : begin + minibatch]
                _, newlogprob, entropy, newvalue = agent.action_and_value(b_obs[mb], b_actions[mb])
                ratio = (newlogprob - b_logprobs[mb]).exp()
                adv = b_adv[mb]
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                pg_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)).mean()
                v_loss = 0.5 * ((newvalue.flatten() - b_target[mb]) ** 2).mean()
                loss = pg_loss - args.ent_coef * entropy.mean() + args.vf_coef * v_loss
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optimizer.step()

        recent = np.mean(returns[-200:]) if returns else float("nan")
        print(
            f"update {update}/{updates}  decisions {decisions}  {decisions / (time.time() - start):.0f} decisions/s  "
            f"episodic return {recent:.3f} ({len(returns)} episodes)  entropy {entropy.mean().item():.3f}",
            flush=True,
        )
    envs.close()


if __name__ == "__main__":
    main()
