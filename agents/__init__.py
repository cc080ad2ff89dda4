"""Agents for tendon-gym: the paper's analytic controller and SB3 helpers."""

from agents.baseline import BaselineController, BaselineGains

__all__ = ["BaselineController", "BaselineGains"]
