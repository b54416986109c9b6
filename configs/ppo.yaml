# PPO, the paper's Table 3 (ML-Agents layout; see docs/learning.md).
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
      normalize: false
      hidden_units: 128
      num_layers: 2
    reward_signals:
      extrinsic:
        gamma: 0.99
        strength: 1.0
    max_steps: 1.5e6
    time_horizon: 64
    summary_freq: 50000
    checkpoint_interval: 500000
