# Beyond the paper: the three trainers of configs/experiments/paper.yaml on shared-6, all
# of them with action masks (the moves that would run into something during the decision
# get probability 0, in the policy and, for SAC, in its soft target too).
#   lifters experiment --spec configs/experiments/masked.yaml
name: masked
matrix:
  scenarios: [shared-6]
  trainers: [configs/ppo.yaml, configs/sac.yaml, configs/proposed.yaml]
  seeds: [0, 1, 2]
  max_steps: 1.5e6
  factories: 64
  demo_episodes: 8
  mask_unsafe_moves: true
eval:
  seeds: 5
  steps: 3000
