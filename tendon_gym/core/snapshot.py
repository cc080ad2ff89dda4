"""Snapshots of envs: everything that determines the future given the actions.

``TendonArmEnv.get_state()`` and ``TendonArmVectorEnv.get_state()`` return a
:class:`Snapshot` with one row per env; ``set_state`` restores it, and a continuation
with the same actions is then bit-identical to the original, in the same env, a fresh
env or any row of a vector env (tested). This is what planners need (start a batch of
rollouts from the state of an episode: :mod:`agents.controllers.mpc`), like MuJoCo's
``mj_getState`` / ``mj_setState``.

A row holds:

* ``state``: the kernel's state row (``layout.S_*``): plant (motor angles and speeds,
  joint), amplifier currents, tension filters, the sensors' last readings and faults,
  the last action, the step count, the reference and its schedule, the disturbance;
* ``params``: the parameter row of the episode's plant (differs from the nominal one
  under ``randomize``) and task;
* ``rng``: the kernel's generator (sensor noise, disturbances, random targets);
* ``generator``: the state of the env's Gymnasium ``np_random`` (PCG64, as 6 uint64:
  state and increment high/low, has_uint32, uinteger), which draws the next episode's
  seed and plant;
* ``obs``: the current observation (what the policy acts on next);
* ``action_hist`` / ``obs_hist`` and their delays: the delay lines, newest first
  (present when the env was made with ``action_delay`` / ``obs_delay``);
* ``pending``: the env restarts at the next step (a vector env's next-step autoreset);
* ``episode_configs``: the EnvConfig of each row's episode (``episode_config``).

Snapshots are frozen dataclasses of NumPy arrays (plus that tuple of frozen configs);
they pickle. ``snapshot[i]`` is row i as a one-row snapshot.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from tendon_gym.core.config import EnvConfig
from tendon_gym.core.layout import (
    N_OBS,
    O_REF,
    O_REF_RATE,
    P_HORIZON,
    S_MOVE_FROM,
    S_MOVE_TO,
    S_NEXT_TO,
    S_REF,
    S_REF_RATE,
    S_STEP,
    pack_params,
)

_MASK64 = (1 << 64) - 1


@dataclass(frozen=True, eq=False)
class Snapshot:
    """The state of ``len(self)`` envs, one row each (see the module docstring)."""

    state: np.ndarray  #: (n, N_STATE) float64
    params: np.ndarray  #: (n, N_PARAMS) float64
    rng: np.ndarray  #: (n,) uint64
    generator: np.ndarray  #: (n, 6) uint64
    obs: np.ndarray  #: (n, N_OBS + preview points) float32
    pending: np.ndarray  #: (n,) bool
    episode_configs: tuple[EnvConfig, ...]
    action_hist: np.ndarray | None = None  #: (n, max_delay + 1, 2) float64, newest first
    action_delay: np.ndarray | None = None  #: (n,) int64 steps
    obs_hist: np.ndarray | None = None  #: (n, max_delay + 1, 8) float32, newest first
    obs_delay: np.ndarray | None = None  #: (n,) int64 steps

    def __len__(self) -> int:
        return int(self.state.shape[0])

    def __getitem__(self, i: int) -> Snapshot:
        """Row ``i`` as a one-row snapshot."""
        i = int(i)
        if not -len(self) <= i < len(self):
            raise IndexError(f"snapshot row {i} out of range for {len(self)} rows")
        return self.take([i % len(self)])

    def take(self, idx: np.ndarray) -> Snapshot:
        """Rows ``idx`` (ints; repeats allowed, e.g. ``np.zeros(k, int)`` broadcasts
        row 0 to ``k`` rows)."""
        idx = np.asarray(idx, dtype=np.int64)
        kw: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "episode_configs":
                kw[f.name] = tuple(v[j] for j in idx)
            else:
                kw[f.name] = None if v is None else v[idx].copy()
        return Snapshot(**kw)

    def with_held_reference(self, gain: float = 1.0) -> Snapshot:
        """A copy whose reference stays at ``gain`` × its current value from now on (rate
        0): a planner's model of a piecewise-constant reference it cannot foresee (each
        row's task becomes a step to that value, already taken; repacked from its episode
        config)."""
        configs = tuple(
            replace(c, task=replace(c.task, kind="step", step_size=gain * float(ref),
                                    step_time=0.0))
            for c, ref in zip(self.episode_configs, self.state[:, S_REF], strict=True))
        params = np.stack([pack_params(c, int(h)) for c, h in
                           zip(configs, self.params[:, P_HORIZON], strict=True)])
        return replace(self, params=params, episode_configs=configs)

    def with_scaled_moves(self, gain: float) -> Snapshot:
        """A copy whose ``moves`` schedule (the current move, the next one drawn ahead, the
        reference, its rate and preview in the observation) is ``gain`` × the original:
        a planner's model of holding every target short, towards 0."""
        state, obs = self.state.copy(), self.obs.copy()
        for row in (S_MOVE_FROM, S_MOVE_TO, S_NEXT_TO, S_REF, S_REF_RATE):
            state[:, row] *= gain
        obs[:, [O_REF, O_REF_RATE]] *= np.float32(gain)
        obs[:, N_OBS:] *= np.float32(gain)
        return replace(self, state=state, obs=obs)

    def with_rng(self, rng: np.ndarray) -> Snapshot:
        """A copy with other kernel generator states (n,) uint64: the same plant state
        with a different future of sensor noise, disturbances and random targets."""
        return replace(self, rng=np.asarray(rng, dtype=np.uint64).reshape(len(self)).copy())


def generator_state(g: np.random.Generator) -> np.ndarray:
    """A PCG64 generator's full state as 6 uint64 (see the module docstring)."""
    st = g.bit_generator.state
    if st["bit_generator"] != "PCG64":
        raise TypeError(f"snapshots need PCG64 generators, got {st['bit_generator']}")
    s, inc = st["state"]["state"], st["state"]["inc"]
    return np.array([s >> 64, s & _MASK64, inc >> 64, inc & _MASK64, st["has_uint32"],
                     st["uinteger"]], dtype=np.uint64)


def set_generator_state(g: np.random.Generator, row: np.ndarray) -> None:
    """Restore a PCG64 generator in place (its identity, and so the addresses the
    kernel's autoreset holds, unchanged) from :func:`generator_state`'s 6 uint64."""
    v = [int(x) for x in np.asarray(row, dtype=np.uint64)]
    g.bit_generator.state = {
        "bit_generator": "PCG64",
        "state": {"state": (v[0] << 64) | v[1], "inc": (v[2] << 64) | v[3]},
        "has_uint32": v[4], "uinteger": v[5]}


def restore(env: Any, snapshot: Snapshot, **kwargs: Any) -> np.ndarray:
    """``env.unwrapped.set_state(snapshot, **kwargs)`` for a (wrapped) env, also setting
    the step counter of a ``TimeLimit`` wrapper to the snapshot's step (so truncation
    comes at the same step as in the original) and telling ``OrderEnforcing`` and the
    passive env checker that the env has been started. Returns the observation."""
    from gymnasium.wrappers import OrderEnforcing, TimeLimit

    obs = env.unwrapped.set_state(snapshot, **kwargs)
    e = env
    while e is not e.unwrapped:
        if isinstance(e, TimeLimit):
            e._elapsed_steps = int(snapshot.state[0, S_STEP])
        if isinstance(e, OrderEnforcing):
            e._has_reset = True
        if getattr(e, "_previous_data", False) is None:  # PassiveEnvChecker's first step
            e._previous_data = (obs.copy(), {})  # compares with the "reset" data
        e = e.env
    return obs
