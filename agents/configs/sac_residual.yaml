# Residual SAC on the paper's controller in tracking form: ppo_residual's base (colocated
# sensing), tasks, weights and model selection, learned off-policy with the sac recipe's
# learner (64 native envs a vector step, 2 gradient steps of 512 each). A correction of
# ±10 N to the two tension set-points at lr 3e-4: ppo_residual's ±30 N at sac's 1e-3
# stayed above the strongest controller on moves, sine and chirp (1.47x, 1.10x, 1.39x at
# its best of 1.5 M decisions; ±10 N at 3e-4 on another seed: 1.15x, 0.90x, 0.74x at
# 0.6 M: docs/experiments.md, §31).
algo: sac
decisions: 1500000
residual: true
residual_at: tension
residual_scale: 0.1
sensing: tracking-colocated   # the base: the tracking form, colocated sensing
# twice ppo_residual's share of moves envs: with 3 in 12 two of five seeds lost to the LQR
# on held-out moves, through rare large moves (§32); 2 sine and 2 chirp envs in 17: with 1
# each in 15 a seed's chirp stayed at 1.0x the strongest controller from 0.3 M decisions
# on, and the selection kept a model of 0.3 M that lost on moves (1.03x; §33)
task_mix: {moves: 6, step: 6, sine: 2, chirp: 2, random_steps: 1}
task_weights: {moves: 100, sine: 10, chirp: 10, step: 8}   # as ppo_residual's (§23)
# 128 selection episodes, 4 in 7 of them moves (73): with 64 (16 moves) two of five seeds
# were chosen at a lucky evaluation and lost on held-out moves (1.40x, 1.75x: §31)
eval_episodes: 128
selection_mix: {moves: 4, step: 1, sine: 1, chirp: 1}
selection_reference: strongest
selection_score: worst
cost_reward: true         # as ppo_residual (sac from scratch trains on the survival reward)
termination_penalty: 500
env_kwargs:
  randomize:
    task.step_time: {low: 0.0, high: 0.5, relative: false}
    task.step_size: {low: 0.3490658503988659, high: 0.5235987755982988, relative: false}
    task.phase: {low: 0.0, high: 6.283185307179586, relative: false}
    task.amplitude: {low: 0.2617993877991494, high: 0.4363323129985824, relative: false}
hyperparameters:
  learning_rate: lin_5.0e-4   # falling to 0: a constant 3e-4 left the moves ratio swinging 0.7-3x between evaluations late in the run (§31)
