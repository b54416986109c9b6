# PPO on the Table 2 rewards plus a dense progress signal (not in the paper or ML-Agents;
# docs/learning.md). Plain PPO learns to pick a brick and hold it; with this it delivers.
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
      # As configs/proposed.yaml (the measured runs used it).
      normalize: true
      hidden_units: 128
      num_layers: 2
    reward_signals:
      extrinsic:
        gamma: 0.99
        strength: 1.0
      # F = 0.99·Φ(s′) − Φ(s), Φ = −10 × the observed goal distance, none on a pick or a
      # delivery. Its own value head discounts with γ = 0 (the default, written out): with
      # the extrinsic γ, a learned critic learns V = −Φ and the advantages it gives cancel
      # (measured: 0 bricks); with γ = 0 each decision's advantage is its own progress.
      shaping:
        strength: 10.0
        gamma: 0.0
    max_steps: 1.5e6
    time_horizon: 64
    summary_freq: 50000
    checkpoint_interval: 500000
