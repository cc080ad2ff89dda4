"""``TendonArmEnv``: the Gymnasium API around the compiled plant kernel."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from tendon_gym.core.batch import KernelBatch
from tendon_gym.core.compile import ensure_compiled
from tendon_gym.core.config import EnvConfig
from tendon_gym.core.layout import (
    A_REWARD,
    A_SLACK,
    A_TERM,
    INFO_COLUMNS,
    REWARD_TERM_COLUMNS,
    TERMINATION_REASONS,
    observation_high,
    observation_names,
)
from tendon_gym.core.randomization import EpisodeVariation, check_ranges, parse_delay, parse_ranges
from tendon_gym.core.snapshot import Snapshot

#: Default episode length (control steps of 2 ms) per task, used for the registered
#: variants' ``max_episode_steps`` and the terminal cost's horizon.
DEFAULT_HORIZON = {"step": 500, "sine": 1000, "random_steps": 2000, "chirp": 2500,
                   "moves": 2000}


def observation_bounds(cfg: EnvConfig) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) float32 bounds of the observation (declared with each entry in
    :data:`tendon_gym.core.layout.OBS`); every sensor saturates inside them."""
    high = observation_high(cfg)
    return -high, high


#: what ``info`` holds (the ``info`` argument): ``full``: every true quantity, ``slack``,
#: the nested ``reward_terms`` and a ``termination_reason`` string; ``flat``: the same as
#: numbers at the top level (``reward_<term>``, ``slack`` 0/1, ``termination_code``),
#: what vector wrappers and TorchRL's specs carry as they are; ``cost``: only the cost,
#: the cheapest in a Python-wrapped loop
INFO_FORMATS = ("full", "flat", "cost")
#: the flat info's reward-term keys
FLAT_TERMS = {f"reward_{k}": c for k, c in REWARD_TERM_COLUMNS.items()}


def check_info_format(info: str) -> str:
    if info not in INFO_FORMATS:
        raise ValueError(f"info must be one of {INFO_FORMATS}, got {info!r}")
    return info


def build_info(aux: list[float], info_format: str = "full") -> dict[str, Any]:
    """The ``info`` dict of one env from its aux values (a column of the aux block, as
    Python floats), in ``info_format`` (:data:`INFO_FORMATS`)."""
    if info_format == "cost":
        return {"cost": np.float64(aux[INFO_COLUMNS["cost"]])}
    info: dict[str, Any] = {k: aux[c] for k, c in INFO_COLUMNS.items()}
    code = int(aux[A_TERM])
    if info_format == "flat":  # NumPy scalars: what array libraries read (they have dtypes)
        info = {k: np.float64(v) for k, v in info.items()}
        info["slack"] = np.float64(aux[A_SLACK] > 0.5)
        info.update({k: np.float64(aux[c]) for k, c in FLAT_TERMS.items()})
        info["termination_code"] = np.int64(code)
        return info
    info["slack"] = aux[A_SLACK] > 0.5
    info["reward_terms"] = {k: aux[c] for k, c in REWARD_TERM_COLUMNS.items()}
    if code:
        info["termination_reason"] = TERMINATION_REASONS[code]
    return info


def flat_key(name: str) -> str:
    """The flat info's key of a randomised field: ``randomized_task_step_time``."""
    return "randomized_" + name.replace(".", "_")


def flat_extras(extra: dict[str, Any]) -> dict[str, Any]:
    """A reset's drawn values as flat numbers: :func:`flat_key` of each randomised field,
    and the delays."""
    out: dict[str, Any] = {}
    for k, v in extra.get("randomized", {}).items():
        out[flat_key(k)] = np.float64(v)
    for k in ("action_delay", "obs_delay"):
        if k in extra:
            out[k] = np.int64(extra[k])
    return out


