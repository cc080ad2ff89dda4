"""Learning policies: the recipes and their validation, the training envs and wrappers
(residual, action repeat, low-pass, features, shaping), model building, model selection
and checkpoints, resume, the Optuna search, loading trained runs and shipping them."""
