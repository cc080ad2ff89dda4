"""Running any policy with an SB3-style ``predict`` on a TendonArm env and recording it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendon_gym.core.layout import REWARD_TERM_COLUMNS

#: per-step ``info`` values an Episode records (true quantities; see the env docstring)
RECORDED = ("joint_angle", "reference", "tension_flexor", "tension_extensor",
            "voltage_flexor", "voltage_extensor", "cost", "slack")
TERMS = tuple(REWARD_TERM_COLUMNS)  # the unweighted reward terms of info["reward_terms"]


@dataclass
class Episode:
    """One recorded episode; arrays have one entry per control step (after the step).

    ``cost`` is the env's ``info["cost"]`` (summed: the episode's comparison cost, the
    steps a termination left out included), ``terms`` the unweighted reward terms.
    """

    t: np.ndarray
    theta: np.ndarray
    reference: np.ndarray
    tension_flexor: np.ndarray
    tension_extensor: np.ndarray
    voltage_flexor: np.ndarray
    voltage_extensor: np.ndarray
    reward: np.ndarray
    slack: np.ndarray
    terminated: bool
    termination_reason: str | None
    cost: np.ndarray = field(default_factory=lambda: np.zeros(0))
    terms: dict[str, np.ndarray] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def ret(self) -> float:
        return float(np.sum(self.reward))

    @property
    def total_cost(self) -> float:
        return float(np.sum(self.cost))


def _episode(rec: dict[str, np.ndarray], reward: np.ndarray, terms: dict[str, np.ndarray],
             dt: float, terminated: bool, reason: str | None) -> Episode:
    n = len(reward)
    return Episode(t=dt * np.arange(1, n + 1), theta=rec["joint_angle"],
                   reference=rec["reference"], tension_flexor=rec["tension_flexor"],
                   tension_extensor=rec["tension_extensor"],
                   voltage_flexor=rec["voltage_flexor"],
                   voltage_extensor=rec["voltage_extensor"], reward=reward,
                   slack=rec["slack"].astype(bool), terminated=terminated,
                   termination_reason=reason, cost=rec["cost"], terms=terms)


def run_episode(env: Any, policy: Any, seed: int, max_steps: int | None = None,
                deterministic: bool = True) -> Episode:
    """Roll ``policy`` out on ``env`` from ``reset(seed=seed)`` until the episode ends."""
    obs, _ = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    state = None
    start = np.ones(1, dtype=bool)
    rec: dict[str, list[float]] = {k: [] for k in RECORDED}
    terms: dict[str, list[float]] = {k: [] for k in TERMS}
    rewards: list[float] = []
    terminated, reason, n = False, None, 0
    while True:
        action, state = policy.predict(obs, state=state, episode_start=start,
                                       deterministic=deterministic)
        start = np.zeros(1, dtype=bool)
        obs, r, terminated, truncated, info = env.step(action)
        n += 1
        for k in RECORDED:
            rec[k].append(info[k])
        for k in TERMS:
            terms[k].append(info["reward_terms"][k])
        rewards.append(r)
        if terminated:
            reason = info.get("termination_reason")
        if terminated or truncated or (max_steps is not None and n >= max_steps):
            break
    return _episode({k: np.asarray(v) for k, v in rec.items()}, np.asarray(rewards),
                    {k: np.asarray(v) for k, v in terms.items()}, env.unwrapped.dt,
                    bool(terminated), reason)


def run_episodes(venv: Any, policy: Any, seeds: list[int], deterministic: bool = True
                 ) -> list[Episode]:
    """One episode per env of a native TendonArm vector env (``len(seeds)`` envs, env i
    reset with ``seeds[i]``), all stepped together with batched ``predict`` calls: the
    same episodes as :func:`run_episode` on single envs with those seeds, far faster."""
    from tendon_gym.core.layout import TERMINATION_REASONS

    n = venv.num_envs
    if len(seeds) != n:
        raise ValueError(f"{len(seeds)} seeds for {n} envs")
    obs, _ = venv.reset(seed=list(seeds))
    if hasattr(policy, "reset"):
        policy.reset()
    state = None
    start = np.ones(n, dtype=bool)
    # the info values and the reward terms in separate dicts: "slack" names both the
    # info flag and a reward term
    rec: dict[str, list[np.ndarray]] = {k: [] for k in (*RECORDED, "reward")}
    trec: dict[str, list[np.ndarray]] = {k: [] for k in TERMS}
    length = np.zeros(n, dtype=np.int64)
    alive = np.ones(n, dtype=bool)
    code = np.zeros(n, dtype=np.int64)
    while alive.any():
        action, state = policy.predict(obs, state=state, episode_start=start,
                                       deterministic=deterministic)
        start = np.zeros(n, dtype=bool)
        obs, r, term, trunc, info = venv.step(np.asarray(action, dtype=np.float32))
        for k in RECORDED:
            rec[k].append(np.array(info[k], dtype=np.float64))
        for k in TERMS:
            trec[k].append(np.array(info["reward_terms"][k], dtype=np.float64))
        rec["reward"].append(np.array(r, dtype=np.float64))
        length += alive
        code = np.where(alive & term, info["termination_code"], code)
        alive &= ~(term | trunc)
    cols = {k: np.stack(v, axis=1) for k, v in rec.items()}  # (n, steps)
    tcols = {k: np.stack(v, axis=1) for k, v in trec.items()}
    out = []
    for i in range(n):
        m = int(length[i])
        row = {k: v[i, :m] for k, v in cols.items()}
        out.append(_episode(row, row["reward"], {k: v[i, :m] for k, v in tcols.items()},
                            venv.dt, bool(code[i]), TERMINATION_REASONS[int(code[i])]))
    return out


def as_rows(observation: Any) -> tuple[np.ndarray, bool]:
    """(observations as float64 rows (n, obs_dim), whether one observation was given):
    the batch form a controller's ``predict`` works on."""
    obs = np.asarray(observation, dtype=np.float64)
    return (obs[None, :], True) if obs.ndim == 1 else (obs, False)


