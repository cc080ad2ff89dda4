#!/usr/bin/env python
"""Compare policies against the paper's controller: ``python evaluate.py --help`` (also
installed as the ``tendon-gym-evaluate`` command; the code is
:mod:`tendon_gym.agents.evaluation.cli`)."""

import sys

from tendon_gym.agents.evaluation.cli import main

if __name__ == "__main__":
    sys.exit(main())
