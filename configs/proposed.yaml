# The paper's proposed model: PPO + extrinsic + GAIL + BC + LSTM (Table 3). Record the
# demonstrations first:
#   lifters record-demos --scenario paper-6 --episodes 8 --seed 0 --out demos/paper-6.demo
# demo_path is relative to the working directory, as in ML-Agents.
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
      steps: 150000
      # ML-Agents' default (0) replays every demo sample each update: 240 k for 8 paper-6
      # episodes. Table 3 does not say; one PPO buffer's worth keeps BC's cost per update
      # at PPO's own.
      samples_per_update: 16384
    max_steps: 5.0e6
    time_horizon: 64
    summary_freq: 50000
    checkpoint_interval: 500000
