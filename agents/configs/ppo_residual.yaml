# Residual PPO on the paper's controller in tracking form: a correction of ±30 N
# (0.3 × the 100 N safe tension) to its two tension set-points, which its tension loops
# carry out (a correction of its voltages is undone by their integrators:
# docs/experiments.md, §21). The base already tracks moving references within a few
# percent of the paper's form's cost; the correction is what it cannot do: the step's
# transient, the loops' lag, the tendon and friction the linear design leaves out.
# Budget: 4e6 decisions (2e7 control periods) in rollouts of 256 envs x 64 decisions,
# each trained for 10 epochs in minibatches of 4096 on both cores (update_threads); a
# run alone on two cores takes about 4.5 min (docs/experiments.md, §29).
algo: ppo
decisions: 4000000
n_envs: 256
normalize: true
eval_freq: 100000
eval_episodes: 64
update_threads: 2
update_precision: null    # float32: in bfloat16 the update is 1.5x faster and moves costs
                          # 5 % more held out, also with 1.4x the decisions (§36)
checkpoint_freq: 400000
checkpoint_minutes: 3
residual: true
residual_at: tension
residual_scale: 0.3
sensing: tracking-colocated   # the base: the tracking form, colocated sensing
action_repeat: 5
task_mix: {moves: 3, step: 6, sine: 1, chirp: 1, random_steps: 1}
# per-task reward weights: a moves episode of the tracking form costs ~1/12 of a step
# episode; without these the residual spent its correction on the step and made moves
# 5-18x worse than its base (docs/experiments.md, §23)
task_weights: {moves: 100, sine: 10, chirp: 10, step: 8}
selection_mix: {moves: 1, step: 1, sine: 1, chirp: 1}
selection_reference: strongest  # the best model beats, on each selection task, the
selection_score: worst          # strongest controller with its information by the most
selection_hold_gain: 0.975      # among the models resting within 2.5 % of held targets
# the rest error of held targets charged 10x the env's w_track after 0.3 s of a hold:
# without it the correction rested 3-5 % short of the step (hold gain 0.951-0.981 a seed
# at 1 s), and the longer it trained the shorter (0.995 at 0.1 M decisions, 0.945 at
# 2.8 M on the selection episodes); with it 0.98 and moves 0.37x instead of 0.55x (§33)
hold_shaping: {weight: 500, after: 0.3, cap: null}
env_kwargs:               # training and model-selection envs; held-out evaluation draws
  randomize:              # the paper's tasks over the same ranges (compare.VARIED)
    task.step_time: {low: 0.0, high: 0.5, relative: false}
    task.step_size: {low: 0.3490658503988659, high: 0.5235987755982988, relative: false}
    task.phase: {low: 0.0, high: 6.283185307179586, relative: false}
    task.amplitude: {low: 0.2617993877991494, high: 0.4363323129985824, relative: false}
cost_reward: true         # with the survival reward the first 5 min left every task near 1x
termination_penalty: 500
action_filter:
  cutoff_hz: 20
obs_features: error_integral
smoothness: {temporal: 0.2}    # 0.5: learned more slowly
hyperparameters:
  learning_rate: lin_6.0e-4  # 3e-4: as good in the end, half as fast to beat the controllers
  n_steps: 64
  batch_size: 4096
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]    # 32 x 32: 1.6x the decisions/s, worse on moves (docs/experiments.md §30)
    log_std_init: -2.0    # -1: the correction's exploration noise (11 N) swamped moves
