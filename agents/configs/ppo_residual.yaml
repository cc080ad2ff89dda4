# Residual PPO: a correction (x residual_scale of full voltage) added to the paper's
# controller's voltages, through a 20 Hz low-pass on the correction.
# Budget: see docs/experiments.md for the measured timesteps/s and wall time.
algo: ppo
timesteps: 2000000
n_envs: 16
normalize: true
eval_freq: 100000
eval_episodes: 32
checkpoint_freq: 200000
checkpoint_minutes: 3
residual: true
residual_scale: 0.3
sensing: colocated
action_filter:
  cutoff_hz: 20
hyperparameters:
  learning_rate: 3.0e-4
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.0