class EpisodeWatch:
    """Which rows of the env a policy is bound to begin an episode at this ``predict``:
    those whose ``elapsed_steps`` is 0 (the observation of a reset or an autoreset). A
    policy that keeps filter or integrator state ORs these into ``episode_start``, so it
    starts every episode clean however the caller loops (with or without passing
    ``episode_start``). Unbound (``env`` an EnvConfig or another env): no rows."""

    def __init__(self, env: Any) -> None:
        u = getattr(env, "unwrapped", env)
        u = getattr(u, "venv", u)  # the SB3 adapter's native vector env
        self.env = u if hasattr(u, "elapsed_steps") else None

    def merge(self, episode_start: Any, n: int) -> np.ndarray | None:
        """``episode_start`` (or None) OR the rows that begin an episode now, (n,) bool."""
        start = None if episode_start is None else np.asarray(episode_start,
                                                               dtype=bool).reshape(n)
        if self.env is None:
            return start
        steps = np.atleast_1d(self.env.elapsed_steps)
        if steps.shape[0] != n:
            return start
        fresh = steps == 0
        return fresh if start is None else start | fresh


class EpisodeAware:
    """``policy`` bound to ``env``: its ``predict`` gets each episode's start from the env
    (:class:`EpisodeWatch`) even when the caller passes no ``episode_start``."""

    def __init__(self, policy: Any, env: Any) -> None:
        self.policy = policy
        self.watch = EpisodeWatch(env)

    def reset(self) -> None:
        if hasattr(self.policy, "reset"):
            self.policy.reset()

    def __getattr__(self, name: str) -> Any:
        if name in ("policy", "watch"):
            raise AttributeError(name)
        return getattr(self.policy, name)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        n = 1 if np.ndim(observation) == 1 else int(np.shape(observation)[0])
        return self.policy.predict(observation, state=state,
                                   episode_start=self.watch.merge(episode_start, n),
                                   deterministic=deterministic)


class ConstantPolicy:
    """Always the same action (``zero``: both amplifiers off)."""

    def __init__(self, action: np.ndarray) -> None:
        self.action = np.asarray(action, dtype=np.float32)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        obs = np.asarray(observation)
        if obs.ndim == 1:
            return self.action.copy(), None
        return np.tile(self.action, (obs.shape[0], 1)), None


class RandomPolicy:
    """Uniform random actions in [-1, 1]², from its own seeded generator."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        obs = np.asarray(observation)
        shape = (2,) if obs.ndim == 1 else (obs.shape[0], 2)
        return self.rng.uniform(-1, 1, size=shape).astype(np.float32), None
