# The ablation the paper lacks: shared-6 with the partitions on (only a brick's owner, its
# nearest lifter, may pick it; a lifter observes its cell's neighbours) and off (anyone
# may pick any brick; a lifter observes its nearest lifters), for the demonstrator and the
# proposed model, 3 training seeds.
#   lifters experiment --spec configs/experiments/partitions.yaml
name: partitions
matrix:
  scenarios: [shared-6, configs/scenarios/shared-6-no-partitions.toml]
  trainers: [configs/proposed.yaml]
  seeds: [0, 1, 2]
  max_steps: 1.5e6
  factories: 64
  demo_episodes: 8
eval:
  seeds: 5
  steps: 3000
