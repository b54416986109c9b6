# Discrete SAC (configs/sac.yaml) on the Table 2 rewards plus the progress signal of
# configs/ppo-shaping.yaml (not in the paper or ML-Agents; docs/learning.md). SAC gives the
# signal its own pair of Q streams.
behaviors:
  Lifter:
    trainer_type: sac
    hyperparameters:
      # ML-Agents: 128; Table 3: 1024 (PPO's). With steps_per_update 16, a batch of 256
      # replays every transition 16 times on average, and an update costs a quarter of
      # Table 3's.
      batch_size: 256
      # ML-Agents: 50 000; Table 3: 16 384. paper-6 with 64 factories makes 384 decisions
      # per step, so 50 000 transitions are 130 decisions of every factory, a fifth of one
      # episode. A million (f16, about 300 MB) hold four episodes of every factory.
      buffer_size: 1000000
      learning_rate: 3.0e-4
      learning_rate_schedule: constant
      buffer_init_steps: 0
      tau: 0.005
      # ML-Agents: 1, an update per decision: 384 updates of 128 per simulator decision on
      # paper-6 × 64, 16 times the updates of this setting and 8 times its replayed
      # samples; 16 keeps SAC within the speed budget (≥ 2 k decisions/s on 2 cores).
      steps_per_update: 16.0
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
      # As configs/ppo-shaping.yaml: F = 0.99·Φ(s′) − Φ(s), Φ = −10 × the observed goal
      # distance, none on a pick or a delivery; its Q streams discount with γ = 0.
      shaping:
        strength: 10.0
        gamma: 0.0
    max_steps: 1.5e6
    time_horizon: 64
    summary_freq: 50000
    checkpoint_interval: 500000
