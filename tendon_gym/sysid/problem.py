"""The residual a fit minimises: which constants may be fitted, a candidate plant's replay
on the logs' segments against the measured readings (each channel scaled by its spread),
its forward-difference Jacobian, and the constants of a plant that differ from the
defaults."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendon_gym.core.config import EnvConfig
from tendon_gym.core.params import SECTIONS
from tendon_gym.sysid.log import SENSOR_COLUMNS, Log
from tendon_gym.sysid.replay import Segments, measured, simulate

#: the config sections a fit may change (not the task, the reward or the integrator)
FIT_SECTIONS = ("motor", "tendon", "link", "sensors", "disturbance")


#: fields that are not constants of the plant a replay can see
UNFITTABLE = {"sensors.pot_noise", "sensors.tension_noise", "sensors.pot_bits",
              "sensors.encoder_ppr", "sensors.tension_bits", "sensors.dropout_prob",
              "sensors.dropout_steps", "motor.gear_ratio", "motor.travel_limit",
              "link.joint_limit", "disturbance.kind"}


def get_field(cfg: EnvConfig, name: str) -> float:
    section, _, fname = name.partition(".")
    return float(getattr(getattr(cfg, section), fname))


def with_values(cfg: EnvConfig, names: list[str], values: np.ndarray) -> EnvConfig:
    """``cfg`` with the fields ``names`` (``section.field``) set to ``values``."""
    changes: dict[str, dict[str, Any]] = {}
    for n, v in zip(names, values, strict=True):
        section, _, fname = n.partition(".")
        changes.setdefault(section, {})[fname] = float(v)
    return cfg.with_overrides(**{s: dataclasses.replace(getattr(cfg, s), **f)
                                 for s, f in changes.items()})


def check_names(names: list[str], cfg: EnvConfig) -> None:
    """``ValueError`` naming a field that is not a numeric plant or sensor constant."""
    if not names:
        raise ValueError("give at least one parameter to fit (section.field)")
    for n in names:
        section, _, fname = n.partition(".")
        if section not in FIT_SECTIONS:
            raise ValueError(f"{n!r}: a fitted parameter is a field of one of "
                             f"{FIT_SECTIONS} (section.field)")
        fields = {f.name: f for f in dataclasses.fields(SECTIONS[section])}
        if fname not in fields:
            raise ValueError(f"{n!r}: {SECTIONS[section].__name__} has no field {fname!r}")
        if n in UNFITTABLE or fields[fname].type not in ("float", float):
            raise ValueError(f"{n!r} is not a numeric constant a replay can identify")
    if len(set(names)) != len(names):
        raise ValueError("a parameter is named twice")


@dataclass
class _Problem:
    """The residual of a fit as a function of the search variables z."""

    logs: list[Log]
    seg: Segments
    base: EnvConfig
    names: list[str]
    start: np.ndarray  # the parameters' starting values
    log_scale: np.ndarray  # searched in log space (else linearly, in units of span)
    span: np.ndarray  # linear parameters: the search unit
    scale: np.ndarray  # per sensor column: the residual's divisor
    meas: np.ndarray = field(init=False)
    evaluations: int = 0

    def __post_init__(self) -> None:
        self.meas = measured(self.logs, self.seg)

    def values(self, z: np.ndarray) -> np.ndarray:
        return np.where(self.log_scale, self.start * np.exp(z), self.start + z * self.span)

    def residuals(self, zs: np.ndarray) -> np.ndarray:
        """The residual vectors (len(zs), m) of the candidates ``zs`` (one replay)."""
        cfgs = [with_values(self.base, self.names, self.values(z)) for z in zs]
        sim = simulate(self.logs, self.seg, cfgs)
        self.evaluations += len(zs)
        r = (sim - self.meas[None]) / self.scale
        r = r[:, :, self.seg.burn_in:]
        r = np.where(np.isfinite(r), r, 30.0)  # an ended episode: far off
        return r.reshape(len(zs), -1)

    def jacobian(self, z: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(residual at z, its Jacobian by forward differences), in one replay."""
        zs = np.vstack([z, z + h * np.eye(len(z))])
        r = self.residuals(zs)
        return r[0], (r[1:] - r[0]).T / h


def channel_scales(logs: list[Log], weights: tuple[float, ...]) -> np.ndarray:
    """Per sensor column: its spread over the logs (std, with a floor) / its weight."""
    s = np.std(np.concatenate([lg.sensors for lg in logs]), axis=0)
    s = np.maximum(s, np.array([1e-3, 1e-3, 1e-3, 0.1, 0.1]))
    w = np.asarray(weights, dtype=float)
    return np.where(w > 0, s / np.maximum(w, 1e-12), np.inf)


#: the sections whose constants describe the plant and its sensors (what overrides hold)
PLANT_SECTIONS = ("motor", "tendon", "link", "sensors", "sim", "disturbance")


def plant_overrides(cfg: EnvConfig) -> dict[str, dict[str, Any]]:
    """Every field of ``cfg``'s plant sections that differs from the defaults, as
    ``gym.make`` keyword arguments (``{"tendon": {"stiffness": 4.1e4}, ...}``)."""
    default = EnvConfig()
    out: dict[str, dict[str, Any]] = {}
    for section in PLANT_SECTIONS:
        mine, theirs = getattr(cfg, section), getattr(default, section)
        for f in dataclasses.fields(mine):
            v = getattr(mine, f.name)
            if v != getattr(theirs, f.name):
                out.setdefault(section, {})[f.name] = float(v) if isinstance(v, float) else v
    return out


def fittable(cfg: EnvConfig) -> list[str]:
    """Every numeric constant a fit can vary (:func:`check_names` accepts it)."""
    out = []
    for section in FIT_SECTIONS:
        for f in dataclasses.fields(SECTIONS[section]):
            name = f"{section}.{f.name}"
            try:
                check_names([name], cfg)
            except ValueError:
                continue
            out.append(name)
    return out


def channel_rms(r: np.ndarray, scale: np.ndarray, seg: Segments) -> np.ndarray:
    """Per sensor column, the RMS of a flat residual vector in the column's units."""
    per = r.reshape(len(seg), seg.length - seg.burn_in, len(SENSOR_COLUMNS))
    return np.sqrt(np.mean(per ** 2, axis=(0, 1))) * np.where(np.isfinite(scale), scale, 0.0)


def joint_rms(r: np.ndarray, scale: np.ndarray, seg: Segments) -> float:
    """RMS joint error (°) of a flat residual vector (the pot column, unscaled)."""
    per = r.reshape(len(seg), seg.length - seg.burn_in, len(SENSOR_COLUMNS))
    return float(np.degrees(np.sqrt(np.mean((per[..., 0] * scale[0]) ** 2))))
