# PPO from scratch on TendonArm-v1 (2000-step episodes at 500 Hz), voltages as actions
# through a 20 Hz first-order low-pass (agents/lowpass.py), trained on random steps and
# chirps (3:1; without the chirps it cannot follow a sine: docs/experiments.md), with the
# sensed tracking error and a leaky integral of it as inputs (obs_features), lr 1e-4 with
# log-std -1, a training-only penalty of 500 on a terminating step (termination_penalty,
# agents/shaping.py), and a penalty of 0.2 per unit of the mean action's step-to-step
# change in PPO's loss (smoothness, agents/smoothness.py).
# Without the smoothness term the voltages moved 3-5x as fast as the paper's controller's
# and seeds needed 5-6e6 steps; without the integral the policies held a step with a 3 Hz
# limit cycle or a 4 deg offset (docs/experiments.md §13-14).
# Budget: 4e6 timesteps, ~12 min per seed with two seeds side by side on 2 cores
# (~5,500 timesteps/s each, evaluations included).
algo: ppo
timesteps: 4000000
n_envs: 16
normalize: true          # VecNormalize on observations and rewards
eval_freq: 100000        # timesteps between evaluations (best model, learning curve)
eval_episodes: 32        # batched in one vector env: ~1 s per evaluation
checkpoint_freq: 200000
checkpoint_minutes: 3
task_mix: {random_steps: 3, chirp: 1}
action_filter:
  cutoff_hz: 20
obs_features: error_integral
termination_penalty: 500
smoothness: {temporal: 0.2}   # 1 and 5 as a fine-tune: calm but 1.5-5x the cost (§14)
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
