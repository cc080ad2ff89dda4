"""Fitting chosen plant constants to logs: least squares on the batched replay residual.

The residual: on every training segment (:mod:`tendon_gym.sysid.replay`), after its
burn-in, the simulated minus the measured sensor readings, each channel divided by its
scale (the spread of the measured channel, times ``1 / weight``), so that the pot, the
encoders and the tensions count alike. The parameters are searched in log space about
their starting values (within bounds, by default a factor 3 either way; a parameter that
starts at 0 is searched linearly within its bounds), by scipy's trust-region least squares
with a Jacobian from forward differences: the base point and one perturbation per
parameter are a population of candidate plants replayed in one vector env call.

Before the solve, :func:`identifiability` looks at the Jacobian at the start: a
parameter whose effect on the residual is negligible (flat) or that moves it the way
another one does (collinear) is reported and held at its starting value. After it: the
uncertainty from the curvature (a cluster-robust Gauss-Newton covariance, the segments
the independent units), the validation error on held-out segments before and after, and
an override dict and ``randomize=`` ranges for training on the fitted plant.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendon_gym.core.config import EnvConfig
from tendon_gym.core.params import SECTIONS
from tendon_gym.sysid.log import SENSOR_COLUMNS, Log
from tendon_gym.sysid.replay import Segments, cut, measured, simulate

#: the config sections a fit may change (not the task, the reward or the integrator)
FIT_SECTIONS = ("motor", "tendon", "link", "sensors", "disturbance")
#: fields that are not constants of the plant a replay can see
UNFITTABLE = {"sensors.pot_noise", "sensors.tension_noise", "sensors.pot_bits",
              "sensors.encoder_ppr", "sensors.tension_bits", "sensors.dropout_prob",
              "sensors.dropout_steps", "motor.gear_ratio", "motor.travel_limit",
              "link.joint_limit", "disturbance.kind"}


@dataclass(frozen=True)
class FitSettings:
    """How a fit cuts, weighs and solves (units given)."""

    segment: float = 0.5  #: s, the length of a replayed segment
    burn_in: float = 0.05  #: s at each segment's start not scored (the estimate settles)
    validation: float = 0.2  #: fraction of each log's segments held out (its last ones)
    weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0)  #: per sensor column
    bound_factor: float = 3.0  #: default bounds: start / this … start × this
    diff_step: float = 1e-3  #: forward-difference step in log space
    max_iterations: int = 30  #: least-squares iterations (Jacobians) at most
    flat: float = 1e-3  #: a parameter is flat below this × the largest sensitivity
    collinear: float = 0.995  #: |correlation| of two sensitivities above which they are
    max_segments: int = 160  #: training segments used at most (evenly spread)

    def __post_init__(self) -> None:
        for name in ("segment", "bound_factor", "diff_step"):
            if not getattr(self, name) > 0:
                raise ValueError(f"FitSettings.{name} must be positive")
        if not 0.0 <= self.validation < 1.0:
            raise ValueError("FitSettings.validation must be in [0, 1)")
        if len(self.weights) != len(SENSOR_COLUMNS) or min(self.weights) < 0:
            raise ValueError(f"FitSettings.weights: {len(SENSOR_COLUMNS)} non-negative "
                             f"weights, for {SENSOR_COLUMNS}")
        if not 0 <= self.burn_in < self.segment:
            raise ValueError("FitSettings.burn_in must be in [0, segment)")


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


def identifiability(jac: np.ndarray, names: list[str], settings: FitSettings
                    ) -> dict[str, Any]:
    """From a residual Jacobian (m, n) in the search variables: each parameter's
    sensitivity (the column norm, relative to the largest), the correlations of the
    columns, and the parameters that are flat or collinear (with which)."""
    norms = np.linalg.norm(jac, axis=0)
    rel = norms / max(norms.max(), 1e-300)
    unit = jac / np.maximum(norms, 1e-300)
    corr = unit.T @ unit
    flat = [n for n, r in zip(names, rel, strict=True) if r < settings.flat]
    collinear = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            if names[i] not in flat and names[j] not in flat and \
                    abs(corr[i, j]) > settings.collinear:
                collinear.append((names[i], names[j], float(corr[i, j])))
    drop = set(flat) | {b for _, b, _ in collinear}
    return {"sensitivity": dict(zip(names, rel.tolist(), strict=True)),
            "correlation": corr.tolist(), "flat": flat, "collinear": collinear,
            "identifiable": [n for n in names if n not in drop]}


@dataclass
class FitResult:
    """What a fit found. ``values``/``start``/``std``: per fitted parameter (its units);
    ``identifiability``: :func:`identifiability` at the start; ``validation``: RMS joint
    error (°) and normalised residual on held-out segments, before and after;
    ``overrides``: ``gym.make`` keyword arguments of the fitted plant; ``randomize``:
    ranges of ± 2 standard deviations for training on what was measured."""

    names: list[str]
    start: dict[str, float]
    values: dict[str, float]
    std: dict[str, float]
    held: list[str]
    identifiability: dict[str, Any]
    validation: dict[str, dict[str, float]]
    iterations: int
    seconds: float
    segments: dict[str, int]
    base: EnvConfig
    config: EnvConfig
    history: list[float] = field(default_factory=list)
    #: per sensor column, the RMS residual left (held-out segments; their units)
    residual_rms: dict[str, float] = field(default_factory=dict)

    @property
    def overrides(self) -> dict[str, dict[str, float]]:
        out: dict[str, dict[str, float]] = {}
        for n, v in self.values.items():
            section, _, fname = n.partition(".")
            out.setdefault(section, {})[fname] = v
        return out

    @property
    def randomize(self) -> dict[str, dict[str, Any]]:
        out = {}
        for n, v in self.values.items():
            s = self.std.get(n, math.nan)
            if math.isfinite(s) and n not in self.held:
                lo = max(v - 2 * s, 0.0) if self.start[n] >= 0 else v - 2 * s
                out[n] = {"low": lo, "high": v + 2 * s, "relative": False}
        return out

    def to_json(self) -> dict[str, Any]:
        return {"parameters": {n: {"start": self.start[n], "fitted": self.values[n],
                                   "std": self.std.get(n), "relative_change":
                                   self.values[n] / self.start[n] - 1
                                   if self.start[n] else None,
                                   "held": n in self.held} for n in self.names},
                "identifiability": self.identifiability, "validation": self.validation,
                "iterations": self.iterations, "seconds": self.seconds,
                "segments": self.segments, "overrides": self.overrides,
                "randomize": self.randomize, "cost_history": self.history}


def _bounds(names: list[str], start: np.ndarray, bounds: dict[str, tuple[float, float]],
            factor: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(log_scale, span, lo, hi) of the search variables."""
    log_scale = start > 0
    span = np.ones(len(names))
    lo, hi = np.empty(len(names)), np.empty(len(names))
    for k, n in enumerate(names):
        b = bounds.get(n)
        if log_scale[k]:
            a, c = b if b else (start[k] / factor, start[k] * factor)
            if not 0 < a <= start[k] <= c:
                raise ValueError(f"bounds of {n}: need 0 < low <= start ({start[k]:g}) "
                                 f"<= high, got {b}")
            lo[k], hi[k] = math.log(a / start[k]), math.log(c / start[k])
        else:
            if not b:
                raise ValueError(f"{n} starts at {start[k]:g}: give its bounds "
                                 "(section.field=low:high)")
            a, c = b
            if not a <= start[k] <= c or a == c:
                raise ValueError(f"bounds of {n}: need low <= start <= high, got {b}")
            span[k] = c - a
            lo[k], hi[k] = (a - start[k]) / span[k], (c - start[k]) / span[k]
    return log_scale, span, lo, hi