class TendonArmEnv(gym.Env[np.ndarray, np.ndarray]):
    """Antagonistic tendon-driven one-link manipulator (the paper's test bed).

    Two DC servo motors with 50:1 harmonic drives and PWM torque amplifiers pull a flexor
    and an extensor tendon that turn one joint. The plant is the paper's model with the
    corrections described in docs and :mod:`tendon_gym.core.dynamics`, stepped at 500 Hz.

    ## Action space
    ``Box(-1, 1, (2,), float32)``: normalised amplifier command voltages
    (flexor, extensor); ±1 = ±``motor.voltage_max`` (10 V) = ±1.25 A. Values outside
    [-1, 1] are clipped; NaN/inf or a wrong shape raise ``ValueError``.

    ## Observation space (float32), what the real sensors give
    | idx | name | unit | bound |
    |---|---|---|---|
    | 0 | joint angle, potentiometer | rad | ±pot_span/2 (±170°) |
    | 1 | its backward-difference rate | rad/s | ±velocity_limit (50) |
    | 2, 3 | motor angles (flexor, extensor), encoders at the output | rad | ±1.25·travel_limit |
    | 4, 5 | their backward-difference rates | rad/s | ±velocity_limit |
    | 6, 7 | tendon tensions (flexor, extensor), 100 Hz filtered | N | ±tension_range (200) |
    | 8 | reference θ_ref | rad | ±joint_limit |
    | 9 | reference rate | rad/s | ±velocity_limit |
    | 10, 11 | last applied action (clipped) | - | ±1 |

    ## Reward (all weights in :class:`~tendon_gym.core.params.RewardParams`)
    Per-step cost from the true state, ``c = w_track·(θ−θ_ref)² [10 /rad²]
    + w_fluct·ΣΔF² [0.01 /N², tension change per step] + w_slack·Σ slack_k [10; 1 per fully
    slack tendon, rising below slack_band = 2 N] + w_effort·Σa² [1e-3] + w_rate·ΣΔa² [0.5,
    action change per step]``. The reward is ``r = C − min(c, C)`` with C =
    ``terminal_step_cost`` = 25: in [0, 25], no spike on any step, and a terminated episode
    forgoes its remaining non-negative rewards, so ending early never pays.
    ``info["cost"]`` is min(c, C) plus, on a terminating step, C × the steps left of the
    ``horizon``: an episode's summed cost is the number to compare policies by
    (``RewardParams(termination="lump")`` gives v0's r = −cost instead).

    ## Episode end
    Terminated when a tension exceeds ``tendon.safe_tension``, |θ_j| > ``link.joint_limit``,
    a motor passes ``motor.travel_limit``, or the state is non-finite
    (``info["termination_reason"]``). Truncation through ``max_episode_steps`` (TimeLimit).

    ## Arguments
    ``task`` (name, dict of TaskParams fields, or TaskParams), ``motor``, ``tendon``,
    ``link``, ``sensors``, ``sim``, ``reward``, ``disturbance`` (dataclass or dict of
    fields), and/or a whole ``config`` (EnvConfig): a section argument overrides that
    section of ``config``, and ``config`` (task included) replaces the registered id's
    default task (``default_task``, set by the registration); ``randomize`` (per-reset parameter
    ranges), ``action_delay``, ``obs_delay`` (control periods, int or (low, high); see
    :mod:`tendon_gym.core.randomization`); ``horizon`` (steps the terminal cost assumes,
    default per task); ``render_mode`` ("rgb_array" or "human"); ``info`` ("full", the
    default, "flat" or "cost": :data:`INFO_FORMATS`). An unknown argument is
    a ``TypeError`` (as Python's for an unexpected keyword); a bad value a ``ValueError``
    naming the field.

    ## Version history
    * v2: the default task of ``TendonArm-v2`` is ``moves`` (minimum-jerk moves to random
      targets in ±60° within the plant's speed and acceleration; v1's was random steps);
      the step, sine and chirp ids keep the paper's tasks. Plant, sensors, reward and
      observations as v1; the v1 ids stay registered with their trajectories unchanged.
    * v1: reward redesigned (action-rate term, w_fluct 1e-3 → 1e-2, w_slack 1 → 10, the
      termination cost spread as a per-step survival reward instead of one lump);
      ``info["cost"]`` and ``info["reward_terms"]["rate"]`` added. Plant, sensors, tasks
      and observations unchanged.
    * v0: initial release (reward ``RewardParams.v0()``; ids no longer registered).
    """

    #: one frame per control step: a recorded video plays in real time (500 fps at the
    #: default 2 ms step; set per env from ``SimParams.dt``)
    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 500}

    def __init__(
        self,
        task: Any = None,
        motor: Any = None,
        tendon: Any = None,
        link: Any = None,
        sensors: Any = None,
        sim: Any = None,
        reward: Any = None,
        disturbance: Any = None,
        randomize: dict[str, Any] | None = None,
        action_delay: int | tuple[int, int] = 0,
        obs_delay: int | tuple[int, int] = 0,
        config: EnvConfig | None = None,
        horizon: int | None = None,
        render_mode: str | None = None,
        default_task: str | None = None,
        info: str = "full",
        **unknown: Any,
    ) -> None:
        if unknown:  # a TypeError in the words of Python's own for an unexpected keyword
            # argument: libraries such as TorchRL's GymEnv drop an argument the env refuses so
            raise TypeError(
                f"TendonArmEnv got an unexpected keyword argument {sorted(unknown)[0]!r} "
                f"(unknown: {sorted(unknown)}); known: task, motor, "
                "tendon, link, sensors, sim, reward, disturbance, randomize, action_delay, "
                "obs_delay, config, horizon, render_mode, info"
            )
        self.info_format = check_info_format(info)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        sections = dict(task=task, motor=motor, tendon=tendon, link=link, sensors=sensors,
                        sim=sim, reward=reward, disturbance=disturbance)
        # precedence: per-section arguments > config > the registered id's default task
        if config is not None:
            if not isinstance(config, EnvConfig):
                raise ValueError("config must be an EnvConfig")
            self.config = config.with_overrides(**sections)
        else:
            if task is None and default_task is not None:
                sections["task"] = default_task
            self.config = EnvConfig.from_overrides(**sections)
        if horizon is None:
            horizon = DEFAULT_HORIZON[self.config.task.kind]
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise ValueError(f"horizon must be a positive integer, got {horizon!r}")
        self.horizon = int(horizon)
        self.variation = EpisodeVariation(parse_ranges(randomize),
                                          parse_delay(action_delay, "action_delay"),
                                          parse_delay(obs_delay, "obs_delay"))
        check_ranges(self.config, self.variation.ranges)
        self.render_mode = render_mode
        self.dt = self.config.sim.dt
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.dt)}

        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        low, high = observation_bounds(self.config)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.observation_names = observation_names(self.config)

        ensure_compiled()  # once per process: announces and does a cold cache's compile
        self._batch = KernelBatch([self.config], self.horizon, self.variation)
        # views of the batch of one (the kernel's arrays themselves)
        self._obs, self._aux = self._batch.obs, self._batch.aux
        self._action = self._batch.action  # written in place by step()
        self._rows = np.zeros(1, dtype=np.int64)
        self._renderer: Any = None

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        (extra,) = self._batch.reset_rows(self._rows, [self.np_random])
        if self.render_mode == "human":
            self.render()
        info = build_info(self._aux[:, 0].tolist(), self.info_format)
        if self.info_format == "flat":
            info.update(flat_extras(extra))
        elif self.info_format == "full":
            info.update(extra)
        return self._obs[0].copy(), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,), got {a.shape}")
        a0, a1 = float(a[0]), float(a[1])
        if not (math.isfinite(a0) and math.isfinite(a1)):
            raise ValueError(f"action must be finite, got {action!r}")
        self._action[0, 0] = a0
        self._action[0, 1] = a1
        self._batch.step()
        aux = self._aux[:, 0].tolist()
        info = build_info(aux, self.info_format)
        terminated = aux[A_TERM] != 0.0
        if self.render_mode == "human":
            self.render()
        return self._obs[0].copy(), aux[A_REWARD], terminated, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._renderer is None:
            from tendon_gym.render import Renderer

            self._renderer = Renderer(self.config, human=self.render_mode == "human")
        frame = self._renderer.draw(self._batch.state[0], self._aux[:, 0])
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ snapshots
    def get_state(self) -> Snapshot:
        """A snapshot of everything that determines the future given the actions (plant,
        filters, sensors, delays, task schedule, generators, step count, episode plant):
        see :mod:`tendon_gym.core.snapshot`. Needs a reset first."""
        if self._np_random is None:
            raise RuntimeError("get_state() before the first reset()")
        return self._batch.snapshot([self.np_random], np.zeros(1, dtype=bool))

    def set_state(self, snapshot: Snapshot) -> np.ndarray:
        """Restore a one-row snapshot (of this env, another single env or a vector env's
        row ``snapshot[i]``); returns the observation to act on. The continuation with
        the same actions is bit-identical. On a ``gym.make`` env use
        :func:`tendon_gym.core.snapshot.restore`, which also sets the TimeLimit counter."""
        if not isinstance(snapshot, Snapshot) or len(snapshot) != 1:
            raise ValueError("set_state needs a one-row Snapshot (vector snapshots: "
                             "snapshot[i])")
        if self._np_random is None:
            self._np_random = np.random.Generator(np.random.PCG64())
        self._batch.restore(snapshot, self._rows, [self.np_random])
        return self._obs[0].copy()

    # ------------------------------------------------------------------ helpers
    @property
    def episode_config(self) -> EnvConfig:
        """The plant of the current episode (the nominal ``config`` unless randomised)."""
        return self._batch.episode_configs[0]

    @property
    def elapsed_steps(self) -> int:
        """Steps into the current episode (0 right after ``reset``): how a policy bound to
        this env knows that an episode began
        (:class:`tendon_gym.agents.common.rollout.EpisodeWatch`)."""
        return int(self._batch.elapsed_steps[0])

    @property
    def state(self) -> np.ndarray:
        """A copy of the full simulator state row (see :mod:`tendon_gym.core.layout`)."""
        return self._batch.state[0]

    def __getstate__(self) -> dict[str, Any]:
        d = self.__dict__.copy()
        d["_renderer"] = None
        return d

