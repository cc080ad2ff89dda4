# SAC from scratch on TendonArm-v1 (random steps, 500 Hz), voltages as actions through a
# 20 Hz first-order low-pass (agents/lowpass.py) added to the constant holding command
# (action_offset: hold; without it SAC never found the pretension), 16 native envs
# stepping together, one gradient step per vector step (16 transitions), 10-step returns
# (without them SAC barely learned at 500 Hz: docs/experiments.md).
# Budget: 1.2e6 timesteps, ~20 min per seed with two runs side by side on 2 cores
# (~1,000 timesteps/s; the gradient steps dominate).
algo: sac
timesteps: 1200000
n_envs: 16
normalize: true
eval_freq: 100000
eval_episodes: 32
checkpoint_freq: 200000
checkpoint_minutes: 3
action_filter:
  cutoff_hz: 20
action_offset: hold
hyperparameters:
  learning_rate: 3.0e-4
  buffer_size: 1000000
  learning_starts: 20000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  n_steps: 10            # n-step returns (20 ms)
  policy_kwargs:
    net_arch: [256, 256]
