# SAC from scratch on TendonArm-v2: the network outputs the two voltages, about the
# holding command (action_offset), from the env's own observation and the error features.
# 64 native envs per vector step and 2 gradient steps per vector step: with 16 envs and
# one step SAC made 400 decisions/s and did not learn in 5 min; lr 1e-3 and an entropy
# coefficient starting at 0.02 took it below the paper's controller in a minute
# (docs/experiments.md, §21). The residual form, sac_residual, is this learner on
# ppo_residual's base and tasks.
# Budget: 1.5e6 decisions (about 15 min a seed beside another training on two cores).
# Trained on the survival reward: on the cost reward (as the PPO recipes) it drives one
# tendon to the tension limit at once (an episode ends within 0.06 s) from the first
# evaluation on, also with termination_penalty 20000 (docs/experiments.md, §31). It learns
# slowly and stays above the paper's controller on moves and the step (docs/results.md).
algo: sac
decisions: 1500000
n_envs: 64
normalize: true
eval_freq: 40000
eval_episodes: 64
checkpoint_freq: 100000
checkpoint_minutes: 3
residual: false
action_repeat: 5
task_mix: {moves: 3, step: 6, sine: 1, chirp: 1, random_steps: 1}
task_weights: {step: 4}
selection_mix: {moves: 1, step: 1, sine: 1, chirp: 1}
selection_score: mean
env_kwargs:
  randomize:
    task.step_time: {low: 0.0, high: 0.5, relative: false}
  reward: {w_slack: 50.0}  # slack 5x dearer in training (as ppo's)
cost_reward: false        # the cost reward drove a tendon to its limit from the first evaluation on (§31)
termination_penalty: 500
action_filter:
  cutoff_hz: 20
action_offset: hold       # (no effect on a residual)
obs_features: error_integral
smoothness: {temporal: 0.2}
hyperparameters:
  learning_rate: 1.0e-3
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 512
  tau: 0.005
  gamma: 0.98
  train_freq: 1
  gradient_steps: 2
  n_steps: 8              # 8-decision (80 ms) returns
  ent_coef: auto_0.02
  policy_kwargs:
    net_arch: [128, 128]
