"""Domain randomisation and per-episode delays, drawn at every reset from ``np_random``.

``randomize`` maps ``"section.field"`` to a range:

- ``(low, high)``: a *relative* factor, value = nominal × U(low, high);
- ``{"low": a, "high": b, "relative": False}``: an *absolute* value U(a, b) (SI units).

Sections ``motor``, ``tendon`` and ``link`` can be randomised (not the fields that set
the observation bounds: ``motor.travel_limit``, ``motor.gear_ratio``, ``link.joint_limit``),
and the numeric fields of ``task`` (not ``task.kind``): e.g. ``task.step_time``, so that a
policy trained on steps cannot learn when the step comes.
Every range is validated at construction, including the plants at its corners, so a bad
range fails at ``gym.make`` time with a ``ValueError`` naming it.

``action_delay`` / ``obs_delay``: whole control periods, an int or an inclusive
``(low, high)`` drawn per episode. The action delay holds the amplifiers at the holding
command until the first action arrives; the observation delay delays the sensor entries
(0-7) and leaves the reference and last-action entries current.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tendon_gym.core.config import EnvConfig
from tendon_gym.core.layout import N_SENSOR_OBS
from tendon_gym.core.params import SECTIONS

RANDOMIZABLE_SECTIONS = ("motor", "tendon", "link", "task")
#: fields that cannot be drawn, and why
FIXED_FIELDS = {
    "motor.travel_limit": "sets the observation bounds",
    "motor.gear_ratio": "sets the observation bounds",
    "link.joint_limit": "sets the observation bounds",
    "task.kind": "is the task's kind, not a number",
    "task.move_profile": "is a name, not a number",
    "task.preview_points": "sets the observation's length",
}


@dataclass(frozen=True)
class Range:
    """One randomised parameter."""

    section: str
    name: str
    low: float
    high: float
    relative: bool

    @property
    def key(self) -> str:
        return f"{self.section}.{self.name}"


def parse_ranges(spec: dict[str, Any] | None) -> tuple[Range, ...]:
    """Validate a ``randomize`` mapping into ranges (``ValueError`` naming the key)."""
    if not spec:
        return ()
    if not isinstance(spec, dict):
        raise ValueError("randomize must be a dict of 'section.field' -> range")
    out = []
    for key, val in spec.items():
        section, _, name = str(key).partition(".")
        if section not in RANDOMIZABLE_SECTIONS:
            raise ValueError(f"randomize[{key!r}]: section must be one of "
                             f"{RANDOMIZABLE_SECTIONS}")
        names = {f.name for f in dataclasses.fields(SECTIONS[section])}
        if name not in names:
            raise ValueError(f"randomize[{key!r}]: {SECTIONS[section].__name__} has no "
                             f"field {name!r}")
        if key in FIXED_FIELDS:
            raise ValueError(f"randomize[{key!r}]: this field {FIXED_FIELDS[key]} and "
                             "cannot be randomised")
        if isinstance(val, dict):
            unknown = set(val) - {"low", "high", "relative"}
            if unknown:
                raise ValueError(f"randomize[{key!r}]: unknown key(s) {sorted(unknown)}")
            low, high, rel = val.get("low"), val.get("high"), bool(val.get("relative", False))
        elif isinstance(val, (tuple, list)) and len(val) == 2:
            (low, high), rel = val, True
        else:
            raise ValueError(f"randomize[{key!r}]: give (low, high) or a dict with low/high")
        try:
            low, high = float(low), float(high)
        except (TypeError, ValueError):
            raise ValueError(f"randomize[{key!r}]: low and high must be numbers") from None
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ValueError(f"randomize[{key!r}]: low and high must be finite")
        if low > high:
            raise ValueError(f"randomize[{key!r}]: min {low} > max {high}")
        if rel and low < 0:
            raise ValueError(f"randomize[{key!r}]: a relative factor must be >= 0")
        out.append(Range(section, name, low, high, rel))
    return tuple(out)


def apply(base: EnvConfig, ranges: tuple[Range, ...], u: np.ndarray) -> tuple[
        EnvConfig, dict[str, float]]:
    """The config at unit-interval coordinates ``u`` (one per range) and its values."""
    changes: dict[str, dict[str, float]] = {}
    values: dict[str, float] = {}
    for r, x in zip(ranges, u, strict=True):
        v = r.low + (r.high - r.low) * float(x)
        if r.relative:
            v *= getattr(getattr(base, r.section), r.name)
        changes.setdefault(r.section, {})[r.name] = v
        values[r.key] = v
    sections = {s: getattr(base, s).replace(**c) for s, c in changes.items()}
    return dataclasses.replace(base, **sections), values


def check_ranges(base: EnvConfig, ranges: tuple[Range, ...]) -> None:
    """Every range endpoint alone, and the all-low and all-high corners, must give a valid
    plant; otherwise ``ValueError`` naming the range."""
    n = len(ranges)
    if n == 0:
        return
    trials = [np.zeros(n), np.ones(n)]
    for k in range(n):
        for end in (0.0, 1.0):
            u = np.full(n, 0.5)
            u[k] = end
            trials.append(u)
    for u in trials:
        try:
            apply(base, ranges, u)
        except ValueError as e:
            at = ", ".join(f"{r.key}={'high' if x == 1 else 'low' if x == 0 else 'mid'}"
                           for r, x in zip(ranges, u, strict=True))
            raise ValueError(f"randomize: the plant at ({at}) is invalid: {e}") from None


def parse_delay(value: Any, name: str) -> tuple[int, int]:
    """An int or an inclusive (low, high) of whole control periods, >= 0."""
    lo, hi = (value, value) if not isinstance(value, (tuple, list)) else tuple(value)
    for v in (lo, hi):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"{name} must be a non-negative int or (low, high), got {value!r}")
    if lo > hi:
        raise ValueError(f"{name}: min {lo} > max {hi}")
    return int(lo), int(hi)


@dataclass(frozen=True)
class EpisodeVariation:
    """What is drawn per episode: plant parameters and delays."""

    ranges: tuple[Range, ...] = ()
    action_delay: tuple[int, int] = (0, 0)
    obs_delay: tuple[int, int] = (0, 0)

    @property
    def active(self) -> bool:
        return bool(self.ranges) or self.action_delay[1] > 0 or self.obs_delay[1] > 0

    def draw(self, base: EnvConfig, rng: np.random.Generator) -> tuple[
            EnvConfig, int, int, dict[str, Any]]:
        """(config, action delay, obs delay, info) for one episode."""
        cfg, values = base, {}
        if self.ranges:
            cfg, values = apply(base, self.ranges, rng.uniform(0.0, 1.0, len(self.ranges)))
        da = _draw_int(rng, self.action_delay)
        do = _draw_int(rng, self.obs_delay)
        info: dict[str, Any] = {}
        if self.ranges:
            info["randomized"] = values
        if self.action_delay[1] > 0:
            info["action_delay"] = da
        if self.obs_delay[1] > 0:
            info["obs_delay"] = do
        return cfg, da, do, info


def _draw_int(rng: np.random.Generator, lohi: tuple[int, int]) -> int:
    lo, hi = lohi
    return lo if lo == hi else int(rng.integers(lo, hi + 1))


class DelayLine:
    """Per-row delays of a (n, width) signal, in whole steps."""

    def __init__(self, n: int, width: int, max_delay: int, dtype: Any) -> None:
        self.buf = np.zeros((max_delay + 1, n, width), dtype=dtype)
        self.delay = np.zeros(n, dtype=np.int64)
        self.pos = 0
        self._cols = np.arange(n)

    def reset(self, rows: np.ndarray, fill: np.ndarray, delays: np.ndarray) -> None:
        """Fill the history of ``rows`` with ``fill`` (len(rows), width)."""
        self.buf[:, rows] = fill
        self.delay[rows] = delays

    def push(self, x: np.ndarray) -> np.ndarray:
        """Store this step's ``x`` (n, width); return each row's value ``delay`` steps ago."""
        size = self.buf.shape[0]
        self.pos = (self.pos + 1) % size
        self.buf[self.pos] = x
        return self.buf[(self.pos - self.delay) % size, self._cols]

    def _back(self) -> np.ndarray:
        """Buffer slots from the newest entry back to the oldest."""
        return (self.pos - np.arange(self.buf.shape[0])) % self.buf.shape[0]

    def history(self) -> tuple[np.ndarray, np.ndarray]:
        """(every row's history, newest first (n, max_delay + 1, width), delays (n,))."""
        return self.buf[self._back()].transpose(1, 0, 2).copy(), self.delay.copy()

    def set_history(self, rows: np.ndarray, hist: np.ndarray, delays: np.ndarray) -> None:
        """Write :meth:`history` rows (len(rows), max_delay + 1, width) into ``rows``."""
        self.buf[self._back()[:, None], rows[None, :]] = hist.transpose(1, 0, 2)
        self.delay[rows] = delays


class Delays:
    """The action and observation delay lines of a batch of ``n`` envs."""

    def __init__(self, n: int, variation: EpisodeVariation) -> None:
        amax, omax = variation.action_delay[1], variation.obs_delay[1]
        self.active = amax > 0 or omax > 0
        self.actions = DelayLine(n, 2, amax, np.float64) if amax > 0 else None
        self.obs = DelayLine(n, N_SENSOR_OBS, omax, np.float32) if omax > 0 else None

    def reset(self, rows: np.ndarray, obs: np.ndarray, actions: np.ndarray,
              delays: list[tuple[int, int]]) -> None:
        """Fill the histories of ``rows``: actions with ``actions`` (len(rows), 2), the
        holding command the plant was reset with, observations with the reset
        observation."""
        if not self.active:
            return
        d = np.asarray(delays, dtype=np.int64).reshape(len(rows), 2)
        if self.actions is not None:
            self.actions.reset(rows, actions, d[:, 0])
        if self.obs is not None:
            self.obs.reset(rows, obs[rows, :N_SENSOR_OBS], d[:, 1])

    def lines(self) -> tuple[tuple[str, DelayLine | None], ...]:
        """(name, line or None) of the action and observation delay lines."""
        return (("action", self.actions), ("obs", self.obs))

    def delay_actions(self, action: np.ndarray) -> None:
        """Replace ``action`` (n, 2) in place by the delayed one."""
        if self.actions is not None:
            action[:] = self.actions.push(action)

    def delay_obs(self, obs: np.ndarray) -> None:
        """Replace the sensor entries of ``obs`` (n, N_OBS) in place by delayed ones."""
        if self.obs is not None:
            obs[:, :N_SENSOR_OBS] = self.obs.push(obs[:, :N_SENSOR_OBS])
