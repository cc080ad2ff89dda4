# Residual PPO: a correction of ±30 N (0.3 × the 100 N safe tension) to the paper's
# controller's two tension set-points, which its tension loops carry out (a correction
# of its voltages is undone by their integrators: docs/experiments.md, §21).
# Budget: 3e6 decisions. It first beats the paper's controller on every selection task
# after 0.4 min alone on two cores (0.1-0.6 min side by side); the shipped seeds' best
# models came at 5.9-9.6 min (docs/experiments.md, §22).
algo: ppo
decisions: 3000000
n_envs: 64
normalize: true
eval_freq: 40000
eval_episodes: 64
checkpoint_freq: 400000
checkpoint_minutes: 3
residual: true
residual_at: tension
residual_scale: 0.3
sensing: colocated        # the base: the paper's controller, colocated sensing
action_repeat: 5
task_mix: {moves: 3, step: 6, sine: 1, chirp: 1, random_steps: 1}
task_weights: {step: 4}   # without it the step stayed at 0.8-1.0x while moves improved
selection_mix: {moves: 1, step: 1, sine: 1, chirp: 1}
selection_score: mean
env_kwargs:
  randomize:
    task.step_time: {low: 0.0, high: 0.5, relative: false}
cost_reward: true         # with the survival reward the first 5 min left every task near 1x
termination_penalty: 500
action_filter:
  cutoff_hz: 20
obs_features: error_integral
smoothness: {temporal: 0.2}    # 0.5: learned more slowly
hyperparameters:
  learning_rate: lin_3.0e-4
  n_steps: 64
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.0
