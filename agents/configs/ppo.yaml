# PPO from scratch on TendonArm-v1 (2000-step episodes at 500 Hz), voltages as actions
# through a 20 Hz first-order low-pass (agents/lowpass.py), trained on random steps and
# chirps (3:1; without the chirps it cannot follow a sine: docs/experiments.md), with the
# sensed tracking error as an input (obs_features), lr 1e-4 with log-std -1, and a
# training-only penalty of 500 on a terminating step (termination_penalty,
# agents/shaping.py). Together all three seeds learned; each of the old recipe (lr 3e-4,
# log-std -1.5), the error input alone and lr 1e-4 / log-std -1 alone left at least one
# seed of three unlearned or collapsed into the joint limit (docs/experiments.md §11, §13).
# Budget: 6e6 timesteps, ~14-15 min per seed with two seeds side by side on 2 cores
# (~7,000 timesteps/s each, evaluations included).
algo: ppo
timesteps: 6000000
n_envs: 16
normalize: true          # VecNormalize on observations and rewards
eval_freq: 100000        # timesteps between evaluations (best model, learning curve)
eval_episodes: 32        # batched in one vector env: ~1 s per evaluation
checkpoint_freq: 200000
checkpoint_minutes: 3
task_mix: {random_steps: 3, chirp: 1}
action_filter:
  cutoff_hz: 20
obs_features: error
termination_penalty: 500
hyperparameters:
  learning_rate: 1.0e-4  # 3e-4 with log-std -1.5 (the old recipe) learned on 2 seeds of 3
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
    log_std_init: -1.0   # with lr 1e-4 and without the error input this pair collapsed
                         # into the joint limit on seed 1 (docs/experiments.md §11)
