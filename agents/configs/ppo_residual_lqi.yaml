# Residual PPO on the LQI (agents/lqr.py with its Kalman filter on the pot and encoders):
# a correction of ±0.15 of full voltage added to the LQI's voltages, through a 20 Hz
# low-pass on the correction; trained on random steps and chirps (3:1) with a
# training-only L1 action-change shaping (rate_shaping: the env's own Δa² term hardly
# charges the small fast chatter a correction settles into; agents/shaping.py).
# Budget: 3e6 timesteps, ~13 min per seed with two seeds side by side on 2 cores
# (~3,800 timesteps/s each, evaluations included; docs/experiments.md §12).
algo: ppo
timesteps: 3000000
n_envs: 16
normalize: true
eval_freq: 100000
eval_episodes: 32
checkpoint_freq: 200000
checkpoint_minutes: 3
residual: true
residual_scale: 0.15
sensing: lqr
rate_shaping: 2.0
task_mix: {random_steps: 3, chirp: 1}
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
