"""One shared PPO policy for every lifter, trained by RLlib on the PettingZoo environment,
with ``--env-runners`` processes stepping factories: the way past one machine.

Needs ``ray[rllib]`` and torch (large; not installed by ``python/test.sh``):

    pip install "ray[rllib]" torch
    python python/examples/rllib_ppo.py --scenario paper-6 --env-runners 2 --iterations 5

On a Ray cluster, start the head and the workers (``ray start --head`` on one machine,
``ray start --address HEAD:6379`` on the others, each with this package installed) and
point the script at it with ``--address HEAD:6379``; ``--env-runners`` then spreads over
the cluster's CPUs.

RLlib's multi-agent API moves one Python dict per agent per step through its runners,
where the native trainer (``lifters train``) steps thousands of factories in one call:
the script prints its env steps per second so the two can be compared on one machine.
"""

from __future__ import annotations

import argparse
import time

import ray
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
from ray.tune.registry import register_env

from lifters.pettingzoo import parallel_env


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper-6")
    p.add_argument("--env-runners", type=int, default=2)
    p.add_argument("--iterations", type=int, default=5)
    p.add_argument("--batch", type=int, default=4000, help="agent steps per training iteration")
    p.add_argument("--address", default=None, help="a Ray cluster's head (host:port); local by default")
    p.add_argument("--num-cpus", type=int, default=2, help="CPUs of the local Ray instance")
    return p.parse_args()


def main() -> None:
    args = parse_args()
    if args.address:
        ray.init(address=args.address)
    else:
        ray.init(num_cpus=args.num_cpus, include_dashboard=False)
    register_env("lifters", lambda cfg: ParallelPettingZooEnv(parallel_env(cfg["scenario"], seed=cfg.worker_index)))
    config = (
        PPOConfig()
        .environment("lifters", env_config={"scenario": args.scenario})
        .env_runners(num_env_runners=args.env_runners, num_envs_per_env_runner=1)
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, *a, **k: "shared")
        .training(train_batch_size_per_learner=args.batch, minibatch_size=min(512, args.batch), num_epochs=3)
    )
    algo = config.build_algo()
    start = time.time()
    for i in range(1, args.iterations + 1):
        result = algo.train()
        runners = result.get("env_runners", {})
        steps = runners.get("num_agent_steps_sampled_lifetime", result.get("num_agent_steps_sampled_lifetime"))
        if isinstance(steps, dict):
            steps = sum(steps.values())
        elapsed = time.time() - start
        print(
            f"iteration {i}: agent steps {steps}  {steps / elapsed:.0f} agent decisions/s (sampling and training)  "
            f"episode return {runners.get('episode_return_mean', float('nan'))}",
            flush=True,
        )
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()
