# PPO from scratch that tracks its targets: the `ppo` recipe with the 25° step in the
# training mix at a step time drawn per episode (0-0.5 s), model selection on the
# weighted ratio to the paper's controller over the same mix, a falling learning rate,
# and slack charged 5x in training (docs/experiments.md §15, §17, §20). `ppo` holds every
# target short (0.87 of it on random steps), which pays on random steps and costs on the
# step; this recipe comes to rest at 0.90-0.99 of the step's target and 0.80-0.93 of
# random ones.
# Budget: 4e6 timesteps, 10.5-11.6 min per seed (two runs side by side on 2 cores, or one
# beside a CI run; ~5,700-6,300 timesteps/s, evaluations included; §20).
algo: ppo
timesteps: 4000000
n_envs: 16
normalize: true          # VecNormalize on observations and rewards
eval_freq: 100000        # timesteps between evaluations (best model, learning curve)
eval_episodes: 32        # batched in one vector env: ~1 s per evaluation
checkpoint_freq: 200000
checkpoint_minutes: 3
task_mix: {random_steps: 3, chirp: 1, step: 1}
selection_mix: {random_steps: 3, chirp: 1, step: 1}   # best model: lowest weighted
                                                       # ratio to the paper's controller
env_kwargs:              # training and model-selection envs only; the held-out
                         # evaluation scores the registered env (step at 0.1 s, w_slack 10)
  randomize:             # the step time drawn per episode, s: no timing the step; from
                         # 0.05 s the policies cost 1.13x the paper's controller on a step
                         # at 0.05 s, from 0 s 0.86x (§20)
    task.step_time: {low: 0.0, high: 0.5, relative: false}
  reward: {w_slack: 50.0, slack_band: 4.0}   # slack 5x dearer, from 4 N: without it one
                                             # seed of three let a tendon fall below 2 N
                                             # on the sine (§17, §20); with it no seed's
                                             # tension goes below 2 N there
action_filter:
  cutoff_hz: 20
obs_features: error_integral
termination_penalty: 500
smoothness: {temporal: 0.2}   # 1 and 5 as a fine-tune: calm but 1.5-5x the cost (§14)
hyperparameters:
  learning_rate: lin_1.5e-4  # falling linearly to 0: a constant 1e-4 swung the
                             # selection score 0.9-1.5 late in training (§15)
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
