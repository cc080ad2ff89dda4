"""The log format: what a lab records at the control rate, read, checked and written.

One row per control period (500 Hz at the default ``sim.dt``), the sensors as read at
the period's start and the command applied over it (the pairs a controller sees and
sends):

| column | unit | what |
|---|---|---|
| ``t`` | s | the period's start (any origin; steps of ``sim.dt``) |
| ``u_flexor``, ``u_extensor`` | - | the amplifier commands, normalised to [-1, 1] |
| ``v_flexor``, ``v_extensor`` | V | instead of ``u_*``: the commands in volts |
| ``pot`` | rad | the joint potentiometer |
| ``enc_flexor``, ``enc_extensor`` | rad | the motor encoders, at the drive's output |
| ``tension_flexor``, ``tension_extensor`` | N | the tension sensors, after their 100 Hz filter |

Other columns are ignored. :func:`read_log` reads a CSV file (or Parquet, with pandas'
optional engine installed) or a pandas DataFrame and refuses, naming the column or row, a
log with a column missing, a NaN or infinite value, time that does not increase, a gap,
another sample rate, or values whose size says another unit (degrees or mrad for rad,
mN for N, volts for normalised commands, milliseconds for seconds; with a plant,
encoders in degrees or on the motor side). :func:`record`
writes any rollout of the env (any policy, any config) in this format, so synthetic logs
and a rig's logs go through one path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: the columns of a log: name -> (unit, what)
LOG_COLUMNS = {
    "t": ("s", "the control period's start"),
    "u_flexor": ("-", "flexor amplifier command, normalised to [-1, 1] (or v_flexor in V)"),
    "u_extensor": ("-", "extensor amplifier command, normalised (or v_extensor in V)"),
    "pot": ("rad", "joint potentiometer"),
    "enc_flexor": ("rad", "flexor motor encoder, angle at the harmonic drive's output"),
    "enc_extensor": ("rad", "extensor motor encoder, angle at the drive's output"),
    "tension_flexor": ("N", "flexor tension sensor, after the 100 Hz filter"),
    "tension_extensor": ("N", "extensor tension sensor, after the 100 Hz filter"),
}
SENSOR_COLUMNS = ("pot", "enc_flexor", "enc_extensor", "tension_flexor", "tension_extensor")


@dataclass(frozen=True)
class Log:
    """A checked log: ``t`` (n,) s, ``u`` (n, 2) normalised commands, ``sensors`` (n, 5)
    in the order of :data:`SENSOR_COLUMNS`; ``dt`` the control period (s)."""

    t: np.ndarray
    u: np.ndarray
    sensors: np.ndarray
    dt: float
    name: str = "log"

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def seconds(self) -> float:
        return len(self) * self.dt


def _frame(src: Any) -> Any:
    import pandas as pd

    if isinstance(src, pd.DataFrame):
        return src
    path = Path(src)
    if not path.exists():
        raise FileNotFoundError(f"no log at {path}")
    if path.suffix in (".parquet", ".pq"):
        return pd.read_parquet(path)
    return pd.read_csv(path)


def read_log(src: Any, dt: float = 0.002, voltage_max: float = 10.0,
             name: str | None = None, cfg: Any = None) -> Log:
    """A :class:`Log` from a CSV/Parquet path or a DataFrame, checked against the format
    (``ValueError`` naming the column or row; see the module docstring). ``dt``: the
    env's control period (s), ``voltage_max``: the volts of a normalised command of 1;
    ``cfg``: a plant to check the encoders against (:func:`check_encoders`)."""
    df = _frame(src)
    label = name or (str(src) if not hasattr(src, "columns") else "DataFrame")
    cols = set(df.columns)
    commands = ("u_flexor", "u_extensor")
    if not set(commands) <= cols and {"v_flexor", "v_extensor"} <= cols:
        commands = ("v_flexor", "v_extensor")
    need = ["t", *commands, *SENSOR_COLUMNS]
    missing = [c for c in need if c not in cols]
    if missing:
        has = [str(c) for c in df.columns]
        for sep in (";", "\t", "|"):
            if len(has) == 1 and sep in has[0]:
                raise ValueError(
                    f"{label}: one column, {has[0]!r}: the fields look separated by "
                    f"{sep!r}, not commas. Write the log with commas, or read it with "
                    f"pandas (pd.read_csv(path, sep={sep!r}), with decimal=',' for decimal "
                    "commas) and pass the DataFrame")
        raise ValueError(f"{label}: missing column(s) {missing}; the file has {has}, a log "
                         f"needs {need} (tendon_gym.sysid.log)")
    data = {}
    for c in need:
        try:
            v = df[c].to_numpy(dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{label}: column {c!r} is not numeric") from None
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise ValueError(f"{label}: column {c!r} has a NaN or infinite value at row "
                             f"{int(bad[0])} ({bad.size} in all)")
        data[c] = v
    t = data["t"]
    if len(t) < 3:
        raise ValueError(f"{label}: a log needs at least 3 rows, got {len(t)}")
    d = np.diff(t)
    back = np.flatnonzero(d <= 0)
    if back.size:
        raise ValueError(f"{label}: column 't' does not increase at row {int(back[0]) + 1} "
                         f"({t[back[0]]} then {t[back[0] + 1]})")
    step = float(np.median(d))
    if abs(step / dt - 1.0) > 0.01:
        if abs(step / (1000 * dt) - 1.0) < 0.01:
            raise ValueError(f"{label}: column 't' steps by {step:g}: it looks like "
                             f"milliseconds (the control period is {dt:g} s); give t in "
                             "seconds (divide the column by 1000)")
        raise ValueError(f"{label}: column 't' is sampled every {step:g} s ({1 / step:.4g} "
                         f"Hz); the env's control period is {dt:g} s ({1 / dt:g} Hz): "
                         "resample the log, or fit a config with sim.dt = that period")
    gaps = np.flatnonzero(np.abs(d - dt) > 0.5 * dt)
    if gaps.size:
        raise ValueError(f"{label}: column 't' has a gap of {d[gaps[0]]:g} s after row "
                         f"{int(gaps[0])}: a log is one row per control period")
    scale = 1.0 / voltage_max if commands[0].startswith("v") else 1.0
    u = np.stack([data[commands[0]], data[commands[1]]], axis=1) * scale
    for k, c in enumerate(commands):
        top = float(np.max(np.abs(u[:, k])))
        if top > 1.0 + 1e-6:
            unit = "volts (give them as v_*)" if c.startswith("u") else \
                f"more than ±voltage_max = {voltage_max:g} V"
            raise ValueError(f"{label}: column {c!r} reaches {top / scale:g}: normalised "
                             f"commands lie in [-1, 1]; these look like {unit}")
    _check_unit(label, "pot", data["pot"], 2 * math.pi, "rad", "degrees or mrad")
    for c in ("enc_flexor", "enc_extensor"):
        _check_unit(label, c, data[c], 100.0, "rad at the drive's output",
                    "degrees, counts or the motor side before the 50:1 drive")
    for c in ("tension_flexor", "tension_extensor"):
        _check_unit(label, c, data[c], 2000.0, "N", "mN")
    sensors = np.stack([data[c] for c in SENSOR_COLUMNS], axis=1)
    log = Log(t=t - t[0], u=np.clip(u, -1.0, 1.0), sensors=sensors, dt=dt, name=label)
    if cfg is not None:
        check_encoders(log, cfg)
    return log


def _check_unit(label: str, col: str, v: np.ndarray, limit: float, unit: str,
                other: str) -> None:
    top = float(np.max(np.abs(v)))
    if top > limit:
        raise ValueError(f"{label}: column {col!r} reaches {top:g}, beyond any value in "
                         f"{unit} on the rig (> {limit:g}): a unit off by a factor "
                         f"({other}?)")


def check_encoders(log: Log, cfg: Any) -> None:
    """``ValueError`` unless the encoders read the motor angles at the drive's output in
    rad, as ``cfg``'s plant relates them to the joint: the joint angle they give with the
    tension sensors (the corrected eq (11)) must move as the pot does. Encoders in
    degrees move it 57x as far, on the motor's side of the 50:1 drive 50x."""
    from tendon_gym.core.dynamics import colocated_joint_estimate

    s = log.sensors
    pot = s[:, 0] - s[:, 0].mean()
    if float(np.std(pot)) < 1e-3:  # (a log that hardly moves the joint tells nothing)
        return
    est = np.asarray(colocated_joint_estimate(s[:, 1], s[:, 2], s[:, 3], s[:, 4], cfg))
    k = float(np.std(est - est.mean()) / np.std(pot))
    if not 1 / 3 < k < 3:
        gear = cfg.motor.gear_ratio
        hint = (" (encoders in degrees: 57.3x?)" if abs(k / math.degrees(1.0) - 1) < 0.06
                else f" (encoders on the motor side of the {gear:g}:1 drive?)"
                if abs(k / gear - 1) < 0.06 else "")
        raise ValueError(
            f"{log.name}: columns 'enc_flexor' and 'enc_extensor' give a joint angle (eq "
            f"(11), with the tension sensors) that moves {k:.3g}x as far as the pot's"
            f"{hint}: the encoders are read in rad at the drive's output, or the plant's "
            "radii and stiffness (--set tendon=...) are not the rig's")


