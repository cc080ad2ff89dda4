# SAC defaults for TendonArm-v0.
# Budget: ~90 timesteps/s on 2 CPU cores (one gradient step per env step, 256x256
# nets): the default 1e5 timesteps take ~20 min.
algo: sac
timesteps: 100000
n_envs: 1
normalize: true
eval_freq: 25000
eval_episodes: 2
checkpoint_freq: 50000
hyperparameters:
  learning_rate: 3.0e-4
  buffer_size: 100000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  policy_kwargs:
    net_arch: [256, 256]
