# Fault tolerance on the shared floor, shared-6, measured (the paper only claims it): a
# trained proposed model and the demonstrator, each with no fault, one of six lifters
# failing at minute 1, two failing, and one failing at minute 1 and repaired at minute 3.
# On the shared floor a failed lifter's cell, and its stock, pass to its neighbours. The matrix trains the
# proposed model first (about 13 minutes on a 2-core CPU); to use a policy trained
# elsewhere, drop the matrix and name it as `run:<run directory>` under `policies`.
#   lifters experiment --spec configs/experiments/faults.yaml
name: faults
matrix:
  scenarios: [shared-6]
  trainers: [configs/proposed.yaml]
  seeds: [0]
  max_steps: 1.5e6
  factories: 64
eval:
  seeds: 5
  steps: 3000
faults:
  scenario: shared-6
  policies: [proposed, demonstrator]
  variants:
    - name: no fault
    - name: 1 of 6 fails at minute 1
      faults: [{lifter: 2, step: 600}]
    - name: 2 of 6 fail at minute 1
      faults: [{lifter: 2, step: 600}, {lifter: 4, step: 600}]
    - name: 1 of 6 fails at minute 1, repaired at minute 3
      faults: [{lifter: 2, step: 600, repair_after: 1200}]
