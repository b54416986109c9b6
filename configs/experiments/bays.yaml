# The paper's matrix on separate work bays (paper-1/4/6: one bay per lifter, so the
# partitions never shorten a trip), as it was run before the shared floor: per-step
# collision penalties and no action masks. Its committed report is
# docs/experiments/bays/report.md. configs/experiments/paper.yaml is the paper's matrix on
# the shared floor.
#   lifters experiment --spec configs/experiments/bays.yaml
name: bays
matrix:
  scenarios: [configs/scenarios/paper-1-per-step.toml, configs/scenarios/paper-4-per-step.toml, configs/scenarios/paper-6-per-step.toml]
  trainers: [configs/ppo.yaml, configs/sac.yaml, configs/proposed.yaml]
  seeds: [0, 1, 2]
  max_steps: 1.5e6
  factories: 64
  demo_episodes: 8
  mask_unsafe_moves: false
eval:
  seeds: 5
  steps: 3000
