# The paper's proposed model: PPO + extrinsic + GAIL + BC + LSTM (Table 3). Record the
# demonstrations first:
#   lifters record-demos --scenario paper-6 --episodes 8 --seed 0 --out demos/paper-6.demo
# demo_path is relative to the working directory, as in ML-Agents. Where a value differs
# from ML-Agents' default or from the paper, the reason is beside it; the measurements are
# in docs/learning.md.
behaviors:
  Lifter:
    trainer_type: ppo
    hyperparameters:
      batch_size: 1024
      buffer_size: 16384
      learning_rate: 3.0e-4
      beta: 5.0e-3
      epsilon: 0.2
      lambd: 0.95
      num_epoch: 3
      learning_rate_schedule: linear
    network_settings:
      # Positions and distances are observed in units of 200 m, so a 30 cm move changes an
      # input by 0.0015 (measured effect: docs/learning.md).
      normalize: true
      # Not in ML-Agents' file (there the environment's agent code masks actions): the
      # moves that would run into a wall, rack, truck, machine or human during the decision
      # get probability 0 (docs/observations.md). On paper-6 it took collisions per 5
      # minutes from 215 to 7 at the same bricks (docs/learning.md).
      mask_unsafe_moves: true
      hidden_units: 128
      num_layers: 2
      memory:
        memory_size: 128
        sequence_length: 64
    reward_signals:
      extrinsic:
        gamma: 0.99
        strength: 1.0
      gail:
        gamma: 0.99
        strength: 0.01
        demo_path: demos/paper-6.demo
        use_actions: true
    behavioral_cloning:
      demo_path: demos/paper-6.demo
      strength: 0.5
      # Constant BC (0). ML-Agents' Pyramids example anneals over 150 000 steps, which is
      # 9 updates here: BC was gone before the policy could deliver, and PPO alone keeps
      # to picking and holding.
      steps: 0
      # ML-Agents' default (0) replays every demo sample each update: 240 k for 8 paper-6
      # episodes. Table 3 does not say; one PPO buffer's worth keeps BC's cost per update
      # at PPO's own.
      samples_per_update: 16384
      # DAgger, not in ML-Agents or the paper: the demonstrator labels the states the
      # learner visits, so BC also sees how to get back on its path after a mistake. 1000
      # rounds covers every update of a 1.5 M-decision run (92 updates); on paper-1 after
      # 300 k decisions it cut collisions per 5 minutes from 173 to 116 at the same bricks.
      dagger_rounds: 1000
    max_steps: 1.5e6
    time_horizon: 64
    summary_freq: 50000
    checkpoint_interval: 500000
