# The paper's matrix restricted to paper-1 and one training seed (the full matrix,
# configs/experiments/paper.yaml, takes about 5 hours on 2 cores).
name: paper-1
matrix:
  scenarios: [paper-1]
  trainers: [configs/ppo.yaml, configs/sac.yaml, configs/proposed.yaml]
  seeds: [0]
  max_steps: 1.5e6
  factories: 64
  demo_episodes: 8
eval:
  seeds: 5
  steps: 3000
