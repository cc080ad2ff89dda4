# Residual PPO: a correction (x residual_scale of full voltage) added to the paper's
# controller's voltages, through a 20 Hz low-pass on the correction; trained on random
# steps and chirps (3:1; the chirps are what teaches it the sine: docs/experiments.md).
# gamma 0.995 (a 0.4 s horizon): with 0.99 one seed of three held the 25° step at 0.75 of
# its target (1.62x the paper's controller's cost; docs/experiments.md §18).
# residual_scale 0.4 (±4 V): at 0.3 the sine's cost stayed at 0.84x the paper's
# controller's (authority is what limits it); at 0.5 one seed held the step at 0.72 of its
# target (docs/experiments.md §19).
# Budget: 3e6 timesteps, 9.9 min per seed with two seeds side by side on 2 cores
# (~5,100 timesteps/s each, evaluations included; docs/experiments.md §19).
algo: ppo
timesteps: 3000000
n_envs: 16
normalize: true
eval_freq: 100000
eval_episodes: 32
checkpoint_freq: 200000
checkpoint_minutes: 3
residual: true
residual_scale: 0.4
sensing: colocated
task_mix: {random_steps: 3, chirp: 1}
action_filter:
  cutoff_hz: 20
hyperparameters:
  learning_rate: 3.0e-4
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.0
