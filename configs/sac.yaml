# Discrete SAC with the paper's Table 3 values where they apply (batch, buffer, learning
# rate, network, γ) and ML-Agents' SAC defaults for the rest.
behaviors:
  Lifter:
    trainer_type: sac
    hyperparameters:
      batch_size: 1024
      buffer_size: 16384
      learning_rate: 3.0e-4
      learning_rate_schedule: constant
      buffer_init_steps: 0
      tau: 0.005
      steps_per_update: 10.0
      init_entcoef: 1.0
      save_replay_buffer: false
    network_settings:
      normalize: false
      hidden_units: 128
      num_layers: 2
    reward_signals:
      extrinsic:
        gamma: 0.99
        strength: 1.0
    max_steps: 5.0e6
    time_horizon: 64
    summary_freq: 50000
    checkpoint_interval: 500000
