"""Replaying logged commands on candidate plants, all at once in one vector env.

A log is cut into segments (``segment`` s each). Every segment of every candidate plant
is one env of a :class:`~tendon_gym.vector.TendonArmVectorEnv` with that candidate's
config; each starts from the state estimated from the log at the segment's start
(:func:`initial_states`: motor angles from the encoders, joint angle from the pot,
speeds from local fits, currents from the last command, the tension filters at the
measured tensions), is driven by the logged commands, and yields its simulated sensor
readings. The simulated sensors are noise-free and unquantised (the 100 Hz tension filter
stays): noise does not belong in a model's prediction, and quantisation would make the
residual a staircase in the parameters.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from tendon_gym.core.config import EnvConfig
from tendon_gym.core.layout import (
    O_ENCE,
    O_ENCF,
    O_FE,
    O_FF,
    O_POT,
    S_AE,
    S_AF,
    S_FE,
    S_FF,
    S_IE,
    S_IF,
    S_SE,
    S_SF,
    S_TJ,
    S_TME,
    S_TMF,
    S_WJ,
    S_WME,
    S_WMF,
    S,
)
from tendon_gym.core.params import SensorParams
from tendon_gym.sysid.log import Log

#: the observation entries compared with the log's sensor columns, in their order
OBS_COLUMNS = (O_POT, O_ENCF, O_ENCE, O_FF, O_FE)


@dataclass(frozen=True)
class Segments:
    """Where the segments of some logs start: ``log[i]`` rows ``start[i]`` …
    ``start[i] + length``, scored after ``burn_in`` steps."""

    log: np.ndarray
    start: np.ndarray
    length: int
    burn_in: int

    def __len__(self) -> int:
        return int(self.start.shape[0])

    def take(self, idx: np.ndarray) -> Segments:
        return dataclasses.replace(self, log=self.log[idx], start=self.start[idx])


def cut(logs: list[Log], segment: float, burn_in: float, dt: float) -> Segments:
    """Consecutive segments of ``segment`` s over every log (after a margin for the state
    estimate's local fits at either end)."""
    length = max(int(round(segment / dt)), 2)
    burn = int(round(burn_in / dt))
    which, starts = [], []
    for i, lg in enumerate(logs):
        for s in range(_MARGIN, len(lg) - length - _MARGIN, length):
            which.append(i)
            starts.append(s)
    if not starts:
        raise ValueError(f"the logs are too short for one segment of {segment:g} s")
    return Segments(np.array(which), np.array(starts), length, burn)


#: samples either side of a segment start for its state estimate's local fits, and the
#: fits' degree: a quintic over ±10 samples (±20 ms) follows the 7-10 Hz motor-tendon
#: motion (a quadratic there biased the fitted link inertia by 5 %, a quintic leaves
#: 0.4 %: docs/sysid.md)
_MARGIN = 10
_HALF, _DEGREE = 10, 5


def _slope(y: np.ndarray, k: int, dt: float) -> tuple[float, float]:
    """(value, rate) at sample ``k`` of a quadratic least-squares fit over ±_MARGIN."""
    w = np.arange(-_HALF, _HALF + 1)
    c = np.polyfit(w * dt, y[k - _HALF:k + _HALF + 1], _DEGREE)
    return float(c[-1]), float(c[-2])


def initial_states(logs: list[Log], seg: Segments, cfg: EnvConfig) -> np.ndarray:
    """The simulator state rows (n_segments, 10: mechanics, currents, filters) estimated
    from the logs at each segment's start for the plant ``cfg``: the motor angles and
    speeds from local quadratic fits of the encoders; the joint angle and speed from the
    same fit of the corrected eq (11) (encoders and tension sensors, with ``cfg``'s
    tendon: the stretches then give the measured tensions; the pot's noise would ring the
    stiff tendon); the currents from the last command; the tension filters at the
    measured tensions."""
    from tendon_gym.core.dynamics import colocated_joint_estimate

    out = np.zeros((len(seg), 10))
    for j, (i, k) in enumerate(zip(seg.log, seg.start, strict=True)):
        lg = logs[i]
        w = slice(k - _MARGIN, k + _MARGIN + 1)
        sn = lg.sensors[w]
        theta = np.asarray(colocated_joint_estimate(sn[:, 1], sn[:, 2], sn[:, 3], sn[:, 4],
                                                    cfg))
        tj, wj = _slope(theta, _MARGIN, lg.dt)
        tmf, wmf = _slope(sn[:, 1], _MARGIN, lg.dt)
        tme, wme = _slope(sn[:, 2], _MARGIN, lg.dt)
        out[j] = (tmf, wmf, tme, wme, tj, wj, *_current(lg.u[k - _MARGIN:k], cfg),
                  lg.sensors[k, 3], lg.sensors[k, 4])
    return out


def _current(u: np.ndarray, cfg: EnvConfig) -> np.ndarray:
    """The winding currents (2,) A after the commands ``u`` (k, 2): the amplifier's lag
    run over them from the first one's steady current."""
    import math

    m = cfg.motor
    cmd = m.amp_gain * m.voltage_max * u
    q = math.exp(-cfg.sim.dt / m.current_lag) if m.current_lag > 0 else 0.0
    i = cmd[0].copy()
    for c in cmd[1:]:
        i = c + (i - c) * q
    return i


def replay_config(cfg: EnvConfig) -> EnvConfig:
    """``cfg`` with noise-free, unquantised sensors (filter, ranges and limits kept)."""
    s = cfg.sensors
    ideal = SensorParams.ideal()
    sensors = dataclasses.replace(s, pot_bits=ideal.pot_bits, pot_noise=ideal.pot_noise,
                                  encoder_ppr=ideal.encoder_ppr,
                                  tension_bits=ideal.tension_bits,
                                  tension_noise=ideal.tension_noise, dropout_prob=0.0)
    return dataclasses.replace(cfg, sensors=sensors, task=dataclasses.replace(
        cfg.task, kind="step", step_size=0.0))


def simulate(logs: list[Log], seg: Segments, configs: list[EnvConfig]) -> np.ndarray:
    """Simulated sensor readings (n_configs, n_segments, length, 5) of every candidate
    plant ``configs`` on every segment, each started from its own
    :func:`initial_states` and driven by the logged commands; NaN from a step at which a
    candidate's episode ended (a limit reached) on."""
    from tendon_gym.vector import TendonArmVectorEnv

    n_c, n_s, length = len(configs), len(seg), seg.length
    cfgs = [replay_config(c) for c in configs]
    venv = TendonArmVectorEnv(num_envs=n_c * n_s, configs=[c for c in cfgs for _ in range(n_s)],
                              max_episode_steps=length + 2, num_threads=None)
    venv.reset(seed=0)
    snap = venv.get_state()
    st = snap.state.copy()
    obs = snap.obs.copy()
    rows = np.tile(np.arange(n_s), n_c)
    x = np.concatenate([initial_states(logs, seg, c) for c in configs])
    st[:, [S_TMF, S_WMF, S_TME, S_WME, S_TJ, S_WJ]] = x[:, :6]
    st[:, [S_IF, S_IE]] = x[:, 6:8]
    st[:, [S_SF, S_SE]] = x[:, 8:10]
    st[:, [S_FF, S_FE]] = x[:, 8:10]
    logs_of = seg.log[rows]
    k0 = seg.start[rows]
    u0 = np.stack([logs[i].u[k - 1] for i, k in zip(logs_of, k0, strict=True)])
    st[:, [S_AF, S_AE]] = u0
    meas0 = np.stack([logs[i].sensors[k] for i, k in zip(logs_of, k0, strict=True)])
    st[:, S["PREV_POT"]], st[:, S["PREV_ENCF"]], st[:, S["PREV_ENCE"]] = (
        meas0[:, 0], meas0[:, 1], meas0[:, 2])
    for c, col in enumerate(OBS_COLUMNS):
        obs[:, col] = meas0[:, c]
    venv.set_state(dataclasses.replace(snap, state=st, obs=obs))
    u = np.stack([logs[i].u[k:k + length] for i, k in zip(seg.log, seg.start, strict=True)])
    u = np.tile(u, (n_c, 1, 1))  # (envs, length, 2)
    out = np.full((n_c * n_s, length, 5), np.nan)
    alive = np.ones(n_c * n_s, dtype=bool)
    for k in range(length):
        o, _, term, trunc, _ = venv.step(u[:, k].astype(np.float32))
        alive &= ~term
        out[alive, k] = o[np.ix_(alive, list(OBS_COLUMNS))]
    venv.close()
    return out.reshape(n_c, n_s, length, 5)


def measured(logs: list[Log], seg: Segments) -> np.ndarray:
    """The logged sensor readings (n_segments, length, 5) the simulation is compared
    with: rows start + 1 … start + length (the readings after each command)."""
    return np.stack([logs[i].sensors[k + 1:k + 1 + seg.length]
                     for i, k in zip(seg.log, seg.start, strict=True)])
