# SAC from scratch on TendonArm-v1 (random steps, 500 Hz), voltages as actions through a
# 20 Hz first-order low-pass (agents/lowpass.py) added to the constant holding command
# (action_offset: hold; without it SAC never found the pretension), 16 native envs
# stepping together, one gradient step per vector step (16 transitions), 10-step returns
# (without them SAC barely learned at 500 Hz: docs/experiments.md), a penalty of 0.2 per
# unit of the deterministic action's step-to-step change in the actor loss (smoothness,
# agents/smoothness.py: the action rate fell from 10x the paper's controller's to 1.2-1.3x)
# and a training-only penalty of 500 on a terminating step (termination_penalty: without
# it the calmer SAC hit the tension limit in 3 of 50 held-out episodes; §14), with the
# sensed tracking error and a leaky integral of it as inputs (obs_features, as PPO's: on
# seeds 0 and 1 random steps 0.960x / 0.964x of the paper's controller's cost against
# 0.977x / 1.015x without them; fewer slack steps too, by a count of §16 that the
# slack-recording bug of §20 distorted; shipped: 0.9 slack steps per episode).
# Budget: 1.2e6 timesteps, 26.5-27.4 min per seed with two runs side by side on 2 cores
# (~730-760 timesteps/s each; the gradient steps dominate; §16).
algo: sac
timesteps: 1200000
n_envs: 16
normalize: true
eval_freq: 100000
eval_episodes: 32
checkpoint_freq: 200000
checkpoint_minutes: 3
action_filter:
  cutoff_hz: 20
action_offset: hold
smoothness: {temporal: 0.2}
termination_penalty: 500
obs_features: error_integral
hyperparameters:
  learning_rate: 3.0e-4
  buffer_size: 1000000
  learning_starts: 20000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  n_steps: 10            # n-step returns (20 ms)
  policy_kwargs:
    net_arch: [256, 256]
