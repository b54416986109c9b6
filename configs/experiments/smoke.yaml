# The paper's matrix at a tiny budget: the whole pipeline (demonstrations, training,
# evaluation, figures, report) in a few minutes, for CI and for a first look. The numbers
# it gives mean nothing about learning; configs/experiments/paper.yaml is the real run.
#   lifters experiment --spec configs/experiments/smoke.yaml
name: smoke
matrix:
  scenarios: [shared-1, shared-4, shared-6]
  trainers: [configs/ppo.yaml, configs/sac.yaml, configs/proposed.yaml]
  seeds: [0]
  # One PPO buffer (16384 decisions), so every trainer makes at least one update.
  max_steps: 16384
  factories: 4
  summary_freq: 4096
  demo_episodes: 1
  mask_unsafe_moves: false
eval:
  seeds: 2
  steps: 3000