def sensitivities(logs: list[Log], names: list[str], base: EnvConfig | None = None,
                  settings: FitSettings | None = None) -> dict[str, Any]:
    """:func:`identifiability` of ``names`` at ``base``'s values on every segment of
    ``logs`` (what an experiment tells of each parameter, before any fit)."""
    base = base or EnvConfig()
    s = settings or FitSettings()
    check_names(names, base)
    seg = cut(logs, s.segment, s.burn_in, base.sim.dt)
    if len(seg) > s.max_segments:
        seg = seg.take(np.linspace(0, len(seg) - 1, s.max_segments).astype(int))
    start = np.array([get_field(base, n) for n in names])
    bounds = {n: (-1.0, 1.0) for n, v in zip(names, start, strict=True) if v <= 0}
    log_scale, span, _, _ = _bounds(names, start, bounds, s.bound_factor)
    prob = _Problem(logs, seg, base, names, start, log_scale, span,
                    channel_scales(logs, s.weights))
    return identifiability(prob.jacobian(np.zeros(len(names)), s.diff_step)[1], names, s)


def fit(logs: list[Log], names: list[str], base: EnvConfig | None = None,
        bounds: dict[str, tuple[float, float]] | None = None,
        settings: FitSettings | None = None, progress: Any = None) -> FitResult:
    """Fit the fields ``names`` of ``base`` (default the nominal plant) to ``logs``.

    ``bounds``: per name (low, high) in its units (default start / 3 … start × 3; needed
    for a parameter that starts at 0). ``progress(text)``: called with a line per
    iteration (e.g. ``print``). See the module docstring for the method."""
    import scipy.optimize as so

    t0 = time.perf_counter()
    base = base or EnvConfig()
    s = settings or FitSettings()
    check_names(names, base)
    say = progress or (lambda text: None)
    dt = base.sim.dt
    for lg in logs:
        if abs(lg.dt - dt) > 1e-12:
            raise ValueError(f"{lg.name}: sampled at {lg.dt:g} s, the config's sim.dt is "
                             f"{dt:g} s")
    seg = cut(logs, s.segment, s.burn_in, dt)
    val_idx, train_idx = [], []
    for i in range(len(logs)):  # each log's last segments are held out
        own = np.flatnonzero(seg.log == i)
        k = int(round(s.validation * len(own)))
        val_idx += list(own[len(own) - k:]) if k else []
        train_idx += list(own[:len(own) - k])
    train_idx = np.array(train_idx)
    if len(train_idx) > s.max_segments:
        train_idx = train_idx[np.linspace(0, len(train_idx) - 1, s.max_segments).astype(int)]
    train, val = seg.take(train_idx), seg.take(np.array(val_idx, dtype=int))
    start = np.array([get_field(base, n) for n in names])
    log_scale, span, lo, hi = _bounds(names, start, bounds or {}, s.bound_factor)
    scale = channel_scales(logs, s.weights)
    prob = _Problem(logs, train, base, names, start, log_scale, span, scale)
    z0 = np.zeros(len(names))
    say(f"fitting {', '.join(names)} on {len(train)} segments of {s.segment:g} s "
        f"({len(val)} held out)")
    r0, j0 = prob.jacobian(z0, s.diff_step)
    ident = identifiability(j0, names, s)
    for n in ident["flat"]:
        say(f"  {n}: not identifiable from these logs (its effect is "
            f"{ident['sensitivity'][n]:.1e} of the largest): held at {get_field(base, n):g}")
    for a, b, c in ident["collinear"]:
        say(f"  {b}: collinear with {a} (correlation {c:+.3f}): held at "
            f"{get_field(base, b):g}")
    free = [k for k, n in enumerate(names) if n in ident["identifiable"]]
    history = [float(0.5 * r0 @ r0)]
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def full(zf: np.ndarray) -> np.ndarray:
        z = z0.copy()
        z[free] = zf
        return z

    def point(zf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = zf.tobytes()
        if key not in cache:
            cache.clear()
            r, jac = prob.jacobian(full(zf), s.diff_step)
            cache[key] = (r, jac[:, free])
            history.append(float(0.5 * r @ r))
            say(f"  iteration {len(history) - 1}: cost {history[-1]:.6g}  "
                + ", ".join(f"{names[k]} {v:.5g}" for k, v in
                            zip(free, prob.values(full(zf))[free], strict=True)))
        return cache[key]

    zf = z0[free]
    if free:
        sol = so.least_squares(lambda z: point(z)[0], zf, jac=lambda z: point(z)[1],
                               bounds=(lo[free], hi[free]), method="trf", x_scale=1.0,
                               max_nfev=s.max_iterations, xtol=1e-6, ftol=1e-8)
        zf = sol.x
    z = full(zf)
    values = prob.values(z)
    r, jac = prob.jacobian(z, s.diff_step)
    std = _curvature_std(r, jac[:, free], values[free], log_scale[free], span[free],
                         len(train))
    fitted = with_values(base, names, values)
    validation = {}
    channels = channel_rms(r, scale, train)
    if len(val):
        vprob = _Problem(logs, val, base, names, start, log_scale, span, scale)
        rv = vprob.residuals(np.vstack([z0, z]))
        for label, cfg_r in (("before", rv[0]), ("after", rv[1])):
            validation[label] = {"rms_residual": float(np.sqrt(np.mean(cfg_r ** 2))),
                                 "rms_joint_error_deg": joint_rms(cfg_r, scale, val)}
        channels = channel_rms(rv[1], scale, val)
    return FitResult(
        names=list(names), start=dict(zip(names, start.tolist(), strict=True)),
        values=dict(zip(names, values.tolist(), strict=True)),
        std={names[k]: float(v) for k, v in zip(free, std, strict=True)},
        held=[n for n in names if n not in ident["identifiable"]], identifiability=ident,
        validation=validation, iterations=len(history) - 1,
        seconds=time.perf_counter() - t0, segments={"train": len(train), "validation": len(val),
                                                    "length_steps": seg.length},
        base=base, config=fitted, history=history,
        residual_rms=dict(zip(SENSOR_COLUMNS, channels.tolist(), strict=True)))


def channel_rms(r: np.ndarray, scale: np.ndarray, seg: Segments) -> np.ndarray:
    """Per sensor column, the RMS of a flat residual vector in the column's units."""
    per = r.reshape(len(seg), seg.length - seg.burn_in, len(SENSOR_COLUMNS))
    return np.sqrt(np.mean(per ** 2, axis=(0, 1))) * np.where(np.isfinite(scale), scale, 0.0)


def joint_rms(r: np.ndarray, scale: np.ndarray, seg: Segments) -> float:
    """RMS joint error (°) of a flat residual vector (the pot column, unscaled)."""
    per = r.reshape(len(seg), seg.length - seg.burn_in, len(SENSOR_COLUMNS))
    return float(np.degrees(np.sqrt(np.mean((per[..., 0] * scale[0]) ** 2))))


def _curvature_std(r: np.ndarray, jac: np.ndarray, values: np.ndarray,
                   log_scale: np.ndarray, span: np.ndarray, segments: int) -> np.ndarray:
    """Standard deviations of the parameters from the curvature of the fit, by the
    cluster-robust (sandwich) covariance H⁻¹ (Σ_s g_s g_sᵀ) H⁻¹ with H = JᵀJ and g_s = J_sᵀ
    r_s the gradient of segment s: the segments are the independent units (the samples
    of one segment are not: they share its state estimate), and what varies between them
    (noise, state estimates, misfit) is what the spread measures."""
    m, n = jac.shape
    if n == 0:
        return np.zeros(0)
    try:
        h_inv = np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        return np.full(n, math.inf)
    js = jac.reshape(segments, -1, n)
    g = np.einsum("skn,sk->sn", js, r.reshape(segments, -1))
    meat = g.T @ g * segments / max(segments - 1, 1)
    cov = h_inv @ meat @ h_inv
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return np.where(log_scale, values * sd, span * sd)
