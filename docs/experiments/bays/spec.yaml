# The paper's evaluation (Figs 3–10): {paper-1, paper-4, paper-6} × {PPO, SAC, the proposed
# model} × 3 training seeds, 1.5 M decisions each (the paper's budget), every policy tested
# on 5 seeds for the first five minutes. About 5 hours on a 2-core CPU (docs/experiments.md).
#   lifters experiment --spec configs/experiments/paper.yaml
name: paper
matrix:
  scenarios: [paper-1, paper-4, paper-6]
  trainers: [configs/ppo.yaml, configs/sac.yaml, configs/proposed.yaml]
  seeds: [0, 1, 2]
  max_steps: 1.5e6
  # As the measurements of docs/learning.md: 64 factories stepped together.
  factories: 64
  demo_episodes: 8
eval:
  seeds: 5
  steps: 3000
