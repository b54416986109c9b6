# The paper's evaluation (Figs 3–10) on the shared floor: {shared-1, shared-4, shared-6} ×
# {PPO, SAC, the proposed model} × 3 training seeds, 1.5 M decisions each (the paper's
# budget), on Table 2's rewards with collisions charged per contact, every policy tested
# on 5 seeds for the first five minutes. No trainer masks actions: the paper has no masks
# (configs/experiments/masked.yaml is the masked row). Hours on a 2-core CPU; --resume
# continues an interrupted run (docs/experiments.md).
#   lifters experiment --spec configs/experiments/paper.yaml
name: paper
matrix:
  scenarios: [shared-1, shared-4, shared-6]
  trainers: [configs/ppo.yaml, configs/sac.yaml, configs/proposed.yaml]
  seeds: [0, 1, 2]
  max_steps: 1.5e6
  # As the measurements of docs/learning.md: 64 factories stepped together.
  factories: 64
  demo_episodes: 8
  mask_unsafe_moves: false
eval:
  seeds: 5
  steps: 3000
