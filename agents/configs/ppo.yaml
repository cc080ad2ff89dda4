# PPO from scratch on TendonArm-v1 (2000-step episodes at 500 Hz), voltages as actions
# through a 20 Hz first-order low-pass (agents/lowpass.py), trained on random steps and
# chirps (3:1; without the chirps it cannot follow a sine: docs/experiments.md).
# Budget: 5e6 timesteps, ~10 min per seed with two seeds side by side on 2 cores
# (~8,000 timesteps/s each, evaluations included).
algo: ppo
timesteps: 5000000
n_envs: 16
normalize: true          # VecNormalize on observations and rewards
eval_freq: 100000        # timesteps between evaluations (best model, learning curve)
eval_episodes: 32        # batched in one vector env: ~1 s per evaluation
checkpoint_freq: 200000
checkpoint_minutes: 3
task_mix: {random_steps: 3, chirp: 1}
action_filter:
  cutoff_hz: 20
hyperparameters:
  learning_rate: 3.0e-4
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
    log_std_init: -1.5   # -1 learned faster on seed 0 but collapsed into the tension
                         # limit on seeds 1 and 2 (docs/experiments.md)
