#!/usr/bin/env python
"""Train PPO or SAC on a TendonArm env: ``python train.py --help`` (also installed as the
``tendon-gym-train`` command; the code is :mod:`tendon_gym.agents.learning.cli`)."""

import sys

from tendon_gym.agents.learning.cli import main

if __name__ == "__main__":
    sys.exit(main())
