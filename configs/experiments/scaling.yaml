# Scaling with the lifter count on the shared floor: shared-N for N in {6, 16, 32, 64}.
# Bricks per lifter for the demonstrator and for the proposed model trained on shared-6 and
# transferred (its observations do not depend on N), the simulator's speed under random moves and the
# trainer's end-to-end speed at each N. The matrix trains the proposed model first (about
# 13 minutes on a 2-core CPU).
#   lifters experiment --spec configs/experiments/scaling.yaml
name: scaling
matrix:
  scenarios: [shared-6]
  trainers: [configs/proposed.yaml]
  seeds: [0]
  max_steps: 1.5e6
  factories: 64
eval:
  seeds: 5
  steps: 3000
scaling:
  family: shared
  trained_on: shared-6
  lifters: [6, 16, 32, 64]
  policies: [demonstrator, proposed]
  factories: 16
  timed_decisions: 200
  trainer: configs/proposed.yaml
  train_decisions: 16384
