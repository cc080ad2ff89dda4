# PPO from scratch on TendonArm-v2: the network outputs the two voltages.
# Budget: 3e6 decisions (1.5e7 control periods). It first beats the paper's controller on
# every selection task after 1.0 min alone on two cores (seed 7, 480 k decisions; then on
# 50 held-out episodes a task 0.75x, 0.80x, 0.15x and 0.54x its cost on moves, the step,
# the sine and the chirp: docs/experiments.md, §30; 2.8 min in §22's version).
algo: ppo
decisions: 3000000        # of the network (action_repeat periods each)
n_envs: 64                # native envs in one kernel call: collection is cheap, the learner is not
normalize: true           # VecNormalize on observations and rewards
eval_freq: 40000
eval_episodes: 64         # model selection: 16 episodes each of the selection_mix's tasks
checkpoint_freq: 400000
checkpoint_minutes: 3
action_repeat: 5          # a decision every 10 ms, held for 5 control periods: 5x fewer samples
                          # and gradient steps per simulated second
# training tasks: v2's moves, the 25° step at a time drawn per episode, the sine, the
# chirp, and v1's random steps (jumps of every size: with them the step is learned)
task_mix: {moves: 3, step: 6, sine: 1, chirp: 1, random_steps: 1}
task_weights: {step: 4}   # a step episode's transient is a small share of the samples
selection_mix: {moves: 1, step: 1, sine: 1, chirp: 1}
selection_score: mean     # the best model: lowest mean of the four ratios to the paper's controller
env_kwargs:               # training and model-selection envs only
  randomize:
    task.step_time: {low: 0.0, high: 0.5, relative: false}   # no timing the step
  reward: {w_slack: 50.0}  # slack 5x dearer in training
cost_reward: true         # train on −cost: no survival constant for the critic to carry
termination_penalty: 500  # (then ending early must not pay)
action_filter:
  cutoff_hz: 20           # the learned controller's last stage, a 20 Hz low-pass
obs_features: error_integral   # the sensed error, its rate and its leaky integral
smoothness: {temporal: 0.4}    # 0.2: 1.72x the paper's controller's action rate on the
                               # sine; 0.6: learned too slowly
hyperparameters:
  learning_rate: lin_3.0e-4
  n_steps: 64             # x 64 envs = 4096 decisions per update
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98             # per decision (10 ms): a 0.35 s half-life
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.0
