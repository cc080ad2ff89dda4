# PPO defaults for TendonArm-v0 (random steps, 2000-step episodes at 500 Hz).
# Budget: the default 2e6 timesteps take ~6 min on 2 CPU cores with 16 native envs
# (~5,800 timesteps/s incl. evaluations); by then it beats the paper's controller.
algo: ppo
timesteps: 2000000
n_envs: 16
normalize: true          # VecNormalize on observations and rewards
eval_freq: 50000         # timesteps between evaluations (best model, learning curve)
eval_episodes: 2
checkpoint_freq: 100000
hyperparameters:
  learning_rate: 1.0e-3   # 3e-4 learns ~2x slower on the step task
  n_steps: 512           # x 16 envs = 8192 samples per update
  batch_size: 512
  n_epochs: 10
  gamma: 0.99            # ~100 steps = 0.2 s horizon: the scale of a joint transient
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -2.0    # std 0.14 of full voltage: -1 flails into the joint limit
