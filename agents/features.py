"""Observation features a learned policy may add to the sensor readings
(config key ``obs_features``):

- ``error`` appends the tracking error seen by the sensors, θ_ref − θ_pot (rad), and its
  rate θ̇_ref − θ̇_pot (rad/s), so the network need not learn to subtract two differently
  normalised inputs;
- ``error_integral`` appends those two and a leaky integral of the sensed error,
  I_t = e^(−dt/τ) I_{t−1} + e_t dt (rad·s, τ = :data:`INTEGRAL_TAU`; 0 before an
  episode's first step), the integral state a PI or LQI controller uses to remove a
  steady-state offset (a constant error e settles at I = τ e);
- ``relative`` replaces the observation by its shift-invariant part: the sensed error and
  its rate (as ``error``), the joint and motor rates, the tensions, the reference rate and
  the last action, without the absolute angles (pot, encoders, reference). A policy on
  these inputs acts the same wherever the joint is, so it cannot learn a correction that
  depends on where the target lies (such as pulling every held target towards 0, the
  hedge learned policies find on random steps: docs/experiments.md §15);
- ``relative_ref`` appends to ``relative`` the reference through a washout (first-order
  high-pass, time constant :data:`REFERENCE_TAU`, from 0 at an episode start),
  θ_ref − z with z ← z + (1 − e^(−dt/τ)) (θ_ref − z): a moving reference is seen (the
  feedforward a sine needs: its acceleration is −ω² θ_ref), a held one fades out;
- ``reference_accel`` appends the reference's acceleration, the backward difference of
  its rate, (θ̇_ref,t − θ̇_ref,t−1) / dt (rad/s², 0 at an episode's first step). At the
  crest of a sine the reference and its rate are those of a held target (θ_ref = A,
  θ̇_ref = 0), though the sine needs a pull of −ω² A towards 0 and the hold none: without
  this input a policy on the observation alone cannot tell the two apart;
- ``relative_accel`` appends that acceleration to ``relative`` instead: the sine's
  feedforward without the absolute angles.

The features are a function of the observations of the episode so far: the training
wrapper and the evaluation policy apply the same :class:`Features`, before the
observation normalisation.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from tendon_gym.layout import (
    O_AE,
    O_AF,
    O_ENCE_RATE,
    O_ENCF_RATE,
    O_FE,
    O_FF,
    O_POT,
    O_POT_RATE,
    O_REF,
    O_REF_RATE,
)

#: the feature sets a config may name: each is a base (``obs``: the observation as it is,
#: ``error``: with the error and its rate appended, ``relative``: its shift-invariant part)
#: and the filtered input appended to it, if any (``integral``: the error's leaky integral,
#: ``washed_ref``: the washed-out reference, ``accel``: the reference's acceleration)
KINDS: dict[str, tuple[str, str | None]] = {
    "error": ("error", None),
    "error_integral": ("error", "integral"),
    "relative": ("relative", None),
    "relative_ref": ("relative", "washed_ref"),
    "reference_accel": ("obs", "accel"),
    "relative_accel": ("relative", "accel"),
}
FEATURES = tuple(KINDS)
#: the observation entries ``relative`` keeps (after the error and its rate)
RELATIVE = (O_POT_RATE, O_ENCF_RATE, O_ENCE_RATE, O_FF, O_FE, O_REF_RATE, O_AF, O_AE)
#: time constant of the error integral's leak (s): long against a transient (≈ 0.2 s),
#: short against an episode (1-10 s), so an old error does not wind it up for long
INTEGRAL_TAU = 1.0
#: time constant of ``relative_ref``'s washout of the reference (s): a held target fades
#: from view within a hold of random steps (0.3-1 s), a 2 Hz sine passes (gain 0.97)
REFERENCE_TAU = 0.3
#: the time constant of each leaky filter (the reference's acceleration has none)
FILTER_TAU = {"integral": INTEGRAL_TAU, "washed_ref": REFERENCE_TAU}


def error_features(obs: np.ndarray) -> np.ndarray:
    """``obs`` (…, 12) with θ_ref − θ_pot and θ̇_ref − θ̇_pot appended: (…, 14) float32."""
    obs = np.asarray(obs, dtype=np.float32)
    extra = np.stack([obs[..., O_REF] - obs[..., O_POT],
                      obs[..., O_REF_RATE] - obs[..., O_POT_RATE]], axis=-1)
    return np.concatenate([obs, extra], axis=-1)


def relative_features(obs: np.ndarray) -> np.ndarray:
    """``obs`` (…, 12) → (…, 10) float32: θ_ref − θ_pot, θ̇_ref − θ̇_pot, then the
    :data:`RELATIVE` entries."""
    obs = np.asarray(obs, dtype=np.float32)
    return np.concatenate([error_features(obs)[..., -2:], obs[..., list(RELATIVE)]], axis=-1)


def feature_space(space: spaces.Box, kind: str, dt: float) -> spaces.Box:
    """The observation space with the features ``kind`` (bounds: the sums of the bounds;
    the integral's: τ × the error's; the washed-out reference's: twice the reference's;
    the reference acceleration's: twice the rate's / ``dt``, the control period in s)."""
    base, extra = KINDS[kind]
    hi = space.high.astype(np.float32)
    err = np.array([hi[O_REF] + hi[O_POT], hi[O_REF_RATE] + hi[O_POT_RATE]], np.float32)
    high = {"obs": hi, "error": np.concatenate([hi, err]),
            "relative": np.concatenate([err, hi[list(RELATIVE)]])}[base]
    if extra is not None:
        bound = {"integral": INTEGRAL_TAU * err[0], "washed_ref": 2 * hi[O_REF],
                 "accel": 2 * hi[O_REF_RATE] / dt}[extra]
        high = np.append(high, np.float32(bound))
    return spaces.Box(-high, high, dtype=np.float32)


class Features:
    """The features ``kind`` of a batch of envs, with each env's filter state (the error
    integral, the reference's low-pass for ``relative_ref`` or the last reference rate for
    the acceleration; set afresh at an episode start). ``dt``: the control period (s)."""

    def __init__(self, kind: str, dt: float) -> None:
        if kind not in FEATURES:
            raise ValueError(f"obs_features must be one of {FEATURES}, got {kind!r}")
        self.kind = kind
        self.base, self.extra = KINDS[kind]
        self.dt = float(dt)
        tau = FILTER_TAU.get(self.extra)
        self.decay = math.exp(-self.dt / tau) if tau else 0.0
        self.state: np.ndarray | None = None

    def _base(self, obs: np.ndarray) -> np.ndarray:
        if self.base == "relative":
            return relative_features(obs)
        return obs if self.base == "obs" else error_features(obs)

    def _start(self, obs: np.ndarray) -> np.ndarray:
        """The filter state an episode starts from, before its first observation ``obs``:
        0, or for the reference's acceleration that observation's reference rate."""
        if self.extra == "accel":
            return obs[..., O_REF_RATE].astype(np.float64)
        return np.zeros(obs.shape[:-1])

    def _step(self, obs: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The stateful feature of ``obs`` and the filter state after it, from ``state``."""
        if self.extra == "washed_ref":  # z ← z + (1 − decay)(θ_ref − z); feature θ_ref − z
            ref = obs[..., O_REF].astype(np.float64)
            z = self.decay * state + (1.0 - self.decay) * ref
            return (ref - z).astype(np.float32), z
        if self.extra == "accel":  # (θ̇_ref − last θ̇_ref) / dt
            rate = obs[..., O_REF_RATE].astype(np.float64)
            return ((rate - state) / self.dt).astype(np.float32), rate
        err = (obs[..., O_REF] - obs[..., O_POT]).astype(np.float64)
        integral = self.decay * state + self.dt * err
        return integral.astype(np.float32), integral

    def __call__(self, obs: np.ndarray, start: Any = None) -> np.ndarray:
        """Features of the step's observations ``obs`` (n, 12) or (12,); ``start``: which
        envs begin an episode with this observation (all, the first time)."""
        obs = np.asarray(obs, dtype=np.float32)
        base = self._base(obs)
        if self.extra is None:
            return base
        rows = np.atleast_2d(obs)
        if self.state is None or self.state.shape[0] != rows.shape[0]:
            self.state = self._start(rows)
        elif start is not None:  # a new array: the VecEnv wrapper keeps the old one
            self.state = np.where(np.asarray(start, dtype=bool).reshape(rows.shape[0]),
                                  self._start(rows), self.state)
        feature, self.state = self._step(rows, self.state)
        out = np.concatenate([np.atleast_2d(base), feature[:, None]], axis=-1)
        return out[0] if obs.ndim == 1 else out

    def continued(self, obs: np.ndarray, state: float) -> np.ndarray:
        """Features of one env's final observation ``obs`` (12,), continuing from the
        filter state ``state`` that env had before the step."""
        base = self._base(obs)
        if self.extra is None:
            return base
        return np.append(base, self._step(obs, np.float64(state))[0])


class FeaturesVecEnv(VecEnvWrapper):
    """Appends the :class:`Features` ``kind`` to every observation of a VecEnv (the final
    observation of a finished episode included)."""

    def __init__(self, venv: VecEnv, kind: str = "error", dt: float | None = None) -> None:
        """``dt``: the time between the observations it sees (s; default the env's control
        period, longer under an action repeat)."""
        dt = venv.get_attr("config")[0].sim.dt if dt is None else float(dt)
        super().__init__(venv, observation_space=feature_space(venv.observation_space, kind,
                                                               dt))
        self.features = Features(kind, dt)

    def reset(self) -> np.ndarray:
        self.features.state = None
        return self.features(self.venv.reset())

    def step_wait(self) -> Any:
        obs, rew, done, infos = self.venv.step_wait()
        before = self.features.state  # (None for a stateless kind; rebound, not mutated)
        out = self.features(obs, start=done)  # a finished env's obs begins its next episode
        for i, info in enumerate(infos):  # SB3 keeps the final observation here
            if "terminal_observation" in info:
                info["terminal_observation"] = self.features.continued(
                    info["terminal_observation"], 0.0 if before is None else before[i])
        return out, rew, done, infos
