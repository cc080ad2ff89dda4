#!/usr/bin/env python
"""Integration accuracy of the closed loop against a fine reference.

Runs the 25° step under the colocated baseline with ideal sensors at 1, 2, 4 (default)
substeps and compares with 32 substeps.

    python benchmarks/accuracy.py
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np

import tendon_gym  # noqa: F401
from agents import BaselineController
from agents.rollout import run_episode
from tendon_gym.params import SensorParams


def main() -> int:
    eps = {}
    for ns in (1, 2, 4, 32):
        env = gym.make("TendonArmStep-v1", sim={"substeps": ns}, sensors=SensorParams.ideal())
        eps[ns] = run_episode(env, BaselineController(env), seed=0)
    print("| substeps | h (ms) | max joint-angle error (deg) | max tension error (N) |")
    print("|---|---|---|---|")
    for ns in (1, 2, 4):
        dth = np.degrees(np.max(np.abs(eps[ns].theta - eps[32].theta)))
        dff = np.max(np.abs(eps[ns].tension_flexor - eps[32].tension_flexor))
        print(f"| {ns} | {2.0 / ns:g} | {dth:.4f} | {dff:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
