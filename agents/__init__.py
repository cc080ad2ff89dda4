"""Agents for tendon-gym: the paper's analytic controller and SB3 helpers.

``load_policy(path_or_name, env)`` is the one call that loads a trained run (its model,
observation normalisation, action low-pass, and the baseline under a residual model) as
a policy with an SB3-style ``predict``; names give the baselines
(``baseline-colocated``, ``baseline-noncolocated``), the model-based ``lqr`` /
``lqr-true`` (:mod:`tendon_gym.agents.controllers.lqr`) and the privileged sampling MPC (the bound)
``mpc`` (:mod:`tendon_gym.agents.controllers.mpc`), and the ``zero`` / ``random``
policies.
"""

from tendon_gym.agents.controllers.baseline import BaselineController, BaselineGains
from tendon_gym.agents.controllers.lqr import LQRController, LQRSettings
from tendon_gym.agents.controllers.mpc import MPCPolicy, MPCSettings
from tendon_gym.agents.learning.policies import load_policy

__all__ = ["BaselineController", "BaselineGains", "LQRController", "LQRSettings",
           "MPCPolicy", "MPCSettings", "load_policy"]
