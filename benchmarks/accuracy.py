#!/usr/bin/env python
"""Integration accuracy of the closed loop against a fine reference.

Runs the 25° step and the 2 Hz sine under the colocated baseline with ideal sensors at
1, 2, 4 (default), 8 and 32 substeps and compares with 256 substeps. With the motors'
Coulomb friction on, the error is first order in the substep h: the stick/slip decision
is taken from the torque at each substep's start, so a breakaway can come up to one
substep late (halving h halves the error); without friction it falls as h⁴ (RK4).

    python benchmarks/accuracy.py
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
from tendon_gym.agents import BaselineController
from tendon_gym.agents.common.rollout import run_episode

import tendon_gym  # noqa: F401
from tendon_gym.core.params import SensorParams

SUBSTEPS = (1, 2, 4, 8, 32)
REFERENCE = 256


def main() -> int:
    print("| task | friction | substeps | h (ms) | max joint-angle error (rad) | max tension "
          "error (N) |")
    print("|---|---|---|---|---|---|")
    for env_id in ("TendonArmStep-v2", "TendonArmSine-v2"):
        for coulomb in (0.1, 0.0):
            eps = {}
            for ns in (*SUBSTEPS, REFERENCE):
                env = gym.make(env_id, sim={"substeps": ns}, sensors=SensorParams.ideal(),
                               motor={"coulomb": coulomb})
                eps[ns] = run_episode(env, BaselineController(env), seed=0)
            ref = eps[REFERENCE]
            for ns in SUBSTEPS:
                dth = np.max(np.abs(eps[ns].theta - ref.theta))
                dff = np.max(np.abs(eps[ns].tension_flexor - ref.tension_flexor))
                print(f"| {env_id} | {'on' if coulomb else 'off'} | {ns} | {2.0 / ns:g} "
                      f"| {dth:.2e} | {dff:.2e} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
