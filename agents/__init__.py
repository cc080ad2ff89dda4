"""Agents for tendon-gym: the paper's analytic controller and SB3 helpers.

``load_policy(path_or_name, env)`` is the one call that loads a trained run (its model,
observation normalisation, action low-pass, and the baseline under a residual model) as a
policy with an SB3-style ``predict``; names give the baselines (``baseline-colocated``,
``baseline-noncolocated``) and the ``zero`` / ``random`` policies.
"""

from agents.baseline import BaselineController, BaselineGains
from agents.policies import load_policy

__all__ = ["BaselineController", "BaselineGains", "load_policy"]
