# SAC from scratch on TendonArm-v1 (random steps, 500 Hz), voltages as actions through a
# 20 Hz first-order low-pass (agents/lowpass.py), 16 native envs stepping together:
# one gradient step per vector step (16 transitions).
# Budget: see docs/experiments.md for the measured timesteps/s and wall time.
algo: sac
timesteps: 3000000
n_envs: 16
normalize: true
eval_freq: 100000
eval_episodes: 32
checkpoint_freq: 200000
checkpoint_minutes: 3
action_filter:
  cutoff_hz: 20
hyperparameters:
  learning_rate: 3.0e-4
  buffer_size: 1000000
  learning_starts: 20000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  policy_kwargs:
    net_arch: [256, 256]