def record(env: Any, policy: Any, steps: int, seed: int = 0) -> Any:
    """Run ``policy`` (SB3-style ``predict``) on a single TendonArm env (made with
    ``gym.make`` or not, any config) for ``steps`` control periods from
    ``reset(seed=seed)`` and return the log as a DataFrame (the columns of
    :data:`LOG_COLUMNS`, ``u_*`` commands). An episode that ends early ends the log."""
    import pandas as pd

    from tendon_gym.core.layout import O_ENCE, O_ENCF, O_FE, O_FF, O_POT

    obs, _ = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    dt = env.unwrapped.config.sim.dt
    rows = []
    start = np.ones(1, dtype=bool)
    for k in range(steps):
        action, _ = policy.predict(obs, episode_start=start, deterministic=True)
        start = np.zeros(1, dtype=bool)
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0)
        rows.append((k * dt, a[0], a[1], obs[O_POT], obs[O_ENCF], obs[O_ENCE], obs[O_FF],
                     obs[O_FE]))
        obs, _, terminated, truncated, _ = env.step(a.astype(np.float32))
        if terminated or truncated:
            break
    return pd.DataFrame(rows, columns=list(LOG_COLUMNS)).astype(np.float64)


def write_log(df: Any, path: Path) -> None:
    """Write a log DataFrame as CSV (atomically; full float precision)."""
    from tendon_gym.agents.common.io import atomic_write_text

    atomic_write_text(Path(path), df.to_csv(index=False, float_format="%.9g"))
