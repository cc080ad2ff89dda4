"""System identification: fit the plant's constants to a lab's recorded logs.

The workflow (docs/sysid.md): :func:`~tendon_gym.sysid.excite.excitation` writes a safe,
informative experiment to run on the rig; the rig's log, in the format of
:mod:`tendon_gym.sysid.log`, is read by :func:`read_log` (or any rollout of the env is
recorded in that format by :func:`record`); :func:`~tendon_gym.sysid.fit.fit` replays the
logged commands in a batched vector env from the logged states and adjusts the chosen
constants until the simulated sensors match the measured ones, and reports values,
uncertainties, identifiability and validation errors; its overrides make an env of the
fitted plant (``gym.make("TendonArm-v2", **result.overrides)``) and its ranges a
``randomize=`` to train on what was measured.
"""

from tendon_gym.sysid.fit import FitResult, FitSettings, fit, identifiability
from tendon_gym.sysid.log import LOG_COLUMNS, Log, read_log, record, write_log

__all__ = ["LOG_COLUMNS", "FitResult", "FitSettings", "Log", "fit", "identifiability",
           "read_log", "record", "write_log"]
