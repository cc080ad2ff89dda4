"""An excitation experiment: safe on the rig, informative for the fit.

The paper's controller in tracking form (:class:`~tendon_gym.agents.controllers.baseline.
BaselineController` with ``form="tracking"``) follows the ``moves`` reference (minimum-
jerk moves to random targets in ±60°, within the plant's speed and acceleration, each
held 0.3-1 s): fast moves and reversals excite the inertias, the gain and the viscous
losses, the holds and slow approaches the Coulomb friction. Every ``period`` s both
tendons' tension set-points step together between ``bias_low`` and ``bias_high``
(co-contraction, no joint torque): that stretches the tendons without moving the joint
and separates the tendon's stiffness from the rest. The tensions stay far inside the
safe tension, the joint inside ±60°.

:func:`plan` runs it on a plant (by default the nominal one) and returns the schedule a
lab's controller follows (time, reference and its rate, bias tension) and the log the
simulator expects; ``tendon-gym-excite`` writes both and the identifiability of the
default parameter set on that log.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tendon_gym.core.config import EnvConfig


class BiasSteps:
    """The tracking-form controller with its tension set-points raised by
    ``bias_high − bias_low`` in every other ``period`` (the controller's own bias is
    ``bias_low``); an SB3-style ``predict`` for one env."""

    def __init__(self, env: Any, bias_low: float = 10.0, bias_high: float = 25.0,
                 period: float = 2.0) -> None:
        import dataclasses

        from tendon_gym.agents.controllers.baseline import BaselineController, BaselineGains

        gains = dataclasses.replace(BaselineGains(), bias_tension=bias_low)
        self.ctrl = BaselineController(env, gains=gains, form="tracking")
        self.step = float(bias_high - bias_low)
        self.period = float(period)
        self.dt = self.ctrl.dt
        self.k = 0

    def reset(self) -> None:
        self.ctrl.reset()
        self.k = 0

    def bias(self, k: int) -> float:
        """The extra set-point (N) at control period ``k``."""
        return self.step if int(k * self.dt / self.period) % 2 else 0.0

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        if episode_start is not None and np.any(episode_start):
            self.k = 0
        off = np.full((1, 2), self.bias(self.k))
        self.k += 1
        return self.ctrl.predict(observation, episode_start=episode_start,
                                 tension_offset=off)


def plan(seconds: float = 60.0, seed: int = 0, config: EnvConfig | None = None,
         bias_low: float = 10.0, bias_high: float = 25.0, period: float = 2.0,
         env_kwargs: dict[str, Any] | None = None) -> tuple[Any, Any]:
    """(schedule, expected log) DataFrames of the excitation on ``config``'s plant:
    the schedule has ``t`` (s), ``reference`` (rad), ``reference_rate`` (rad/s) and
    ``bias_tension`` (N, the set-point of both tendons when the joint torque is 0); the
    log is in the format of :mod:`tendon_gym.sysid.log`. ``env_kwargs``: more of the
    env's arguments (``obs_delay=1``: a rig whose readings arrive a period late)."""
    import dataclasses

    import gymnasium as gym
    import pandas as pd

    from tendon_gym.core.layout import O_REF, O_REF_RATE
    from tendon_gym.sysid.log import record

    cfg = config or EnvConfig()
    cfg = dataclasses.replace(cfg, task=dataclasses.replace(cfg.task, kind="moves"))
    steps = int(round(seconds / cfg.sim.dt))
    env = gym.make("TendonArm-v2", config=cfg, max_episode_steps=steps + 1,
                   **(env_kwargs or {}))
    policy = BiasSteps(env.unwrapped, bias_low, bias_high, period)
    refs: list[tuple[float, float]] = []

    class Watch:
        def reset(self) -> None:
            policy.reset()

        def predict(self, obs: np.ndarray, **kw: Any) -> Any:
            refs.append((float(obs[O_REF]), float(obs[O_REF_RATE])))
            return policy.predict(obs, **kw)

    log = record(env, Watch(), steps, seed=seed)
    ref = np.array(refs[:len(log)])
    schedule = pd.DataFrame({"t": log.t, "reference": ref[:, 0], "reference_rate": ref[:, 1],
                             "bias_tension": [bias_low + policy.bias(k)
                                              for k in range(len(log))]})
    return schedule, log
