"""Comparing policies: the comparison over held-out episodes, its tables and plots, the
paper's figures reproduced, and the ``evaluate.py`` command."""
