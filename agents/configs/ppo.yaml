# PPO from scratch on TendonArm-v2: the network outputs the two voltages.
# Budget: 8e6 decisions (4e7 control periods) in rollouts of 256 envs x 64 decisions, each
# trained for 10 epochs in minibatches of 1024 on both cores (update_threads): 6.8
# min a seed alone on two cores (docs/experiments.md, §36). Held out (make results):
# 2.8x the tracking form on moves, 0.83x on the step, 1.7x on the sine, 4.9x on the chirp.
algo: ppo
decisions: 8000000
n_envs: 256               # native envs in one kernel call: collection is cheap, the learner is not
normalize: true           # VecNormalize on observations and rewards
eval_freq: 200000
eval_episodes: 64         # model selection: 16 episodes each of the selection_mix's tasks
update_threads: 2
update_precision: bf16    # the update's hidden layers in bfloat16 (agents/learning/smoothness.py)
checkpoint_freq: 400000
checkpoint_minutes: 3
action_repeat: 5          # a decision every 10 ms, held for 5 control periods: 5x fewer samples
                          # and gradient steps per simulated second (every 4 ms: worse, §34)
# training tasks: v2's moves, the 25° step at a time drawn per episode, the sine, the
# chirp, and v1's random steps (jumps of every size: with them the step is learned)
task_mix: {moves: 3, step: 6, sine: 1, chirp: 1, random_steps: 1}
# per-task reward weights, so that sub-degree errors on the moving references count: with
# {step: 4} alone the held-out moves cost 11x the tracking form's, with these 6.0x (three
# seeds, before the hold charge and the 50 Hz filter); a step weight of 8 instead of 30 put seed 0's step at 1.06x the tracking form (§34)
task_weights: {moves: 100, sine: 10, chirp: 10, step: 30}
selection_mix: {moves: 1, step: 1, sine: 1, chirp: 1}
selection_reference: baseline-tracking-colocated  # the from-scratch target's yardstick
selection_score: worst    # the best model: the lowest of the four ratios' largest
env_kwargs:               # training and model-selection envs; held-out evaluation draws
  randomize:              # the paper's tasks over the same ranges (compare.VARIED)
    task.step_time: {low: 0.0, high: 0.5, relative: false}
    task.step_size: {low: 0.3490658503988659, high: 0.5235987755982988, relative: false}
    task.phase: {low: 0.0, high: 6.283185307179586, relative: false}
    task.amplitude: {low: 0.2617993877991494, high: 0.4363323129985824, relative: false}
  reward: {w_slack: 50.0}  # slack 5x dearer in training
cost_reward: true         # train on −cost: no survival constant for the critic to carry
termination_penalty: 5000 # (then ending early must not pay); at 500 one seed of three
                          # ended 3 of 150 held-out sine episodes at the tension limit (§34)
# training only: once a target has been held 0.3 s, each decision is also charged
# 500 min(e², (3°)²); uncapped, the charge made ending an episode at the tension limit pay
# an untrained policy (every selection episode ended there, §34)
hold_shaping: {weight: 500, after: 0.3, cap: 0.05235987755982988}
action_filter:
  cutoff_hz: 50           # the learned controller's last stage, a 50 Hz low-pass; at 20 Hz
                          # (11° of lag at the chirp's 4 Hz) the chirp cost 1.6x more (§36)
obs_features: error_integral   # the sensed error, its rate and its leaky integral
smoothness: {temporal: 0.4}    # 0.2: 1.72x the paper's controller's action rate on the
                               # sine; 0.6: learned too slowly
hyperparameters:
  learning_rate: lin_3.0e-4
  n_steps: 64             # x 256 envs = 16384 decisions per update
  batch_size: 1024        # 4096: a quarter of the gradient steps, 1.5x the held-out moves cost (§34)
  n_epochs: 10
  gamma: 0.98             # per decision (10 ms): a 0.35 s half-life
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.0    # -2: slower to learn (§34)
